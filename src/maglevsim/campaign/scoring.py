"""Scoring a monitoring estimator over a campaign dataset.

For every scenario that ran, the estimator (:data:`maglevsim.monitoring.METHODS`) gets a
:class:`~maglevsim.monitoring.Record` of the stored noisy channels (``g1_meas..a4_meas`` as
``g1..a4``), the speed of the scenario's motion at the logged times and the front magnets'
start position; its steps are scored against the stored joints and its profile against the
stored rail inputs (:mod:`maglevsim.monitoring.score`: matched within a tolerance on the same
rail, heights and positions compared).

The table per scenario has the drawn values beside the scores. The table by quantity pools
the scenarios of each bin of each drawn quantity (equal-count bins of a numeric quantity, one
bin per value of a choice): recall = matched / true and precision = matched / detected over the
bin, RMS errors over every matched step of the bin, the largest error, and the RMS of the
scenarios' profile errors.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import multiprocessing
import os
import tomllib
from dataclasses import dataclass
from typing import Callable

import numpy as np
import pandas as pd

from ..errors import CampaignError, MaglevError
from ..geometry import RAIL_CORNERS
from ..parameters import PARAMETER_SPEC, Parameters
from .store import check_format, open_dataset, read_table, read_text, scenario_name

__all__ = ["CampaignScores", "score_campaign", "vehicle_parameters", "METRICS"]

#: Score columns of the table per scenario (SI units in the names).
METRICS = ("n_true", "n_detected", "n_matched", "recall", "precision", "height_rmse_m", "height_max_error_m",
           "position_rmse_m", "position_max_error_m", "profile_rmse_m")


@dataclass(frozen=True, eq=False)
class CampaignScores:
    """Scores of one method over a campaign.

    Parameters
    ----------
    method : str
    per_scenario : DataFrame
        One row per scenario that ran: ``index``, the drawn values (columns ``"path [unit]"``),
        :data:`METRICS`, and ``error`` (why the estimator gave nothing, or ``""``).
    by_quantity : DataFrame
        ``quantity, bin, low, high, scenarios, estimated``, the pooled ``n_*``, ``recall``,
        ``precision``, ``height_rmse_m``, ``height_max_error_m``, ``position_rmse_m``,
        ``profile_rmse_m``; first the row ``quantity = "all"``.
    skipped : int
        Scenarios not scored (failed or not yet run).
    """

    method: str
    per_scenario: pd.DataFrame
    by_quantity: pd.DataFrame
    skipped: int


def vehicle_parameters(scenario_text: str) -> Parameters:
    """The vehicle of a stored scenario (its parameter keys are inline).

    Parameters
    ----------
    scenario_text : str
        The scenario's TOML text as stored in the dataset; its ``[vehicle]`` keys that are
        parameters are read, Table 1 when there are none.

    Returns
    -------
    Parameters
    """
    vehicle = tomllib.loads(scenario_text).get("vehicle", {})
    keys = {k: v for k, v in vehicle.items() if k in PARAMETER_SPEC}
    return Parameters.from_mapping(keys) if keys else Parameters.paper()


def _expand_rails(rail: np.ndarray, x: np.ndarray, height: np.ndarray) -> pd.DataFrame:
    """True joints as ``read_joints`` gives them: a ``both`` joint is one on each rail."""
    df = pd.DataFrame({"rail": np.asarray(rail, dtype=str), "x": x, "height": height})
    both = df[df["rail"] == "both"]
    df = pd.concat([df[df["rail"] != "both"]] + [both.assign(rail=r) for r in RAIL_CORNERS], ignore_index=True)
    return df.sort_values(["rail", "x"]).reset_index(drop=True)


def _score_one(task: dict) -> dict:
    """Estimate and score one scenario (runs in a worker)."""
    from ..monitoring import METHODS
    from ..monitoring.score import score_joints, score_profile
    from ..records import Record

    row = {"index": task["index"]}
    meas, truth, joints = task["measured"], task["truth"], task["joints"]
    true = _expand_rails(joints["rail"], joints["x"], joints["height"])
    t = meas["t"]
    try:
        channels = {name[:-5]: v for name, v in meas.items() if name.endswith("_meas") and name != "speed_meas"}
        # the logger's tachometer when it has one (maglevsim.logger), else the true speed
        speed = meas["speed_meas"] if "speed_meas" in meas else np.interp(t, truth["t"], truth["speed"])
        x0 = float(np.interp(t[0], truth["t"], truth["x_front"]))
        record = Record(t, channels, speed, x0, source=f"scenario {task['index']}")
        est = METHODS[task["method"]](record, task["params"])
    except MaglevError as exc:
        counts = (len(true), 0, 0, 0.0 if len(true) else math.nan, math.nan) + (math.nan,) * 4
        row.update(zip(METRICS, counts + (math.nan,)))
        row["error"] = str(exc).replace("\n", " ")
        return row
    found = pd.DataFrame({"rail": [j.rail for j in est.joints], "x": [j.x for j in est.joints],
                          "height": [j.height for j in est.joints]})
    counts = score_joints(true, found, task["tolerance"])
    h = np.column_stack([truth["h1"], truth["h3"]])        # the front magnets of the left and right rail
    profile = score_profile(est.x, est.profile, truth["x_front"], h, tuple(est.band))
    row.update(zip(METRICS, tuple(counts) + (profile,)))
    row["error"] = ""
    return row


def _init_scorer(parent: int) -> None:
    import threadpoolctl

    from .execute import watch_parent

    watch_parent(parent)
    global _LIMITS
    _LIMITS = threadpoolctl.threadpool_limits(1, user_api="blas")


_LIMITS = None


def score_campaign(path: str | os.PathLike, method: str, *, params: str | Parameters = "base",
                   tolerance: float = 0.1, bins: int = 5, workers: int | None = None,
                   progress: Callable[[int, int], None] | None = None) -> CampaignScores:
    """Run ``method`` over every scenario of a campaign dataset and score it.

    Scenarios are read one at a time as workers free up (memory stays bounded, whatever the
    dataset's size).

    Parameters
    ----------
    path : path
        The dataset (``maglevsim campaign``).
    method : {"model", "double-integration"}
    params : "base", "scenario" or Parameters
        The vehicle the estimator assumes: the base scenario's (default: the spread of drawn
        vehicle parameters then tests its robustness), each scenario's own, or a given one.
    tolerance : float, [m]
        Largest position difference of a matched step.
    bins : int
        Bins per numeric drawn quantity (equal counts).
    workers : int, optional
        Processes (default one per core; 1: this one).
    progress : callable ``progress(done, total)``, optional
    """
    from ..monitoring import METHODS
    from .execute import default_workers

    if method not in METHODS:
        raise CampaignError(f"--method: expected one of {', '.join(METHODS)}, got {method!r}")
    if isinstance(bins, bool) or not isinstance(bins, int) or bins < 1:
        raise CampaignError(f"--bins: expected a number of bins >= 1, got {bins!r}")
    workers = default_workers() if workers is None else workers
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise CampaignError(f"--workers: expected a number of processes >= 1, got {workers!r}")
    if not (isinstance(params, Parameters) or params in ("base", "scenario")):
        raise CampaignError(f"--params: expected 'base', 'scenario' or a parameter file, got {params!r}")
    with open_dataset(path, "r") as f:                   # read-only: the dataset may be on a read-only disk
        check_format(f, path)
        vary = read_text(f.attrs["vary"])
        units = dict(zip(vary, read_text(f.attrs["vary_units"])))
        count = int(f.attrs["scenarios"])
        groups = [f["scenarios"][scenario_name(i, count)] for i in range(count)]
        status = [read_text(g.attrs["status"]) for g in groups]
        ok = [i for i, s in enumerate(status) if s == "ok"]
        if not ok:
            raise CampaignError(_nothing_to_score(path, groups, status))
        drawn = pd.DataFrame([{"index": i, **{_column(p, units[p]): _attr(groups[i]["drawn"].attrs[p]) for p in vary}}
                              for i in ok], columns=["index"] + [_column(p, units[p]) for p in vary])
        fixed = vehicle_parameters(read_text(f["base_resolved_toml"])) if params == "base" else params

        def task(i: int) -> dict:
            g = groups[i]
            own = vehicle_parameters(read_text(g["scenario"])) if params == "scenario" else fixed
            return {"index": i, "method": method, "tolerance": tolerance, "params": own,
                    "measured": read_table(g["measured"]), "truth": read_table(g["truth"]),
                    "joints": read_table(g["joints"])}

        rows = _run(task, ok, workers, progress)
    per = pd.DataFrame(rows, columns=["index", *METRICS, "error"])
    per = drawn.merge(per, on="index", how="right")
    return CampaignScores(method, per, _by_quantity(per, units, bins), count - len(ok))


def _nothing_to_score(path, groups, status: list[str]) -> str:
    """Why no scenario can be scored: none ran, or every one failed (with the first reasons)."""
    failed = [i for i, s in enumerate(status) if s == "failed"]
    if not failed:
        return f"{path}: no scenario has run yet ({len(status)} pending); run the campaign into it first"
    reasons = "; ".join(f"scenario {i}: {read_text(groups[i]['reason']) if 'reason' in groups[i] else '?'}"
                        for i in failed[:3])
    more = f"; ... and {len(failed) - 3} more" if len(failed) > 3 else ""
    pending = len(status) - len(failed)
    return (f"{path}: no scenario succeeded, nothing to score ({len(failed)} failed"
            f"{f', {pending} not run' if pending else ''}): {reasons}{more}")


def _column(path: str, unit: str) -> str:
    return f"{path} [{unit}]" if unit else path


def _attr(value):
    return read_text(value) if isinstance(value, (bytes, np.bytes_)) else float(value)


def _run(task: Callable[[int], dict], indices: list[int], workers: int, progress) -> list[dict]:
    """Score ``task(i)`` for every index, ``2 * workers`` at most in flight; rows by index."""
    rows = []
    if workers == 1 or len(indices) <= 1:
        import threadpoolctl

        with threadpoolctl.threadpool_limits(1, user_api="blas"):
            for k, i in enumerate(indices, start=1):
                rows.append(_score_one(task(i)))
                if progress is not None:
                    progress(k, len(indices))
        return rows
    ctx = multiprocessing.get_context("forkserver")
    todo = list(reversed(indices))
    with cf.ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_scorer, initargs=(os.getpid(),)) as pool:
        inflight: set = set()
        try:
            while todo or inflight:
                while todo and len(inflight) < 2 * workers:
                    inflight.add(pool.submit(_score_one, task(todo.pop())))
                done, inflight = cf.wait(inflight, return_when=cf.FIRST_COMPLETED)
                for fut in done:
                    rows.append(fut.result())
                    if progress is not None:
                        progress(len(rows), len(indices))
        except BaseException:
            for fut in inflight:
                fut.cancel()
            raise
    return sorted(rows, key=lambda r: r["index"])


# -- pooling ------------------------------------------------------------------------------------------
def _pool(df: pd.DataFrame) -> dict:
    n_t, n_d, n_m = (float(df[c].sum()) for c in ("n_true", "n_detected", "n_matched"))
    m = df[df["n_matched"] > 0]
    w = m["n_matched"].to_numpy(dtype=float)

    def rms(col):
        return float(np.sqrt(np.sum(w * m[col].to_numpy() ** 2) / w.sum())) if w.size else math.nan

    prof = df["profile_rmse_m"].to_numpy(dtype=float)
    prof = prof[np.isfinite(prof)]
    return {"scenarios": len(df), "estimated": int((df["error"] == "").sum()), "n_true": int(n_t),
            "n_detected": int(n_d), "n_matched": int(n_m),
            "recall": n_m / n_t if n_t else math.nan, "precision": n_m / n_d if n_d else math.nan,
            "height_rmse_m": rms("height_rmse_m"),
            "height_max_error_m": float(m["height_max_error_m"].max()) if len(m) else math.nan,
            "position_rmse_m": rms("position_rmse_m"),
            "profile_rmse_m": float(np.sqrt(np.mean(prof**2))) if prof.size else math.nan}


def _by_quantity(per: pd.DataFrame, units: dict, bins: int) -> pd.DataFrame:
    rows = [{"quantity": "all", "bin": "all", "low": math.nan, "high": math.nan, **_pool(per)}] if len(per) else []
    for path, unit in units.items():
        col = _column(path, unit)
        values = per[col]
        numeric = pd.api.types.is_numeric_dtype(values)
        if numeric and values.nunique() > bins:
            cut = pd.qcut(values, bins, duplicates="drop")
            for interval in cut.cat.categories:
                sel = per[cut == interval]
                lo, hi = float(interval.left), float(interval.right)
                rows.append({"quantity": col, "bin": f"({lo:.4g}, {hi:.4g}]", "low": lo, "high": hi, **_pool(sel)})
        else:
            for value in sorted(values.unique(), key=lambda v: (isinstance(v, str), v)):
                sel = per[values == value]
                num = float(value) if numeric else math.nan
                label = f"{value:.4g}" if numeric else str(value)
                rows.append({"quantity": col, "bin": label, "low": num, "high": num, **_pool(sel)})
    return pd.DataFrame(rows)
