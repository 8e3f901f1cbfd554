"""The full-band smoother on a long record, in chunks: memory flat in the record's length.

The smoother's gains are those of its steady state (:mod:`.kalman`), so a chunk of the record
estimated on its own is the whole record's estimate away from the chunk's ends, where its
transient is. :func:`estimate_chunked` cuts the record into *cores* of ``chunk`` seconds, each
estimated inside a window that reaches ``overlap`` seconds into its neighbours::

    record   |-------------------------------------------------------------|
    cores    |   core 0    |   core 1    |   core 2    |   core 3          |
    window 1           |<->|   core 1    |<->|
                      overlap         overlap

- **Once, on the record's start**: the vehicle calibrated from its first ``calibration_span``
  seconds (as :func:`~.estimator.estimate_smoother` does), and on the first window the
  acquisition chain identified (or compared with the chain told) and the kinematic height fit's
  rail level and shortest wave chosen (where ``"auto"``, :mod:`.heights`); the later windows take
  them as fixed.
- **Per window**: the noise levels, the speed's scale (the front-to-rear lag, per window of
  ``speed_window`` within it), the models at its median speed, the joints and the profile
  (:func:`~.estimator._estimate`); the window's start is the front magnets' position there by the
  window before it, and its positions are then moved to meet the window before's at the seam (the
  two windows' speed scales differ by about 1e-4, which over an overlap of 200 m would otherwise
  leave the positions a few centimetres apart there).
- **Stitched**: the joints whose front magnets meet them within a window's core (each joint in
  exactly one core: none lost or found twice at a seam); the profile on one grid of the first
  window's spacing, each point from the window whose core holds it; a joint's position error
  ``x_std`` the window's own plus the error of the window's start, added (an upper bound: the
  windows' scales' errors are at most fully correlated); the band the one every window claims
  (the longest of their shortest waves, the shortest of their longest); the stretches slower than
  ``min_speed`` (``speed_pieces``) those of every window.

The overlap covers the smoother's ``trim`` and a joint's whole fit (both magnets of a rail, the
kinematic fit's window, the cross-talk distance): by default
``trim + (l_v + 2 height_window + min_separation + cross_talk_distance + length + 2 LONG_WAVE) / v
+ 0.25 s`` (:data:`LONG_WAVE`: the band's longest wave; the smoother's transient at a window's end
has decayed over two of them), at least 1 s. The memory held is about :data:`BYTES_PER_SAMPLE` per
sample and channel of one window (checked before the work, :func:`maglevsim.ranges.check_memory`),
plus the profile if it is kept (``profile_file`` None: 40 bytes per profile point).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Callable, TextIO

import numpy as np

from ..._threads import one_blas_thread
from ...errors import InputError, RecordError
from ...parameters import Parameters
from ...ranges import check_memory
from ...records import Record
from ..results import Estimate
from .estimator import LABELS, _calibrated, _estimate, _settings
from .options import SmootherOptions

__all__ = ["estimate_chunked", "plan_chunks", "chunk_memory", "overlap_for", "BYTES_PER_SAMPLE", "CHUNK",
           "LONG_WAVE", "SEAM", "PROFILE_HEADER"]

#: The longest wave a profile's band is taken to reach [m] (about 90 m on a run's 2 kHz record at 20
#: m/s): a window reaches twice this past its core, where the smoother's transient at the window's
#: end has decayed at the band's longest waves.
LONG_WAVE = 100.0

#: The default core length of a chunk [s].
CHUNK = 300.0

#: Bytes held per sample and channel while one window is estimated (its record, the channels'
#: copies, the innovations and states of the predictor and the smoother, the joints' templates'
#: residuals): 75 to 90 measured above the process's own on a run's 2 kHz record of 12 channels,
#: whole and in windows of 5 min (BENCHMARKS.md, "The estimate of a long record").
BYTES_PER_SAMPLE = 100.0

#: Half the stretch about a seam [m] over which the next window's profile is put on the level of the
#: one before (the profile's level is arbitrary in each window; its joints' steps are summed from the
#: window's start).
SEAM = 1.0

#: The header of ``profile.csv`` as :func:`estimate_chunked` writes it.
PROFILE_HEADER = "x,left,right,left_std,right_std"


def overlap_for(p: Parameters, o: SmootherOptions, v: float) -> float:
    """The default overlap [s] of a chunk's window into its neighbours at speed ``v`` (module docstring).

    Parameters
    ----------
    p : Parameters
    o : SmootherOptions
    v : float, [m/s]

    Returns
    -------
    float, [s]
    """
    span = p.l_v + 2 * o.height_window + o.min_separation + o.cross_talk_distance + o.length + 2 * LONG_WAVE
    return max(1.0, o.trim + span / v + 0.25)


def plan_chunks(n: int, core: int, overlap: int) -> list[tuple[int, int, int, int]]:
    """The cores and windows of a record of ``n`` samples, in samples.

    A last core shorter than half of ``core`` is joined to the one before.

    Parameters
    ----------
    n : int
        Samples of the record.
    core : int
        Samples per core (> 0).
    overlap : int
        Samples a window reaches past its core on either side (>= 0).

    Returns
    -------
    list of (w0, c0, c1, w1)
        Window ``w0 .. w1 - 1`` around core ``c0 .. c1 - 1``; the cores tile ``0 .. n - 1``.
    """
    edges = list(range(0, n, core)) + [n]
    if len(edges) > 2 and edges[-1] - edges[-2] < core / 2:
        del edges[-2]
    return [(max(0, c0 - overlap), c0, c1, min(n, c1 + overlap)) for c0, c1 in zip(edges[:-1], edges[1:])]


def chunk_memory(window: int, channels: int) -> float:
    """Bytes held while a window of ``window`` samples of ``channels`` channels is estimated.

    Parameters
    ----------
    window : int
    channels : int

    Returns
    -------
    float, [bytes]
    """
    return BYTES_PER_SAMPLE * window * max(1, channels)


@one_blas_thread()                  # small matrices, as estimate_smoother's
def estimate_chunked(source, params: Parameters | None = None, *, options=None, calibrate="auto",
                     chunk: float = CHUNK, overlap: float | None = None,
                     progress: Callable[[int, int], None] | None = None, profile_file: TextIO | None = None,
                     profile_points: int = 200_000, on_chunk: Callable[[Record, int, int, int], None] | None = None,
                     name: str = "chunk", memory_limit: float | None = None) -> Estimate:
    """Joints and profiles of a long record, estimated in chunks (module docstring).

    Parameters
    ----------
    source : Record or RecordReader
        The record in memory (sliced, no copies), or a file read by slices
        (:func:`maglevsim.records.reader.open_record`).
    params : Parameters, optional
        The vehicle told (default Table 1), as :func:`~.estimator.estimate_smoother`'s.
    options : SmootherOptions or mapping, optional
        The smoother's settings, as :func:`~.estimator.estimate_smoother`'s.
    calibrate : {"auto", "on", "report", "off", True, False, None} or a calibration
        As :func:`~.estimator.estimate_smoother`'s; a calibration object is applied to every window.
    chunk : float, [s]
        A core's length; a record up to 1.5 times as long is one window, the whole record.
    overlap : float, optional, [s]
        How far a window reaches past its core (default :func:`overlap_for` at the first window's
        speed); at most a third of ``chunk``.
    progress : callable ``progress(done, total)``, optional
        Called with the samples whose cores are done and the record's samples.
    profile_file : text file, optional
        Where the profile's rows (:data:`PROFILE_HEADER`) are written as each core is done; the
        estimate's ``x``, ``profile`` and ``profile_std`` then hold every k-th row, at most about
        ``profile_points`` (a figure's), not the whole profile. None: the whole profile is held.
    profile_points : int
        The rows kept in the estimate when ``profile_file`` is given.
    on_chunk : callable ``on_chunk(record, w0, c0, c1)``, optional
        Called with each window's record (the samples ``w0 ..`` of the record) and its core's samples
        (``c0 .. c1 - 1``), in order (a caller's overview of the record, for a figure).
    name : str
        The option named in the messages about ``chunk`` (``"--chunk"`` on the command line).
    memory_limit : float, optional, [bytes]
        The memory a window may hold (default :func:`maglevsim.ranges.memory_limit`).

    Returns
    -------
    Estimate
        ``info["chunks"]``: ``count``, ``chunk_s``, ``overlap_s``, ``cores_s`` (each core's first
        and last time), ``speed_scale_used`` per window, and whether the profile was written
        (``profile_rows``, the rows written; ``profile_every``, the estimate's stride).

    Raises
    ------
    InputError
        ``chunk`` or ``overlap`` is not a duration > 0 s, or the overlap is too long for the chunk.
    RecordError
        A window needs more memory than the limit (naming ``name``), or as
        :func:`~.estimator.estimate_smoother`.
    """
    started = time.perf_counter()
    o, p, calibrate = _settings(options, params, calibrate)
    if not (isinstance(chunk, (int, float)) and not isinstance(chunk, bool) and chunk > 0 and math.isfinite(chunk)):
        raise InputError(f"{name}: expected a duration > 0 s, got {chunk!r}")
    if isinstance(source, Record):
        from ...records.reader import _WholeReader

        reader = _WholeReader(source)
    else:
        reader = source
    n, dt = reader.n, reader.dt
    core = max(2, int(round(chunk / dt)))
    first = reader.read(0, min(n, int(round(1.5 * core)) + 1) if n > 1.5 * core else n)
    if first.speed is None:
        raise RecordError(f"{reader.source}: no speed: give --speed or a 'speed' column [m/s]")
    v0 = float(np.median(first.speed))
    ov_s = overlap_for(p, o, v0) if overlap is None else overlap
    if not (isinstance(ov_s, (int, float)) and ov_s > 0):
        raise InputError(f"overlap: expected a duration > 0 s, got {ov_s!r}")
    whole = n <= 1.5 * core
    if not whole and ov_s > chunk / 3:
        raise InputError(f"{name}: {chunk:g} s is too short for the overlap of {ov_s:g} s at each end (the "
                         f"smoother's transient and a joint's window at {v0:.3g} m/s); give at least {3 * ov_s:.3g} s")
    ov = int(math.ceil(ov_s / dt))
    plan = [(0, 0, n, n)] if whole else plan_chunks(n, core, ov)
    channels = len(first.channels)
    window = max(w1 - w0 for w0, _, _, w1 in plan)
    held = 0.0 if profile_file is not None else 40.0 * n        # a profile point per sample
    check_memory(chunk_memory(window, channels) + held, key=name, error=RecordError, limit=memory_limit,
                 advice=f"give a shorter {name} (the record's windows are {window * dt:.4g} s of "
                        f"{channels} channels)")
    if progress is not None:
        progress(0, n)
    # -- once: the calibration, on the record's first calibration_span -----------------------------------
    apply = True
    if isinstance(calibrate, str):
        span = o.calibration_span
        if calibrate != "off" and span is not None and (n - 1) * dt > span:
            m = int(math.floor(span / dt + 1e-9)) + 1
            part = first if m <= first.t.size else reader.read(0, m)
            if m < part.t.size:
                part = Record(part.t[:m], {c: x[:m] for c, x in part.channels.items()}, part.speed[:m], part.start,
                              part.source)
        else:
            part = first if whole else reader.read(0, n) if calibrate != "off" else first
        calibration, cal_notes = _calibrated(part, p, o, calibrate)
        apply, label = calibrate in ("auto", "on"), LABELS[calibrate]
        del part
    else:
        calibration, cal_notes, label = calibrate, (), "model"
    # -- per window ---------------------------------------------------------------------------------------
    joints, notes, cores, scales, chi2 = [], [], [], [], []
    base_info: dict = {}
    band = [0.0, math.inf]
    chain = None
    x_start, x_std_start = None, 0.0         # the window's start by the window before, and its error
    grid0 = step = None
    boundary = -math.inf
    rows_written, kept, gaps = 0, [], []
    seam, level = None, np.zeros(2)
    anchor, stops = None, []                 # (time, position) of the seam before; each window's stops
    channels_used: tuple = ()
    stride = 1
    if profile_file is not None:
        profile_file.write(PROFILE_HEADER + "\n")
    for i, (w0, c0, c1, w1) in enumerate(plan):
        rec = first if (i == 0 and w1 <= first.t.size and w0 == 0) else reader.read(w0, w1)
        if i == 0 and w1 < rec.t.size:
            rec = Record(rec.t[:w1], {c: x[:w1] for c, x in rec.channels.items()}, rec.speed[:w1], rec.start,
                         rec.source)
        if x_start is not None:
            rec = Record(rec.t, rec.channels, rec.speed, x_start, rec.source)
        if on_chunk is not None:
            on_chunk(rec, w0, c0, c1)
        state: dict = {}
        est = _estimate(rec, p, o, calibration, apply, label, fixed_chain=chain, state=state)
        chain = state["chain"]
        t_c0, t_c1 = rec.t[c0 - w0], rec.t[min(c1, w1 - 1) - w0]
        if anchor is not None:
            # the window's positions continue the window before's at the seam: its own speed scale
            # integrated from the window's start would leave them off there by the two scales'
            # difference over the overlap (centimetres)
            est, state = _shifted(est, state, anchor[1] - float(state["x_at"](anchor[0])))
        stops.extend(((est.info.get("speed_pieces") or {}).get(k, []) for k in ("not_estimated_s",
                                                                                   "not_estimated_m")))
        last = i == len(plan) - 1 or state["cut"]
        carried = x_std_start if i else 0.0
        for j in est.joints:
            if (i == 0 or j.t >= t_c0) and (last or j.t < t_c1):
                joints.append(dataclasses.replace(j, x_std=j.x_std + carried) if math.isfinite(j.x_std) else j)
        for note in est.notes:
            if note not in notes:
                notes.append(note)
        if i == 0:
            base_info, channels_used = dict(est.info), est.channels
            first = None
            kin = est.info.get("kinematic_heights")
            if kin is not None:             # the kinematic fit's rail, chosen on the first window, kept
                o = o.replace(**{k: v for k, v, told in (
                    ("height_rail_scale", kin["rail_scale"], o.height_rail_scale),
                    ("height_rail_shortest", kin["rail_shortest_m"], o.height_rail_shortest)) if told == "auto"})
        chi2.append((state["samples"], est.info.get("innovation_chi2", math.nan)))
        scales.append(est.info.get("speed_scale_used"))
        band = [max(band[0], est.band[0]), min(band[1], est.band[1])]
        cores.append([float(t_c0), float(rec.t[c1 - 1 - w0])])
        # the profile: the global grid's points within this core
        if est.x.size:
            if grid0 is None:
                grid0 = float(est.x[0])
                step = float(est.x[1] - est.x[0]) if est.x.size > 1 else float(v0 * dt)
                total = max(1, int(n * v0 * dt / step))
                stride = max(1, int(math.ceil(total / profile_points))) if profile_file is not None else 1
            hi = math.inf if last else float(state["x_at"](t_c1))
            lo_x, hi_x = max(boundary, float(est.x[0])), min(hi, float(est.x[-1]))
            k = np.arange(math.floor((lo_x - grid0) / step), math.ceil((hi_x - grid0) / step) + 1)
            xg = grid0 + k * step
            sel = (xg >= lo_x) & (xg <= hi_x) & (xg < hi)
            k, xg = k[sel], xg[sel]
            if not last and est.x[-1] < hi:
                gaps.append([float(est.x[-1]), hi])
            if seam is not None:          # the level: the window before's over their common stretch
                xs, ps = seam
                both = (xs >= est.x[0]) & (xs <= est.x[-1])
                if both.any():
                    mine = np.column_stack([np.interp(xs[both], est.x, est.profile[:, r]) for r in range(2)])
                    level = np.median(ps[both] - mine, axis=0)
            if k.size:
                prof = level + np.column_stack([np.interp(xg, est.x, est.profile[:, r]) for r in range(2)])
                std = (np.column_stack([np.interp(xg, est.x, est.profile_std[:, r]) for r in range(2)])
                       if est.profile_std is not None else np.full((k.size, 2), math.nan))
                if profile_file is not None:
                    np.savetxt(profile_file, np.column_stack([xg, prof, std]), delimiter=",", fmt="%.9g")
                    sel = (k % stride) == 0
                    kept.append((xg[sel], prof[sel], std[sel]))
                else:
                    kept.append((xg, prof, std))
                rows_written += k.size
            boundary = hi
            if not last:                   # this window's profile past the seam, on its level
                past = np.abs(est.x - hi) <= SEAM
                seam = (est.x[past].copy(), level + est.profile[past])
        if not last:
            t_next = rec.t[plan[i + 1][0] - w0]
            x_start = float(state["x_at"](t_next))
            anchor = (float(t_c1), float(state["x_at"](t_c1)))
            own = float(np.asarray(state["x_std_at"](t_next)).ravel()[0])
            x_std_start = carried + own if math.isfinite(own) else carried
        del rec, est, state
        if progress is not None:
            progress(c1 if not last else n, n)
        if last:
            break
    xg = np.concatenate([k[0] for k in kept]) if kept else np.zeros(0)
    prof = np.concatenate([k[1] for k in kept]) if kept else np.zeros((0, 2))
    std = np.concatenate([k[2] for k in kept]) if kept else np.zeros((0, 2))
    joints.sort(key=lambda j: (j.rail, j.x))
    w = np.array([s for s, _ in chi2], dtype=float)
    c = np.array([x for _, x in chi2], dtype=float)
    info = dict(base_info)
    if "speed_pieces" in info:
        times, metres = _merged(stops[0::2]), _merged(stops[1::2])
        info["speed_pieces"] = {**info["speed_pieces"], "not_estimated_s": times, "not_estimated_m": metres}
    info.update(runtime_s=time.perf_counter() - started,
                innovation_chi2=float(np.sum(w * c) / np.sum(w)) if np.sum(w) else math.nan,
                chunks={"count": len(cores), "chunk_s": float(chunk) if not whole else None,
                        "overlap_s": float(ov_s) if not whole else 0.0, "cores_s": cores,
                        "speed_scale_used": scales, "calibrated_on": "the record's first calibration_span",
                        "chain_from": "the first window", "profile_rows": rows_written,
                        "profile_every": stride, "profile_gaps_m": gaps})
    if not math.isfinite(band[1]) or band[1] < band[0]:
        band = [band[0], band[0]]
    return Estimate(label, tuple(joints), xg, prof, (float(band[0]), float(band[1])), tuple(notes) + tuple(cal_notes),
                    channels_used, info, std)


def _shifted(est: Estimate, state: dict, delta: float) -> tuple[Estimate, dict]:
    """A window's estimate with every position moved by ``delta`` [m]."""
    if delta == 0.0:
        return est, state
    joints = tuple(dataclasses.replace(j, x=j.x + delta) for j in est.joints)
    info = dict(est.info)
    if "speed_pieces" in info:
        pieces = dict(info["speed_pieces"])
        pieces["not_estimated_m"] = [[a + delta, b + delta] for a, b in pieces.get("not_estimated_m", [])]
        info["speed_pieces"] = pieces
    x_at = state["x_at"]
    state = {**state, "x_at": lambda tt: np.asarray(x_at(tt)) + delta}
    return dataclasses.replace(est, joints=joints, x=est.x + delta, info=info), state


def _merged(lists) -> list[list[float]]:
    """The union of the windows' stretches (each a list of [start, end]), overlaps joined."""
    spans = sorted((float(a), float(b)) for spans in lists for a, b in spans)
    out: list[list[float]] = []
    for a, b in spans:
        if out and a <= out[-1][1]:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return out
