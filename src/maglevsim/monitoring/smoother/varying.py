"""The full-band smoother on a record whose speed changes: pieces of nearly constant speed.

The vehicle's loop does not depend on its speed; what does is how the rails reach it in time: the
rail's spectrum in time (``v`` times its spectrum in space), a joint's transition (``length /
v``) and the lag from a front corner to its rear one (``l_v / v``). The smoother's models are
time-invariant (its gains are those of a steady state, :mod:`.kalman`), so a record of a vehicle
accelerating, braking or stopping is estimated in *pieces*, each within ``speed_band`` of its
own median speed, and each piece with the models at that speed::

    speed    /‾‾‾‾‾‾‾‾‾‾‾\\___/‾‾‾‾‾
    cores    |a|b|c|d|  e  |f|g|h| |i|j|k|  l  |     (each within speed_band of its median)
    window d     |<--|d|-->|                        (reaching ``margin`` of track past its core)

1. **Once, on the whole record** (:func:`~.estimator._estimate`, before it comes here): the
   calibration applied, the linear stretch, the speed's scale from the front-to-rear lag (which
   works at a changing speed, :func:`~.error_model.lag_speed_scale`) and the position error it
   leaves; the positions of every piece are the whole record's, ``x(t) = x_0 + int v dt``.
2. **The pieces**: the speed smoothed over :data:`SMOOTH` seconds; where it is below
   ``min_speed`` (stopping, standing at a station) the record is not estimated; elsewhere cores
   are grown from the start while the smoothed speed's largest value within one stays within
   ``(1 + band) / (1 - band)`` of its smallest. Each core is estimated inside a window that
   reaches :func:`margin` metres of track past it on either side (within the stretch of the
   record the vehicle moves through), the models at the core's median speed
   (:func:`~.estimator._estimate_at`). Each joint's lag from its front to its rear corner is the
   time the rear magnets take to reach it at the record's own speed, exact at any speed. The
   first piece that sees joints identifies the acquisition chain (or compares it with the chain
   told) and chooses the kinematic fit's rail level; the later pieces take them as fixed.
3. **Stitched** as the chunks of a long record are (:mod:`.chunked`): each joint from the piece
   whose core holds the time its front magnets meet it (none lost or found twice at a seam); the
   profile on one grid of the fastest piece's spacing (its ``v dt``: the band's shortest wave,
   ``2.5 v_max dt``, has 2.5 points a wave, as at one speed; the slow pieces' finer spacing would
   only multiply the points, 13 times from 2 to 27 m/s), each point
   from the piece whose core holds it, each piece's level matched to the one before over
   :data:`~.chunked.SEAM` metres about their seam; the band the one every piece claims.

The margin covers a joint's whole fit (both magnets, the kinematic fit's window, the
cross-talk distance) and two of :data:`PIECE_WAVE`. The joints' fits in a piece read only the
joints met within twice ``speed_band`` of its speed; the front corner's own kinematic fit gives
when a joint was met (the templates' lag is the piece's). The profile's longer waves (D1, D2)
rest on many short windows whose levels are matched at their seams: at a changing speed they are
far less certain than at one speed (the joints are not).
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.ndimage

from ...errors import RecordError
from ...parameters import Parameters
from ...records import Record
from ..results import Estimate
from .options import SmootherOptions

__all__ = ["SMOOTH", "PIECE_WAVE", "smoothed_speed", "varying_speed", "margin", "plan_pieces", "estimate_pieces"]

#: The time the speed is averaged over to plan the pieces [s] (the tachometer's white noise out; a
#: vehicle's speed changes by a few per cent in it at most).
SMOOTH = 0.5

#: The wave a piece's window reaches twice past its core [m] (the D1 band's shortest): longer
#: windows reach speeds far from the piece's, whose joints then misfit the models at its speed.
PIECE_WAVE = 3.0


def smoothed_speed(speed: np.ndarray, dt: float) -> np.ndarray:
    """The speed averaged over :data:`SMOOTH` seconds (a moving average, reflected at the ends).

    Parameters
    ----------
    speed : ndarray, shape (n,), [m/s]
    dt : float, [s]

    Returns
    -------
    ndarray, shape (n,), [m/s]
    """
    s = np.asarray(speed, dtype=float)
    width = max(1, int(round(SMOOTH / dt)))
    if width <= 1 or s.size < 2:
        return s.copy()
    return scipy.ndimage.uniform_filter1d(s, size=min(width, s.size), mode="reflect")


def varying_speed(speed, dt: float, band: float) -> bool:
    """Whether a record's smoothed speed strays more than ``band`` from its median anywhere.

    Parameters
    ----------
    speed : ndarray, shape (n,), [m/s], or a float
    dt : float, [s]
    band : float, [1]

    Returns
    -------
    bool
    """
    if np.ndim(speed) == 0:
        return False
    s = smoothed_speed(speed, dt)
    med = float(np.median(s))
    return bool(med <= 0 or np.any(np.abs(s - med) > band * med))


def margin(p: Parameters, o: SmootherOptions) -> float:
    """How far a piece's window reaches past its core [m] (module docstring).

    Parameters
    ----------
    p : Parameters
    o : SmootherOptions

    Returns
    -------
    float, [m]
    """
    return p.l_v + 2 * o.height_window + o.min_separation + o.cross_talk_distance + o.length + 2 * PIECE_WAVE


def plan_pieces(x: np.ndarray, speed: np.ndarray, band: float, min_speed: float, reach: float, *,
                shortest: int = 2) -> tuple[list[tuple[int, int, int, int, float]], list[tuple[int, int]]]:
    """The pieces of a record of changing speed, in samples (module docstring, step 2).

    Parameters
    ----------
    x : ndarray, shape (n,), [m]
        The front magnets' position at each sample (non-decreasing).
    speed : ndarray, shape (n,), [m/s]
        The smoothed speed.
    band : float, [1]
        A core's speeds stay within ``(1 + band) / (1 - band)`` of each other.
    min_speed : float, [m/s]
    reach : float, [m]
        How far a window reaches past its core, within the stretch the vehicle moves through.
    shortest : int
        The fewest samples of a core.

    Returns
    -------
    pieces : list of (w0, c0, c1, w1, v)
        Window ``w0 .. w1 - 1`` around core ``c0 .. c1 - 1``, and the core's median speed ``v``.
    still : list of (s0, s1)
        The stretches below ``min_speed``, samples ``s0 .. s1 - 1``.
    """
    n = speed.size
    moving = speed >= min_speed
    ratio = (1.0 + band) / (1.0 - band) if band < 1 else math.inf
    pieces, still = [], []
    i = 0
    while i < n:
        if not moving[i]:
            j = i + int(np.argmax(moving[i:])) if moving[i:].any() else n
            still.append((i, j))
            i = j
            continue
        end = i + int(np.argmax(~moving[i:])) if (~moving[i:]).any() else n     # this moving stretch's end
        seg0 = i
        while i < end:
            s = speed[i:end]
            hi, lo = np.maximum.accumulate(s), np.minimum.accumulate(s)
            over = hi > ratio * lo
            j = i + (int(np.argmax(over)) if over.any() else s.size)
            j = max(j, min(end, i + shortest))
            w0 = max(seg0, int(np.searchsorted(x, x[i] - reach, side="left")))
            w1 = min(end, int(np.searchsorted(x, x[j - 1] + reach, side="right")))
            pieces.append((w0, i, j, w1, float(np.median(speed[i:j]))))
            i = j
    return pieces, still


def estimate_pieces(record: Record, p: Parameters, o: SmootherOptions, chans, info: dict, position_std, cut_note,
                    calibration, apply_calibration: bool, label: str, *, fixed_chain=None, state: dict | None = None,
                    started: float | None = None) -> Estimate:
    """The smoother on a record of changing speed, in pieces (module docstring).

    Called by :func:`~.estimator._estimate` with the record calibrated, cut to its linear stretch
    and its speed's scale applied.

    Parameters
    ----------
    record : Record
        The whole record (its speed changing; 0 where the vehicle stands).
    p : Parameters
        The vehicle (calibrated, where the calibration is applied).
    o : SmootherOptions
    chans : tuple of str
        The channels estimated on.
    info : dict
        What the estimate reports so far (the calibration, the speed's scale).
    position_std : callable or None
        The position error the speed's scale leaves, of the tachometer's distance [m].
    cut_note : str or None
        The note of a record cut where it leaves the linear range.
    calibration : Calibration or None
    apply_calibration : bool
    label : str
        The estimate's method.
    fixed_chain : Chain, optional
        The acquisition chain taken as it is (else identified on the first piece that sees joints).
    state : dict, optional
        Given what :func:`~.estimator._estimate`'s ``state`` is given, for the whole record.
    started : float, optional, [s]
        ``time.perf_counter()`` at the estimate's start.

    Returns
    -------
    Estimate
        ``info["speed_pieces"]``: ``count``, ``band``, ``min_speed_mps``, ``cores_s`` (each core's
        first and last time), ``speeds_mps`` (each core's speed), ``not_estimated_s`` and
        ``not_estimated_m`` (the stretches below ``min_speed``, in time and in the track).

    Raises
    ------
    RecordError
        The record is nowhere faster than ``min_speed``, or as :func:`~.estimator._estimate_at`.
    """
    from .chunked import SEAM
    from .estimator import _estimate_at

    started = time.perf_counter() if started is None else started
    t, dt = record.t, record.dt
    x_front = record.x_front()
    speed = smoothed_speed(record.speed, dt)
    reach = margin(p, o)
    pieces, still = plan_pieces(x_front, speed, o.speed_band, o.min_speed, reach)
    # a core too short to be estimated on its own (its window under the smoother's shortest record)
    # is estimated with its window, but a window must span 0.4 s
    pieces = [pc for pc in pieces if t[pc[3] - 1] - t[pc[0]] >= 0.4]
    if not pieces:
        raise RecordError(f"{record.source or 'record'}: the vehicle is nowhere faster than min_speed = "
                          f"{o.min_speed:g} m/s for 0.4 s; nothing to estimate")
    joints, notes, cores, speeds, chi2 = [], [], [], [], []
    base_info: dict = {}
    bands, errors = [], []             # each piece's band (None: not computed yet) and its error bars' function
    chain = fixed_chain
    kept, seam, level, boundary = [], None, np.zeros(2), -math.inf
    step = max(v for *_, v in pieces) * dt
    explained, noise = None, []
    for k, (w0, c0, c1, w1, v) in enumerate(pieces):
        sub = Record(t[w0:w1], {c: x[w0:w1] for c, x in record.channels.items()}, record.speed[w0:w1],
                     float(x_front[w0]), record.source)
        st: dict = {}
        t_end = float(t[c1]) if c1 < t.size else math.inf       # the core's end, the next core's start
        est = _estimate_at(sub, p, o, chans, dict(info), position_std, None, calibration, apply_calibration, label,
                           fixed_chain=chain, state=st, started=started, model_speed=v,
                           x_origin=float(x_front[w0] - record.start), own=(float(t[c0]), t_end),
                           error_bars=k == 0)
        acq = est.info.get("acquisition", {})
        if chain is None and (acq.get("identified") or acq.get("told")):
            chain = st["chain"]
        t_c0, t_c1 = t[c0], t[c1 - 1]
        last = k == len(pieces) - 1
        joints += [j for j in est.joints if t_c0 <= j.t < t_end]
        for note in est.notes:
            if note not in notes:
                notes.append(note)
        if not base_info:
            base_info = dict(est.info)
            kin = est.info.get("kinematic_heights")
            if kin is not None:             # the kinematic fit's rail, chosen on the first piece, kept
                o = o.replace(**{key: val for key, val, told in (
                    ("height_rail_scale", kin["rail_scale"], o.height_rail_scale),
                    ("height_rail_shortest", kin["rail_shortest_m"], o.height_rail_shortest)) if told == "auto"})
        chi2.append((st["samples"], est.info.get("innovation_chi2", math.nan)))
        if explained is None:
            explained = np.zeros((t.size, st["explained"].shape[1]))
        explained[w0:w1] += st["explained_own"]            # each joint's response from the piece that owns it
        noise.append((c1 - c0, st["noise"]))
        # the error bars of a piece after the first only where the profile's pass does not give them
        # (:func:`_scheduled_profile`): its band, and its points no stretch of that pass reaches
        bands.append(est.band if k == 0 else None)
        errors.append((est.profile_std[0] if est.profile_std is not None and est.profile_std.shape[0] else
                       np.full(2, math.nan)) if k == 0 else st["error_bars"])
        cores.append([float(t_c0), float(t_c1)])
        speeds.append(float(v))
        # the profile: this core's stretch of track, on its level
        if est.x.size:
            lo_x = max(boundary, float(x_front[c0]), float(est.x[0]))
            hi_x = min(float(x_front[c1]) if c1 < t.size else math.inf, float(est.x[-1]))
            if seam is not None:
                xs, ps = seam
                both = (xs >= est.x[0]) & (xs <= est.x[-1])
                if both.any():
                    mine = np.column_stack([np.interp(xs[both], est.x, est.profile[:, r]) for r in range(2)])
                    level = np.median(ps[both] - mine, axis=0)
                else:
                    level = np.zeros(2)
            if hi_x > lo_x:
                xg = lo_x + step * np.arange(int(math.floor((hi_x - lo_x) / step)) + (1 if last else 0))
                xg = xg[xg <= hi_x]
                prof = level + np.column_stack([np.interp(xg, est.x, est.profile[:, r]) for r in range(2)])
                kept.append((xg, prof, np.full(xg.size, k)))      # a piece's error bars: one row at every point
                boundary = hi_x
            past = np.abs(est.x - hi_x) <= SEAM
            seam = (est.x[past].copy(), level + est.profile[past]) if past.any() else None
    xg = np.concatenate([q[0] for q in kept]) if kept else np.zeros(0)
    prof = np.concatenate([q[1] for q in kept]) if kept else np.zeros((0, 2))
    owner = np.concatenate([q[2] for q in kept]) if kept else np.zeros(0, dtype=int)
    joints.sort(key=lambda j: (j.rail, j.x))

    def piece_errors(k):
        """Piece ``k``'s band and profile standard deviation (shape (2,), [m]), computed once."""
        if callable(errors[k]):
            bands[k], errors[k], _ = errors[k]()
        return bands[k], errors[k]

    std, covered, band = np.zeros((xg.size, 2)), np.zeros(xg.size, dtype=bool), None
    if explained is not None and xg.size:
        # the profile: one pass of the smoother over each stretch the vehicle moves through, its gains
        # scheduled by the pieces' speeds, on the record less the joints' responses
        sig = sum(k * np.asarray(x) for k, x in noise) / sum(k for k, _ in noise)
        prof, std, covered, band = _scheduled_profile(record, p, o, chans, pieces, explained, sig, chain, joints, xg,
                                                      prof)
    for k in np.unique(owner[~covered]):
        std[(owner == k) & ~covered] = piece_errors(int(k))[1]
    if band is None:                    # the band every piece claims
        band = [0.0, math.inf]
        for k in range(len(pieces)):
            b = piece_errors(k)[0]
            band = [max(band[0], b[0]), min(band[1], b[1])]
    w = np.array([s for s, _ in chi2], dtype=float)
    c = np.array([x for _, x in chi2], dtype=float)
    out = dict(base_info)
    lo_v, hi_v = float(np.min(speed)), float(np.max(speed))
    out.update(runtime_s=time.perf_counter() - started, speed_mps=float(np.median(record.speed)),
               innovation_chi2=float(np.sum(w * c) / np.sum(w)) if np.sum(w) else math.nan,
               speed_pieces={"count": len(pieces), "band": float(o.speed_band), "min_speed_mps": float(o.min_speed),
                             "cores_s": cores, "speeds_mps": speeds,
                             "not_estimated_s": [[float(t[a]), float(t[b - 1])] for a, b in still],
                             "not_estimated_m": [[float(x_front[a]), float(x_front[b - 1])] for a, b in still]})
    notes.insert(0, f"the speed changes from {lo_v:.3g} to {hi_v:.3g} m/s: estimated in {len(pieces)} pieces within "
                    f"{o.speed_band:.3g} of their own speeds")
    if still:
        total = sum(float(t[b - 1] - t[a]) for a, b in still)
        notes.insert(1, f"slower than min_speed = {o.min_speed:g} m/s for {total:.3g} s in {len(still)} stretch(es): "
                        f"not estimated there (estimate.json: speed_pieces)")
    if cut_note:
        notes.append(cut_note)
    if not math.isfinite(band[1]) or band[1] < band[0]:
        band = [band[0], band[0]]
    if state is not None:
        X_record = x_front - record.start
        state.update(chain=chain if chain is not None else st.get("chain"), cut=cut_note is not None,
                     samples=t.size, x_at=lambda tt: np.interp(tt, t, x_front),
                     x_std_at=lambda tt: (position_std(np.interp(np.atleast_1d(tt), t, X_record))
                                          if position_std is not None else np.full(np.size(tt), math.nan)))
    return Estimate(label, tuple(joints), xg, prof, (float(band[0]), float(band[1])), tuple(notes), chans, out, std)


#: The speed band of one set of gains in the profile's pass (:func:`_scheduled_profile`): the pieces'
#: cores joined while their speeds stay within it.
PROFILE_BAND = 0.05


def _stretches(pieces) -> list[tuple[int, int, list]]:
    """The moving stretches (consecutive cores) of a plan: (first sample, end, their pieces)."""
    out: list = []
    for pc in pieces:
        if out and out[-1][1] == pc[1]:
            out[-1][1] = pc[2]
            out[-1][2].append(pc)
        else:
            out.append([pc[1], pc[2], [pc]])
    return [tuple(x) for x in out]


def _scheduled_profile(record: Record, p: Parameters, o: SmootherOptions, chans, pieces, explained: np.ndarray,
                       sig: np.ndarray, chain, joints, xg: np.ndarray, prof: np.ndarray):
    """The profile at ``xg`` [m] (module docstring): each moving stretch smoothed in one pass with the
    gains of the model at each group of cores' speed (:func:`~.kalman.predict_scheduled`), the
    front and rear corners averaged in the track coordinate, plus the joints' steps; ``prof``
    where no stretch reaches (there the caller puts the pieces' error bars, and where no stretch
    claims a band, the pieces' band). The error bars: each model's error spectrum
    (:func:`~.error_model.error_spectrum`); the band up to the longest wave within ``tolerance``
    for the model at the record's median speed over its stretch's length (as a record at one
    speed claims it); each point's standard deviation its own model's in that band (a slower
    stretch's larger).

    Returns
    -------
    profile : ndarray, shape (len(xg), 2), [m]
    profile_std : ndarray, shape (len(xg), 2), [m]
        Where ``covered``; 0 elsewhere.
    covered : ndarray of bool, shape (len(xg),)
        The points given their error bars (none where no stretch claims a band).
    band : (float, float) or None, [m]
        None: no stretch claims one.
    """
    from fractions import Fraction

    import scipy.signal

    from ...geometry import RAIL_CORNERS
    from ...inputs import cosine_steps
    from .error_model import band_std, band_std_longest, error_spectrum
    from .kalman import predict_scheduled, smooth_scheduled, steady_gains
    from .model import smoother_model
    from .sampled import sampled_smoother_model

    t, dt = record.t, record.dt
    x_front = record.x_front()
    Y = np.column_stack([record.channels[c] for c in chans])
    rate = o.controller_rate
    options = dict(rail_scale=o.rail_scale, sigma_d=o.sigma_d, tau_d=o.tau_d, drift=o.drift)
    ratio = Fraction(rate * dt).limit_denominator(1000) if rate else None
    models: dict = {}
    model_of: dict = {}                  # a set of gains' id -> its model

    def model(v):
        key = round(math.log(v) / math.log1p(PROFILE_BAND))
        if key not in models:
            vk = (1.0 + PROFILE_BAND) ** key
            m = (sampled_smoother_model(p, chans, vk, rate, sig * math.sqrt(float(ratio)), **options) if rate
                 else smoother_model(p, chans, vk, dt, sig, chain=chain, **options))
            models[key] = (m, steady_gains(m.F, m.H, m.Q, m.R))
        return models[key]

    out, out_std = prof.copy(), np.zeros((xg.size, 2))
    claim_of: dict = {}
    steps = {rail: ([j.x for j in joints if j.rail == rail], [j.height for j in joints if j.rail == rail])
             for rail in RAIL_CORNERS}
    covered, band = np.zeros(xg.size, dtype=bool), None
    spectra, claims, points = {}, [], []
    short = 2.5 * float(np.max(record.speed)) * dt
    for s0, s1, group in _stretches(pieces):
        if t[s1 - 1] - t[s0] < 1.0:
            continue
        free = Y[s0:s1] - Y[s0:s1].mean(axis=0) - explained[s0:s1]
        if ratio is not None:
            free = scipy.signal.resample_poly(free, ratio.numerator, ratio.denominator, axis=0)
        m0 = model(group[0][4])[0]
        tp = t[s0] + np.arange(free.shape[0]) * m0.dt
        keep = tp <= t[s1 - 1]
        free, tp = free[keep], tp[keep]
        segs, k = [], 0
        for i, (_, c0, c1, _, v) in enumerate(group):
            k1 = free.shape[0] if i == len(group) - 1 else int(np.searchsorted(tp, t[c1]))
            if k1 <= k:
                continue
            m, g = model(v)
            if segs and segs[-1][2] is g:
                segs[-1][1] = k1
            else:
                segs.append([k, k1, g, m.H, m.state_scale])
                model_of[id(g)] = m
            k = k1
        # each model's error spectrum and the longest wave it keeps within tolerance over this stretch
        for sg in segs:
            g = sg[2]
            m, key = model_of[id(g)], id(g)
            if key not in spectra:
                vk = m.speed
                longest = max(10.0 * short, vk * (t[s1 - 1] - t[s0]))
                freqs = np.geomspace(vk / (4 * longest), 0.5 / m.dt * 0.999, 400)
                spectra[key] = (vk, freqs, error_spectrum(m, g, freqs, p.l_v / vk))
            if key not in claim_of:                 # a model's claim is the same in every stretch
                vk, freqs, dens = spectra[key]
                lengths = vk / freqs[::-1]
                cand = lengths[lengths > 2 * short]
                claim_of[key] = None
                if cand.size:
                    errs = band_std_longest(freqs, dens, vk, short, cand, vk * dt).max(axis=1)
                    ok = cand[errs <= o.tolerance]
                    claim_of[key] = (vk, float(ok.max()) if ok.size else float(cand[0]))
            if claim_of[key] is not None:
                claims.append(claim_of[key])
        segs = [tuple(sg) for sg in segs]
        rows = m0.rail_rows
        e2, xr = predict_scheduled(segs, free, rows)
        corners = smooth_scheduled(segs, e2, xr, rows)
        if ratio is not None and chain.continuous() is not None:
            tp = tp - chain.delay
        inner = (tp >= t[s0] + o.trim) & (tp <= t[s1 - 1] - o.trim)
        if inner.sum() < 4:
            continue
        xs = np.interp(tp[inner], t, x_front)
        sel = (xg >= xs[0]) & (xg <= xs[-1] - p.l_v)
        # each point's model: the segment its front corners' time falls in
        at = np.interp(xg[sel], xs, tp[inner])
        seg_of = np.searchsorted(tp[[sg[0] for sg in segs]], at, side="right") - 1
        points.append((sel, [id(sg[2]) for sg in segs], np.maximum(seg_of, 0)))
        for r, (rail, (front, rear)) in enumerate(RAIL_CORNERS.items()):
            hf = np.interp(xg[sel], xs, corners[inner, front - 1])
            hr = np.interp(xg[sel], xs - p.l_v, corners[inner, rear - 1])
            out[sel, r] = 0.5 * (hf + hr) + cosine_steps(xg[sel], *steps[rail], o.length)
    if claims:
        # the band of the record's median speed: slower stretches' points then carry the larger
        # errors their models give them in it
        v_mid = float(np.median(record.speed[record.speed >= o.min_speed]))
        band = (short, max(min(claims, key=lambda c: abs(math.log(c[0] / v_mid)))[1], short))
        stds = {key: band_std(freqs, dens, vk, band, vk * dt) for key, (vk, freqs, dens) in spectra.items()}
        for sel, keys, seg in points:
            out_std[sel] = np.array([stds[k] for k in keys]).reshape(-1, 2)[seg]
            covered |= sel
    return out, out_std, covered, band
