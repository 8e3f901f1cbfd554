"""Each joint and segment judged against the line's limits, and the alarms.

For a state ``mu +- sigma`` (:func:`maglevsim.line.fusion.line_state`: the value at the last pass
and its standard deviation, taken as Gaussian), the probability that the true value is beyond a
limit ``L`` is

- for a joint's step, judged by its size: ``P(|X| > L) = Phi((-L - mu) / sigma) + 1 - Phi((L - mu) / sigma)``;
- for a segment's waveband RMS: ``P(X > L) = 1 - Phi((L - mu) / sigma)``.

An item's class is the highest level it is more likely beyond than not (``P >= 0.5``), ``ok``
below the alert level, ``no limit`` where the line sets none. An alarm is raised for the highest
level it is beyond with at least ``confidence`` (default 95 %), and for a change the change
detector found (:mod:`.fusion`: a CUSUM, on a settlement point a ramp GLR, at the false-alarm
rate it states); a settlement point (:mod:`.settlement`)
has no limit, only its change. Each alarm says what (the quantity
and level), where (chainage, rail), since when (the change's start; for a value above a limit
that rises, where its trend crossed the limit; else its first pass), and its evidence (the
value, its standard deviation, the trend, the probability, the passes fused). A settlement
point's change that a joint's change within 25 m and 2 days of it explains is told in the
joint's alarm, not as a settlement.
"""

from __future__ import annotations

import json
import math
from datetime import UTC, datetime

import numpy as np
import pandas as pd
from scipy.stats import norm

from .fusion import DAY
from .settlement import SETTLEMENT, SETTLEMENT_BAND, SETTLEMENT_WIDTH, settlement_response
from .spec import LEVELS, Line

__all__ = ["CLASSES", "CONFIDENCE", "JOINT_DAYS", "assess", "exceedance", "judge"]

#: Default confidence an alarm is raised at.
CONFIDENCE = 0.95
#: Days apart a joint's change and a settlement point's may start and still be one change
#: (:func:`judge`: a joint's change seen in the D2 band).
JOINT_DAYS = 2
#: The classes, in increasing order.
CLASSES: tuple[str, ...] = ("ok",) + LEVELS


def exceedance(mu, sigma, limit, *, absolute: bool) -> np.ndarray:
    """The probability the true value is beyond ``limit`` (module docstring).

    Parameters
    ----------
    mu, sigma : array_like
        The estimate and its standard deviation (``sigma`` 0: the estimate is taken as exact).
    limit : float
    absolute : bool
        Judge ``|X|`` (joint steps) rather than ``X``.

    Returns
    -------
    ndarray
    """
    mu = np.asarray(mu, dtype=float)
    sigma = np.maximum(np.asarray(sigma, dtype=float), 1e-300)
    p = norm.sf((limit - mu) / sigma)
    if absolute:
        p = p + norm.cdf((-limit - mu) / sigma)
    return p


def _since(row, level_value: float) -> tuple[int, float]:
    """(day, time) from which the item has been beyond a level, or has changed."""
    if row["change"]:
        return int(row["change_since_day"]), float(row["change_since_t"])
    slope, sd = row["slope"], row["slope_std"]
    if np.isfinite(sd) and abs(slope) > 3 * sd and slope != 0:
        value = abs(row["value"]) if row["quantity"] == "joint_step" else row["value"]
        rate = slope * (1 if row["value"] >= 0 or row["quantity"] != "joint_step" else -1)
        if rate > 0:
            back = (value - level_value) / rate
            t = row["last_t"] - back * DAY
            return -1, float(t)
    return -1, float("nan")


def _fmt_len(v: float) -> str:
    return f"{v * 1e3:.3f} mm"


def _fmt_std(v: float) -> str:
    return f"{v * 1e6:.2g} um"


def judge(state: pd.DataFrame, line: Line, *, confidence: float = CONFIDENCE,
          change_alarms: bool = True) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Class every item against the limits and raise the alarms (module docstring).

    Parameters
    ----------
    state : DataFrame
        Of :func:`maglevsim.line.fusion.line_state`.
    line : Line
    confidence : float
        An alarm's least probability of being beyond its level.
    change_alarms : bool
        Raise an alarm for each change detected too.

    Returns
    -------
    (DataFrame, DataFrame)
        The state with ``p_alert``, ``p_intervention``, ``p_immediate`` and ``class`` added; the
        alarms (the columns of the store's ``alarms`` table but ``alarm_id``).
    """
    if not 0.5 <= confidence < 1:
        raise ValueError(f"confidence: expected a probability in [0.5, 1), got {confidence!r}")
    state = state.copy()
    n = len(state)
    probs = {lv: np.full(n, np.nan) for lv in LEVELS}
    classes = np.full(n, "no limit", dtype=object)
    for i, row in enumerate(state.itertuples(index=False)):
        lim = line.limit(row.quantity, row.rail)
        if lim is None:
            continue
        cls = "ok"
        for lv, value in lim.levels().items():
            p = float(exceedance(row.value, row.value_std, value, absolute=row.quantity == "joint_step"))
            probs[lv][i] = p
            if p >= 0.5:
                cls = lv
        classes[i] = cls
    for lv in LEVELS:
        state[f"p_{lv}"] = probs[lv]
    state["class"] = classes
    raised = datetime.now(UTC).isoformat(timespec="seconds")
    alarms = []
    for _, row in state.iterrows():
        lim = line.limit(row["quantity"], row["rail"])
        what = ("joint" if row["kind"] == "joint" else "settlement point" if row["quantity"] == SETTLEMENT
                else f"{row['quantity']} segment")
        rails = "both rails" if row["rail"] == "both" else f"{row['rail']} rail"
        where = f"{what} {row['item_id']} ({rails}, chainage {row['chainage']:.3f} m)"
        evidence = {"value_m": row["value"], "value_std_m": row["value_std"], "slope_m_per_day": row["slope"],
                    "slope_std_m_per_day": row["slope_std"], "first_m": row["first"], "n_passes": int(row["n_passes"]),
                    "n_recent": int(row["n_recent"]), "passes": row["passes"].split(",") if row["passes"] else []}
        if lim is not None:
            beyond = [lv for lv in LEVELS if row[f"p_{lv}"] >= confidence]
            if beyond:
                lv = beyond[-1]
                level_value = lim.levels()[lv]
                p = float(row[f"p_{lv}"])
                day, t = _since(row, level_value)
                quantity = "step" if row["kind"] == "joint" else f"{row['quantity']} RMS"
                msg = (f"{where}: {quantity} {_fmt_len(row['value'])} +- {_fmt_std(row['value_std'])} beyond the "
                       f"{lv} limit {_fmt_len(level_value)} with probability {p:.3f} (>= {confidence:g})")
                if np.isfinite(row["slope_std"]) and abs(row["slope"]) > 3 * row["slope_std"]:
                    msg += f"; trend {row['slope'] * 1e3:+.4f} mm/day"
                if math.isfinite(t):
                    msg += f"; since {datetime.fromtimestamp(t, UTC).isoformat(timespec='minutes')}"
                alarms.append({"kind": row["kind"], "item_id": int(row["item_id"]), "rail": row["rail"],
                               "quantity": row["quantity"], "level": lv, "chainage": float(row["chainage"]),
                               "since_day": day, "since_time": _iso(t), "probability": p,
                               "value": float(row["value"]), "value_std": float(row["value_std"]), "message": msg,
                               "evidence": json.dumps({**evidence, "limit_m": level_value}, default=float),
                               "raised": raised})
        if change_alarms and row["change"]:
            gone = row.get("vanished", False)
            if isinstance(gone, (bool, np.bool_)) and gone:
                msg = (f"{where}: no longer seen since day {int(row['change_since_day'])}: the step of "
                       f"{_fmt_len(row['fused'])} is now below the detection floor of about "
                       f"{_fmt_len(row['value_std'])} (levelled, or the joint renewed)")
            elif row["quantity"] == SETTLEMENT:
                msg = _settlement_change(where, row, int(row["change_since_day"]))
            else:
                direction = "grown" if row["change_side"] > 0 else "fallen"
                msg = (f"{where}: changed: {direction} from {_fmt_len(row['first'])} to {_fmt_len(row['value'])} +- "
                       f"{_fmt_std(row['value_std'])} since day {int(row['change_since_day'])} (CUSUM)")
            alarms.append({"kind": row["kind"], "item_id": int(row["item_id"]), "rail": row["rail"],
                           "quantity": row["quantity"], "level": "change", "chainage": float(row["chainage"]),
                           "since_day": int(row["change_since_day"]), "since_time": _iso(row["change_since_t"]),
                           "probability": float("nan"), "value": float(row["value"]),
                           "value_std": float(row["value_std"]), "message": msg,
                           "evidence": json.dumps(evidence, default=float), "raised": raised})
    cols = ["kind", "item_id", "rail", "quantity", "level", "chainage", "since_day", "since_time", "probability",
            "value", "value_std", "message", "evidence", "raised"]
    return state, _joints_seen_in_d2(_one_per_dip(pd.DataFrame(alarms, columns=cols), state))


def _settlement_change(where: str, item, since_day: int, detail: str = "") -> str:
    """The message of a settlement point's change alarm: ``item`` its state's row (``value``,
    ``first``, ``value_std``), ``detail`` added inside the closing parenthesis."""
    direction = "settling" if item["value"] > item["first"] else "rising"
    return (f"{where}: {direction}: the D2 dip fitted here changed by {_fmt_len(item['value'] - item['first'])} +- "
            f"{_fmt_std(item['value_std'])} since day {since_day} (ramp GLR{detail})")


def _one_per_dip(alarms: pd.DataFrame, state: pd.DataFrame) -> pd.DataFrame:
    """One alarm per settling (or rising) dip, placed where the dip is.

    The settlement points alarmed are taken in the order their change detectors alarmed, each kept
    unless a point kept before lies within ``w + 70 m`` of it (the fit rings: :mod:`.settlement`). A
    kept alarm is then placed at the dip: of the points alarmed within ``w + 70 m`` of it, the one
    ``x_0`` whose response ``rho(x_j - x_0)`` (:func:`~.settlement.settlement_response`) explains
    the changes since their reference ``d_j`` of the points ``x_j`` within ``w + 70 m`` of ``x_0``
    best (the largest ``(sum_j rho_j d_j)^2 / sum_j rho_j^2``: the least-squares dip of one depth,
    the points' errors taken equal), so that a dip's neighbours about 20 m away, which see -0.8 of
    it and may alarm first as "rising", name the dip itself once its own point alarms. The alarm
    takes that point's item, chainage, value and direction; its message says where the detector
    first alarmed and how many neighbours the alarm stands for."""
    mine = (alarms["quantity"] == SETTLEMENT).to_numpy() & (alarms["level"] == "change").to_numpy()
    if not mine.any():
        return alarms
    points = state[state["quantity"] == SETTLEMENT].set_index("item_id")
    first = points["change_alarm_t"]
    rows = alarms[mine]
    c = rows["chainage"].to_numpy(float)
    when = first.reindex(rows["item_id"].to_numpy()).to_numpy(float)
    reach = SETTLEMENT_WIDTH + SETTLEMENT_BAND[1]
    keep = np.zeros(c.size, dtype=bool)
    for i in np.argsort(when, kind="stable"):
        keep[i] = not np.any(keep & (np.abs(c - c[i]) < reach))
    pc = points["chainage"].to_numpy(float)
    change = (points["value"] - points["first"]).to_numpy(float)
    out = alarms.copy()
    index = out.index[mine]
    known = np.isfinite(change)
    for i in np.flatnonzero(keep):
        alarmed = np.count_nonzero(np.abs(c - c[i]) < reach) - 1
        at, best, used = None, -np.inf, 0
        for x0 in c[np.abs(c - c[i]) < reach]:
            k = np.flatnonzero(pc == x0)
            near = np.flatnonzero((np.abs(pc - x0) < reach) & known)
            if k.size == 0 or near.size < 2:
                continue
            rho = settlement_response(pc[near] - x0)
            score = float(change[near] @ rho) ** 2 / float(rho @ rho)
            if score > best:
                at, best, used = int(k[0]), score, near.size
        msg = rows["message"].iloc[i]
        if at is not None and pc[at] != c[i]:
            item = points.iloc[at]
            msg = _settlement_change(f"settlement point {int(points.index[at])} (both rails, chainage {pc[at]:.3f} m)",
                                     item, int(rows["since_day"].iloc[i]),
                                     f", first alarmed at {c[i]:.3f} m; placed where the changes of the {used} "
                                     f"points within {reach:g} m fit the dip's response best")
            out.loc[index[i], ["item_id", "chainage", "value", "value_std"]] = [
                int(points.index[at]), float(pc[at]), float(item["value"]), float(item["value_std"])]
        if alarmed:
            msg += f"; {alarmed} neighbouring points within {reach:g} m alarmed too"
        out.loc[index[i], "message"] = msg
    return out.drop(index=index[~keep]).reset_index(drop=True)


def _joints_seen_in_d2(alarms: pd.DataFrame) -> pd.DataFrame:
    """A settlement point's change alarm that a joint's change explains folded into the joint's alarm.

    A joint's step that changes (grows, falls, is levelled or renewed) changes the D2 profile about
    it by the step's band-passed shape, which the settlement fit reads as a dip of some fraction of
    the step (on the line-survey bench 0.8 of a 0.071 mm step 12 m away): a settlement point's
    change alarm within ``w`` (:data:`~.settlement.SETTLEMENT_WIDTH`) of a joint alarmed for its
    change, the two changes starting within :data:`JOINT_DAYS` days of each other, is that joint's
    change, and the joint's alarm says the point saw it too."""
    dips = np.flatnonzero((alarms["quantity"] == SETTLEMENT).to_numpy() & (alarms["level"] == "change").to_numpy())
    joints = np.flatnonzero((alarms["kind"] == "joint").to_numpy() & (alarms["level"] == "change").to_numpy())
    if dips.size == 0 or joints.size == 0:
        return alarms
    out = alarms.copy()
    jc = out["chainage"].to_numpy(float)[joints]
    jd = out["since_day"].to_numpy(float)[joints]
    drop = []
    for i in dips:
        c, d = float(out["chainage"].iloc[i]), float(out["since_day"].iloc[i])
        near = np.flatnonzero((np.abs(jc - c) <= SETTLEMENT_WIDTH) & (np.abs(jd - d) <= JOINT_DAYS))
        if near.size:
            j = joints[near[np.argmin(np.abs(jc[near] - c))]]
            out.loc[out.index[j], "message"] = (f"{out['message'].iloc[j]}; the settlement point at {c:.3f} m saw it "
                                                f"in the D2 band (changed since day {int(d)})")
            drop.append(out.index[i])
    return out.drop(index=drop).reset_index(drop=True)


def _iso(t: float) -> str | None:
    if t is None or not math.isfinite(t):
        return None
    return datetime.fromtimestamp(t, UTC).isoformat(timespec="seconds")


def assess(store, line: Line, *, confidence: float = CONFIDENCE, window: float = 14.0, reference: int = 20,
           arl: float = 1e5, record: bool = True,
           arl_days: float | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The line's state (:func:`maglevsim.line.fusion.line_state`) judged (:func:`judge`).

    Parameters
    ----------
    store : maglevsim.line.store.SurveyStore
    line : Line
    confidence : float
        An alarm's least probability of being beyond its level (:func:`judge`).
    window : float, [day]
        Of :func:`~maglevsim.line.fusion.line_state`.
    reference : int
        Of :func:`~maglevsim.line.fusion.line_state`.
    arl : float, [passes]
        Of :func:`~maglevsim.line.fusion.line_state`.
    record : bool
        Write the alarms into the store's ``alarms`` table (replacing the last judgement's).
    arl_days : float, optional, [days]
        Of :func:`~maglevsim.line.fusion.line_state`: the ARL in days of one item instead of
        ``arl``.

    Returns
    -------
    (DataFrame, DataFrame)
        The judged state and the alarms.
    """
    from .fusion import line_state

    state = line_state(store, line, window=window, reference=reference, arl=arl, arl_days=arl_days)
    if state.empty:
        return state, pd.DataFrame()
    state, alarms = judge(state, line, confidence=confidence)
    if record:
        store.set_alarms(alarms)
    return state, alarms
