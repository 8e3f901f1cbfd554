"""Ingestion of passes: each estimated, registered to the line, cut into segments and stored.

A pass is a folder (``docs/manual/line.md``) with ``measured.csv`` (any record
:func:`maglevsim.records.load_record` reads, with its ``speed`` channel from the tachometer) and
``pass.json`` (``pass_id``, ``line``, ``vehicle``, ``time`` ISO 8601, ``day``, ``direction``,
``chainage_start`` [m] (the odometer's start), ``load`` [kg], ``format``).

:func:`ingest_pass` does it in three steps:

1. :func:`estimate_pass`: the record estimated (:func:`maglevsim.monitoring.estimate`, method
   ``"model"`` by default). This is the costly step, and the one that runs on workers
   (:func:`ingest_folder` with a Dask scheduler);
2. :func:`analyse_pass`: the estimate's joints registered to the line's joint registry
   (:mod:`.register`; the learned landmarks where the line has none), and each waveband's
   segment values (``value_std`` the RMS of the estimate's own ``profile_std`` over the
   segment; NULL where the method gives none), the RMS over each segment of the line of the profile band-passed
   (:func:`maglevsim.monitoring.bands.band_filter`) on the pass's grid, where the estimate's band
   covers the band and the segment lies inside the pass, one longest wavelength in from its ends;
   and the D2 profile's settlement points (:mod:`.settlement`, ``band`` ``settlement``, ``start``
   and ``end`` the point), :data:`~.settlement.SETTLEMENT_TRIM` in from the pass's ends;
3. the pass written to the store in one transaction (:meth:`.SurveyStore.add_pass`).

A pass already in the store is refused before anything is estimated (duplicate), as is a pass of
another line (``pass.json``'s ``line``) or one that cannot be registered
(:class:`~maglevsim.errors.LineError`, one line with the reason); the store is left as it was.
"""

from __future__ import annotations

import json
import math
import time as _time
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import LineError, MaglevError
from ..monitoring.bands import band_filter
from .register import Registration, detections_of, register_joints, stops_of
from .settlement import SETTLEMENT, SETTLEMENT_BAND, SETTLEMENT_TRIM, settlement_fit, settlement_points
from .spec import BANDS, Line
from .store import SurveyStore

__all__ = [
    "QUALITY_MISSED",
    "QUALITY_RMS",
    "EstimatedPass",
    "PassMeta",
    "PassResult",
    "analyse_pass",
    "estimate_pass",
    "ingest_folder",
    "ingest_pass",
    "pass_folders",
    "read_pass_meta",
]

#: Registration residual [m] up to which a pass's quality is ``good``.
QUALITY_RMS = 5e-3
#: Largest share of the registry's joints in a pass's span that a ``good`` pass misses. A joint
#: level to within the estimator's detection floor (tens of um at speed) is missed by every pass:
#: on a line of near-level joints (the example line: steps about 0.1 mm, a quarter under 35 um)
#: a good pass misses about a fifth of them, and a pass that misses half has lost a channel or
#: its speed.
QUALITY_MISSED = 0.4
_RECORD_NAMES = ("measured.csv", "measured.h5", "measured.mat", "record.csv")


@dataclass(frozen=True)
class PassMeta:
    """A pass's ``pass.json``.

    Parameters
    ----------
    pass_id, line, vehicle : str
    time : str
        ISO 8601 (UTC when no offset is given).
    t : float, [s]
        ``time`` in seconds since 1970-01-01 UTC.
    day : int
    direction : str
    chainage_start : float, [m]
        The odometer's chainage at the record's first sample.
    load : float, [kg]
    folder : str
    """

    pass_id: str
    line: str
    vehicle: str
    time: str
    t: float
    day: int
    direction: str
    chainage_start: float
    load: float
    folder: str


def read_pass_meta(folder: str | Path) -> PassMeta:
    """Read and check a pass folder's ``pass.json``.

    Parameters
    ----------
    folder : str or Path
        The pass folder.

    Returns
    -------
    PassMeta

    Raises
    ------
    LineError
        No ``pass.json``, not JSON, or a key missing or malformed (named).
    """
    folder = Path(folder)
    path = folder / "pass.json"
    if not path.is_file():
        raise LineError(f"{folder}: no pass.json (a pass folder holds measured.csv and pass.json)")
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise LineError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(d, dict):
        raise LineError(f"{path}: expected a JSON object")
    if d.get("format", 1) != 1:
        raise LineError(f"{path}: format: expected 1, got {d.get('format')!r} (a newer maglevsim wrote it?)")
    for key in ("pass_id", "line", "time"):
        if not isinstance(d.get(key), str) or not d[key]:
            raise LineError(f"{path}: {key}: expected a non-empty string, got {d.get(key)!r}")
    try:
        when = datetime.fromisoformat(d["time"])
    except ValueError:
        raise LineError(f"{path}: time: expected an ISO 8601 time (\"2026-01-05T08:30:00Z\"), "
                        f"got {d['time']!r}") from None
    if when.tzinfo is None:
        when = when.replace(tzinfo=UTC)
    for key in ("chainage_start", "load"):
        v = d.get(key, 0.0)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise LineError(f"{path}: {key}: expected a number [SI], got {v!r}")
    day = d.get("day", 0)
    if isinstance(day, bool) or not isinstance(day, int):
        raise LineError(f"{path}: day: expected an integer, got {day!r}")
    return PassMeta(pass_id=d["pass_id"], line=d["line"], vehicle=str(d.get("vehicle", "")), time=d["time"],
                    t=when.timestamp(), day=day, direction=str(d.get("direction", "up")),
                    chainage_start=float(d.get("chainage_start", 0.0)), load=float(d.get("load", 0.0)),
                    folder=str(folder))


def _record_file(folder: Path) -> Path:
    for name in _RECORD_NAMES:
        if (folder / name).is_file():
            return folder / name
    raise LineError(f"{folder}: no record (expected one of {', '.join(_RECORD_NAMES)})")


@dataclass(frozen=True, eq=False)
class EstimatedPass:
    """A pass's metadata, its estimate, and the speeds of its record.

    Parameters
    ----------
    meta : PassMeta
    estimate : maglevsim.monitoring.Estimate
    speeds : (float, float, float), [m/s]
        Lowest, mean and highest speed of the record.
    duration : float, [s]
    runtime : float, [s]
        Of the estimation.
    """

    meta: PassMeta
    estimate: object
    speeds: tuple[float, float, float]
    duration: float
    runtime: float


def estimate_pass(folder: str | Path, *, method: str = "model", params=None, options=None,
                  mapping=None) -> EstimatedPass:
    """Estimate one pass (step 1 of the module docstring): runs where the work is (a worker).

    Parameters
    ----------
    folder : str or Path
        The pass folder.
    method : str
        Any method :func:`maglevsim.monitoring.estimate` takes.
    params : maglevsim.Parameters, optional
        The nominal vehicle (default Table 1).
    options : mapping, optional
        Of the method.
    mapping : optional
        The record's mapping file (:func:`maglevsim.records.load_record`).

    Returns
    -------
    EstimatedPass
    """
    from ..monitoring import estimate
    from ..records import load_record

    meta = read_pass_meta(folder)
    record = load_record(_record_file(Path(folder)), mapping, start=meta.chainage_start)
    if record.speed is None:
        raise LineError(f"{folder}: the record has no speed channel (the tachometer's speed is needed)")
    t0 = _time.perf_counter()
    est = estimate(record, params, method=method, options=options)
    runtime = _time.perf_counter() - t0
    sp = record.speed
    return EstimatedPass(meta=meta, estimate=est, speeds=(float(sp.min()), float(sp.mean()), float(sp.max())),
                         duration=float(record.t[-1] - record.t[0]), runtime=runtime)


@dataclass(frozen=True, eq=False)
class PassResult:
    """What a pass puts in the store.

    Parameters
    ----------
    row : dict
        The ``passes`` row.
    joints : DataFrame
        Its ``joints`` rows.
    segments : DataFrame
        Its ``segments`` rows.
    registration : Registration
    landmarks : DataFrame or None
        The learned registry after the pass (lines without a registry).
    """

    row: dict
    joints: pd.DataFrame
    segments: pd.DataFrame
    registration: Registration
    landmarks: pd.DataFrame | None = field(default=None)


def _strongest(det: pd.DataFrame, *, merge: float) -> pd.DataFrame:
    """The detections less those within ``merge`` of a larger one of the same rail (a joint seen
    twice, or ringing beside it: girders are metres long)."""
    parts = []
    for _, g in det.groupby("rail"):
        x, h = g["x"].to_numpy(float), np.abs(g["height"].to_numpy(float))
        kept: list[int] = []
        for i in np.argsort(-h):
            if all(abs(x[i] - x[k]) >= merge for k in kept):
                kept.append(int(i))
        parts.append(g.iloc[sorted(kept)])
    return pd.concat(parts).sort_values("x").reset_index(drop=True) if parts else det.iloc[:0]


def _update_landmarks(land: pd.DataFrame, reg: Registration, *, merge: float = 1.0, margin: float = 30.0):
    """The learned registry after one more pass: the running mean of each covered landmark's
    position in the pass's odometer frame (:func:`maglevsim.line.register.build_registry`), the
    pass's unexplained joints as new landmarks."""
    land = land.copy()
    chain = land["chainage"].to_numpy(float)
    lo, hi = reg.values.min() - margin, reg.values.max() + margin
    cov = (chain >= lo) & (chain <= hi)
    xi = np.asarray(reg.position(chain), dtype=float)
    n = land["covered"].to_numpy(float)
    mean = chain.copy()
    m2 = land["chainage_std"].fillna(0.0).to_numpy(float) ** 2 * n
    n1 = n + cov
    delta = np.where(cov, xi - mean, 0.0)
    mean = mean + np.where(cov, delta / np.maximum(n1, 1), 0.0)
    m2 = m2 + np.where(cov, delta * (xi - mean), 0.0)
    seen = {int(j) for j in reg.matches.loc[reg.matches["joint_id"] >= 0, "joint_id"]}
    land["chainage"] = mean
    land["covered"] = n1.astype(int)
    land["chainage_std"] = np.sqrt(m2 / np.maximum(n1, 1))
    land["passes"] = land["passes"].to_numpy(int) + np.array([int(j) in seen for j in land["joint_id"]], dtype=int)
    new = reg.matches[reg.matches["joint_id"] < 0]
    rows = []
    next_id = int(land["joint_id"].max()) + 1 if len(land) else 1
    for rail, c in zip(new["rail"], new["chainage"]):
        same = land["rail"].to_numpy(str) == rail
        if same.any() and np.min(np.abs(land["chainage"].to_numpy(float)[same] - c)) < merge:
            continue
        rows.append((next_id, rail, float(c), 0.0, 1, 1))
        next_id += 1
    if rows:
        land = pd.concat([land, pd.DataFrame(rows, columns=land.columns)], ignore_index=True)
    return land


def _segments(line: Line, est, reg: Registration) -> pd.DataFrame:
    x = np.asarray(est.x, dtype=float)
    rows = []
    if x.size < 8:
        return pd.DataFrame(rows, columns=["segment_id", "rail", "band", "start", "end", "value", "value_std"])
    c = np.asarray(reg.chainage(x), dtype=float)
    lo_e, hi_e = est.band
    dx = (x[-1] - x[0]) / (x.size - 1)
    # each segment's mean squares from running sums over the points in chainage order (a pass of
    # 10 km on a 1 mm grid has 10^7 points: no mask per segment)
    order = np.argsort(c, kind="stable")
    cs = c[order]
    std_sorted = (np.asarray(est.profile_std, dtype=float)[order] if est.profile_std is not None
                  else np.full((cs.size, 2), np.nan))
    d2 = None
    for band, (lo, hi) in BANDS.items():
        # the estimate must claim the band (its shortest wave within two grid steps of the band's)
        if hi > hi_e * 1.0001 or (lo > 0 and lo < lo_e * 0.9999) or (lo == 0 and lo_e > 2.5 * dx):
            continue
        filt = band_filter(x, np.asarray(est.profile, dtype=float), (lo, hi))
        if (lo, hi) == SETTLEMENT_BAND:
            d2 = filt
        trim = hi
        inner = (c >= c[0] + trim) & (c <= c[-1] - trim)
        if not inner.any():
            continue
        first, last = c[inner][0], c[inner][-1]
        both = np.column_stack([filt[order], std_sorted])
        sums = np.zeros((cs.size + 1, 4))
        sums[1:] = np.cumsum(np.nan_to_num(both, nan=0.0) ** 2, axis=0)
        gaps = np.zeros((cs.size + 1, 4))          # a segment with a NaN point is NaN, as its mean would be
        gaps[1:] = np.cumsum(np.isnan(both), axis=0)
        step = line.segments[band]
        starts = np.asarray(line.segment_starts(band), dtype=float)
        ends = np.minimum(starts + step, line.chainage_end)
        i0, i1 = np.searchsorted(cs, starts, side="left"), np.searchsorted(cs, ends, side="left")
        for k, (s, e, a, b) in enumerate(zip(starts, ends, i0, i1)):
            if s < first or e > last or b - a < 4:
                continue
            rms = np.where(gaps[b] > gaps[a], np.nan, np.sqrt(np.maximum(sums[b] - sums[a], 0.0) / (b - a)))
            for r, rail in enumerate(("left", "right")):
                rows.append((k, rail, band, float(s), float(e), float(rms[r]), float(rms[2 + r])))
    if d2 is not None:
        points = settlement_points(line.chainage_start, line.chainage_end)
        keep, depth, depth_std = settlement_fit(x, d2, est.profile_std, c, points, trim=SETTLEMENT_TRIM)
        for k, a, sa in zip(keep, depth, depth_std):
            for r, rail in enumerate(("left", "right")):
                if math.isfinite(a[r]):
                    rows.append((int(k), rail, SETTLEMENT, float(points[k]), float(points[k]), float(a[r]),
                                 float(sa[r])))
    return pd.DataFrame(rows, columns=["segment_id", "rail", "band", "start", "end", "value", "value_std"])


def analyse_pass(line: Line, ep: EstimatedPass, *, landmarks: pd.DataFrame | None = None,
                 registration: dict | None = None) -> PassResult:
    """Register an estimated pass and cut its profile into segments (step 2 of the module docstring).

    Parameters
    ----------
    line : Line
    ep : EstimatedPass
    landmarks : DataFrame, optional
        The learned registry (``joint_id``, ``rail``, ``chainage``, ``chainage_std``, ``passes``,
        ``covered``), used where the line has no girders; None or empty: this pass starts it.
    registration : dict, optional
        Options of :func:`maglevsim.line.register.register_joints`.

    Returns
    -------
    PassResult

    Raises
    ------
    LineError
        A pass of another line, or one that cannot be registered.
    """
    meta, est = ep.meta, ep.estimate
    where = f"{meta.pass_id}"
    if meta.line != line.name:
        raise LineError(f"{where}: the pass is of line {meta.line!r}, not {line.name!r} (pass.json's line)")
    det = detections_of(est)
    registry = line.joints
    registration = {"breaks": stops_of(est), **(registration or {})}
    new_land = None
    if len(registry):
        reg = register_joints(det, registry, where=where, **(registration or {}))
    elif landmarks is None or len(landmarks) == 0:
        if len(det) < 6:
            raise LineError(f"{where}: cannot start a joint registry: too few joints detected ({len(det)})")
        first = _strongest(det, merge=1.0)
        new_land = pd.DataFrame({"joint_id": np.arange(1, len(first) + 1), "rail": first["rail"].to_numpy(str),
                                 "chainage": first["x"].to_numpy(float), "chainage_std": 0.0, "passes": 1,
                                 "covered": 1})
        reg = register_joints(det, new_land, where=where, **{"min_share": 0.0, **(registration or {})})
    else:
        reg = register_joints(det, landmarks, where=where, **(registration or {}))
        new_land = _update_landmarks(landmarks, reg)
    m = reg.matches
    joints = pd.DataFrame({"joint_id": m["joint_id"].to_numpy(np.int64), "rail": m["rail"].to_numpy(str),
                           "chainage": m["chainage"].to_numpy(float), "x": m["x"].to_numpy(float),
                           "step": det["height"].to_numpy(float), "step_std": det["height_std"].to_numpy(float),
                           "x_std": np.full(len(m), max(reg.rms, 1e-4))})
    segments = _segments(line, est, reg)
    n_det = len(det)
    matched = reg.matched
    share = matched / n_det if n_det else 0.0
    good = reg.rms <= QUALITY_RMS and share >= 0.8 and reg.missed <= QUALITY_MISSED * (matched + reg.missed)
    cal = est.info.get("calibration") if isinstance(est.info, dict) else None
    row = {"pass_id": meta.pass_id, "line": meta.line, "vehicle": meta.vehicle, "time": meta.time, "t": meta.t,
           "day": meta.day, "direction": meta.direction, "speed_min": ep.speeds[0], "speed_mean": ep.speeds[1],
           "speed_max": ep.speeds[2], "duration": ep.duration, "method": est.method,
           "calibration": json.dumps(cal, default=float) if cal else None, "scale": reg.scale, "offset": reg.offset,
           "registration_rms": reg.rms, "registration_worst": reg.worst, "joints_detected": n_det,
           "joints_matched": matched, "joints_missed": reg.missed, "quality": "good" if good else "poor",
           "source": meta.folder, "ingested": datetime.now(UTC).isoformat(timespec="seconds")}
    return PassResult(row=row, joints=joints, segments=segments, registration=reg, landmarks=new_land)


def ingest_pass(store: SurveyStore, line: Line, folder: str | Path, *, method: str = "model", params=None,
                options=None, mapping=None, registration: dict | None = None) -> PassResult:
    """Estimate, register and store one pass (module docstring).

    Parameters
    ----------
    store : SurveyStore
    line : Line
    folder : str or Path
        The pass folder.
    method : str
        The estimator (:func:`estimate_pass`).
    params : maglevsim.Parameters, optional
        The nominal vehicle.
    options : mapping, optional
        Of the method.
    mapping : optional
        The record's mapping file.
    registration : dict, optional
        Options of :func:`maglevsim.line.register.register_joints`.

    Returns
    -------
    PassResult

    Raises
    ------
    LineError
        A duplicate pass, a pass of another line, a pass that cannot be registered; the store is
        left as it was.
    """
    meta = read_pass_meta(folder)
    _check_new(store, line, meta)
    ep = estimate_pass(folder, method=method, params=params, options=options, mapping=mapping)
    return _store(store, line, ep, registration)


def _check_new(store: SurveyStore, line: Line, meta: PassMeta) -> None:
    if meta.line != line.name:
        raise LineError(f"{meta.pass_id}: the pass is of line {meta.line!r}, not {line.name!r} (pass.json's line)")
    if store.has_pass(meta.pass_id):
        raise LineError(f"{meta.pass_id}: duplicate pass: it is in the store already")


def _store(store: SurveyStore, line: Line, ep: EstimatedPass, registration) -> PassResult:
    res = analyse_pass(line, ep, landmarks=store.landmarks() if not len(line.joints) else None,
                       registration=registration)
    store.add_pass(res.row, res.joints, res.segments, res.landmarks)
    return res


def pass_folders(folder: str | Path) -> list[Path]:
    """The pass folders under ``folder`` (a survey's ``passes/``, or a folder of pass folders), sorted.

    A folder that is itself a pass (it has ``pass.json``) is the one pass.

    Parameters
    ----------
    folder : str or Path

    Returns
    -------
    list of Path
    """
    folder = Path(folder)
    if (folder / "pass.json").is_file():
        return [folder]
    base = folder / "passes" if (folder / "passes").is_dir() else folder
    if not base.is_dir():
        raise LineError(f"{folder}: no such folder of passes")
    return sorted(p.parent for p in base.glob("*/pass.json"))


@dataclass(frozen=True)
class IngestSummary:
    """What :func:`ingest_folder` did.

    Parameters
    ----------
    ingested : tuple of str
        Passes ingested.
    skipped : tuple of str
        Passes in the store already.
    refused : tuple of (str, str)
        ``(pass folder, reason)`` of each pass refused.
    """

    ingested: tuple[str, ...]
    skipped: tuple[str, ...]
    refused: tuple[tuple[str, str], ...]


def ingest_folder(store: SurveyStore, line: Line, folder: str | Path, *, method: str = "model", params=None,
                  options=None, mapping=None, registration: dict | None = None, scheduler: str | None = None,
                  progress=None) -> IngestSummary:
    """Ingest every pass under ``folder``, resumably: passes in the store already are skipped.

    The passes are ingested in time order (``pass.json``'s ``time``), so a learned registry grows as
    it would pass by pass. With ``scheduler`` (a Dask scheduler's address) the estimations run on
    the cluster's workers and the registrations and writes in this process, as each estimate
    comes back (in time order); a pass refused (it cannot be registered, it is of another line,
    its record is unreadable) is reported and the others go on.

    Parameters
    ----------
    store : SurveyStore
    line : Line
    folder : str or Path
        A pass folder, a folder of them, or a survey folder (:func:`pass_folders`).
    method : str
        The estimator (:func:`estimate_pass`).
    params : maglevsim.Parameters, optional
        The nominal vehicle.
    options : mapping, optional
        Of the method.
    mapping : optional
        The records' mapping file.
    registration : dict, optional
        Options of :func:`maglevsim.line.register.register_joints`.
    scheduler : str, optional
        ``tcp://host:port`` of a Dask scheduler (:func:`maglevsim.campaign.scheduler.check_scheduler`).
    progress : callable, optional
        Called ``progress(done, total, pass_id, status)`` after each pass.

    Returns
    -------
    IngestSummary
    """
    folders = pass_folders(folder)
    metas, refused = [], []
    for f in folders:
        try:
            metas.append(read_pass_meta(f))
        except LineError as exc:
            refused.append((str(f), str(exc)))
    metas.sort(key=lambda m: (m.t, m.pass_id))
    have = store.pass_ids()
    todo = [m for m in metas if m.pass_id not in have]
    skipped = tuple(m.pass_id for m in metas if m.pass_id in have)
    ingested = []
    total = len(todo)

    def done(k, m, status):
        if progress is not None:
            progress(k, total, m.pass_id, status)

    kwargs = {"method": method, "params": params, "options": options, "mapping": mapping}
    if scheduler is None:
        for k, m in enumerate(todo, 1):
            try:
                _check_new(store, line, m)
                _store(store, line, estimate_pass(m.folder, **kwargs), registration)
                ingested.append(m.pass_id)
                done(k, m, "ingested")
            except MaglevError as exc:
                refused.append((m.folder, str(exc)))
                done(k, m, "refused")
        return IngestSummary(tuple(ingested), skipped, tuple(refused))
    from ..campaign.scheduler import check_scheduler

    check_scheduler(scheduler)
    import distributed

    client = distributed.Client(scheduler, set_as_default=False)
    try:
        futures = [client.submit(estimate_pass, m.folder, pure=False, **kwargs) for m in todo]
        for k, (m, fut) in enumerate(zip(todo, futures), 1):
            try:
                ep = fut.result()
                _check_new(store, line, m)
                _store(store, line, ep, registration)
                ingested.append(m.pass_id)
                done(k, m, "ingested")
            except MaglevError as exc:
                refused.append((m.folder, str(exc)))
                done(k, m, "refused")
    finally:
        client.close()
    return IngestSummary(tuple(ingested), skipped, tuple(refused))


__all__ += ["IngestSummary"]
