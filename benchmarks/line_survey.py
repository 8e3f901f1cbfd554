"""End-to-end benchmark of a line over time (:mod:`maglevsim.line`): a survey simulated, ingested, scored.

**The survey.** The package's example survey (``example_survey.toml``: the realistic truth
``sampled-nonlinear``, a fleet of 6 vehicles, odometers of 0.2 % scale error and slip, a joint's
step growing 0.1 mm a week from day 10 at 2010.997 m left, a pier settling at 6005 m, a joint
replaced on day 20 at 2994.68 m left, the girders' daily thermal camber) with its passes cut
short by text replacement: each pass starts at ``--start`` (default 1900 m, mid-line, so it runs
at the line's speed, 25.5 to 30 m/s) and lasts ``--duration`` (default 50 s: about 1.3 to 1.5
km, holding the growing joint and the replaced one), ``--days`` days of ``--passes-per-day``
passes (default 24 x 4: the replacement on day 20 is seen on four days). Simulated in this process
(``workers=1``) and ingested pass by pass (:func:`maglevsim.line.ingest.ingest_pass`, method
``model``) into a survey store; both resume in ``--out`` (a rerun does only what is missing, and
keeps the seconds measured before in ``OUT/bench_times.json``).

**Scored against the survey's truth** (``OUT/truth/``), which the estimator is never told:

1. *Registration*: each matched joint's registered chainage (the store's ``joints.chainage``)
   against the true chainage of the joint it was matched to (``truth/days/NNN.csv``); RMS per pass
   and worst joint. A detection is *misregistered* when the joint nearest the detection's true
   position (its odometer position taken back to time through the record's own speed channel,
   then to chainage through the pass's true track ``truth/passes/<id>.json``, less the pass's
   median offset between the two) is not the joint it was matched to. Passes refused are counted.
2. *Fusion*: the state of every joint-rail after all passes (:func:`maglevsim.line.judge.assess`,
   the ``value`` ``maglevsim line state`` judges) against the last day's true steps; beside it each
   pass's own step estimates against its day's truth. The same for the D1 segments
   (``truth/days/NNN_segments.csv``, which hold no camber: the camber is in the passes' truth).
3. *Change detection and judgement*: the state judged after the passes of each day in turn (the
   store read up to that day), the first day each item is alarmed. The growing joint's first
   alarm against the day its true step is first 0.05 mm above its day-0 step; the settlement's
   first change alarm on a segment holding it (where the passes cover it: ``--start "5800 m"
   --duration "25 s"``) against its first day; every other alarm on an item whose truth has not
   changed and is within the limit alarmed is false, per joint-day (or segment-day) observed; a
   settlement point's change alarm within ``w + 70 m`` of one counted before is that dip's alarm,
   placed by the day's judgement a point or two away, and not counted again. The
   detectors are set per item-day (``--arl-days``, :func:`~maglevsim.line.fusion.line_state`'s
   ``arl_days``): more passes a day test more often, so a rate per pass would grow per day. Of
   the final judgement's limit alarms, the share truly beyond their level, and of the items truly
   beyond a level all the last week, the share alarmed at it. One survey is one draw of the
   settlement's noise, so its alarm day is also simulated (:func:`settlement_delay`): 1,000 seeded
   histories of one point at the per-pass noise the store's points show, at the survey's passes a
   day and at 4, 8 and 12.
4. *Speed*: seconds of one core per pass simulated, per pass ingested and per minute of record
   ingested.

Run: ``python benchmarks/line_survey.py --out /tmp/line_survey`` (``--quick``: 3 days of one
10 s pass, a smoke run).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import pandas as pd

from maglevsim.errors import MaglevError
from maglevsim.line import load_line
from maglevsim.line.fusion import DAY, glr_threshold, line_state, profile_factors, ramp_glr
from maglevsim.line.ingest import ingest_pass, pass_folders, read_pass_meta
from maglevsim.line.judge import judge
from maglevsim.line.settlement import SETTLEMENT as SETTLEMENT_Q, SETTLEMENT_BAND, SETTLEMENT_STEP, SETTLEMENT_WIDTH
from maglevsim.line.settlement import lag_covariance, matched_depth, settlement_response
from maglevsim.line.store import SurveyStore
from maglevsim.line.survey import (
    EXAMPLE_SURVEY,
    pending_passes,
    run_survey,
    survey_from_text,
)

GROWTH = (2010.997, "left")
MAINTENANCE = (2994.68, "left")
SETTLEMENT = (6005.009, 5, 0.5e-3, 30)  # chainage [m], first day, depth [m], days to its depth


def survey_text(days: int, per_day: int, start: str, duration: str) -> str:
    """The example survey's text with the bench's days, passes and pass length."""
    text = EXAMPLE_SURVEY.read_text(encoding="utf-8")
    swaps = [("days = 30\n", f"days = {days}\n"), ("passes_per_day = 4\n", f"passes_per_day = {per_day}\n"),
             ('start = "0 m"                     # from station A, to the line\'s end\n',
              f'start = "{start}"\nduration = "{duration}"\n')]
    for old, new in swaps:
        if old not in text:
            raise SystemExit(f"example_survey.toml: {old.strip()!r} not found; update the bench's replacements")
        text = text.replace(old, new, 1)
    return text


# -- the runs ---------------------------------------------------------------------------------------
def _times(out: Path) -> dict:
    path = out / "bench_times.json"
    return json.loads(path.read_text()) if path.is_file() else {"simulate": {}, "ingest": {}}


def _save_times(out: Path, times: dict) -> None:
    (out / "bench_times.json").write_text(json.dumps(times, indent=1) + "\n")


def simulate(survey, out: Path) -> None:
    todo = pending_passes(survey, out) if out.exists() else list(range(survey.passes))
    times = _times(out) if out.exists() else {"simulate": {}, "ingest": {}}
    clock = {"wall": time.perf_counter(), "cpu": time.process_time(), "calls": 0}

    def progress(done, total, failed):
        # called once at the start, then after each pass, in the order of `todo` (one process)
        now, cpu = time.perf_counter(), time.process_time()
        k = clock["calls"] - 1
        if 0 <= k < len(todo):
            pid = survey.pass_id(todo[k])
            times["simulate"][pid] = {"wall": now - clock["wall"], "cpu": cpu - clock["cpu"]}
            print(f"  simulated {pid} ({done}/{total}): {now - clock['wall']:.1f} s", flush=True)
        clock["calls"] += 1
        clock["wall"], clock["cpu"] = now, cpu

    print(f"survey: {survey.passes} passes, {len(todo)} to simulate", flush=True)
    summary = run_survey(survey, out, workers=1, progress=progress)
    _save_times(out, times)
    if summary.failures:
        for pid, why in summary.failures:
            print(f"  FAILED {pid}: {why}")


def ingest(out: Path, line) -> list[tuple[str, str]]:
    store_dir = out / "store"
    times = _times(out)
    refused = []
    with SurveyStore.open(store_dir, line=line.name, create=True) as store:
        metas = sorted((read_pass_meta(f) for f in pass_folders(out)), key=lambda m: (m.t, m.pass_id))
        have = store.pass_ids()
        todo = [m for m in metas if m.pass_id not in have]
        print(f"ingestion: {len(metas)} passes, {len(todo)} to ingest", flush=True)
        for m in todo:
            w0, c0 = time.perf_counter(), time.process_time()
            try:
                res = ingest_pass(store, line, m.folder)
            except MaglevError as exc:
                refused.append((m.pass_id, str(exc)))
                print(f"  refused {m.pass_id}: {exc}", flush=True)
                continue
            wall, cpu = time.perf_counter() - w0, time.process_time() - c0
            times["ingest"][m.pass_id] = {"wall": wall, "cpu": cpu, "record": res.row["duration"]}
            _save_times(out, times)
            r = res.registration
            print(f"  ingested {m.pass_id}: {wall:.1f} s, {r.matched}/{len(r.matches)} joints, "
                  f"{r.rms * 1e3:.2f} mm RMS", flush=True)
    (out / "bench_refused.json").write_text(json.dumps(
        {**(json.loads((out / "bench_refused.json").read_text()) if (out / "bench_refused.json").is_file() else {}),
         **dict(refused)}, indent=1) + "\n")
    return refused


# -- the truth --------------------------------------------------------------------------------------
def truth_day(out: Path, day: int) -> pd.DataFrame:
    return pd.read_csv(out / "truth" / "days" / f"{day:03d}.csv")


def truth_segments(out: Path, day: int) -> pd.DataFrame:
    return pd.read_csv(out / "truth" / "days" / f"{day:03d}_segments.csv")


def _rms(v) -> float:
    v = np.asarray(v, dtype=float)
    return float(np.sqrt(np.mean(v ** 2))) if v.size else float("nan")


def _joint_id(line, chainage: float, rail: str) -> int:
    j = line.joints[line.joints["rail"] == rail]
    return int(j.iloc[int(np.argmin(np.abs(j["chainage"].to_numpy() - chainage)))]["joint_id"])


# -- 1. registration ---------------------------------------------------------------------------------
def score_registration(out: Path, store: SurveyStore, refused: dict) -> dict:
    joints = store.joints(matched=False)
    passes = store.passes()
    rows = []
    for p in passes.itertuples():
        tr = json.loads((out / "truth" / "passes" / f"{p.pass_id}.json").read_text())
        info = json.loads((out / "passes" / p.pass_id / "pass.json").read_text())
        rec = pd.read_csv(out / "passes" / p.pass_id / "measured.csv", usecols=["t", "speed"])
        t, v = rec["t"].to_numpy(float), rec["speed"].to_numpy(float)
        x_rec = info["chainage_start"] + np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
        truth = truth_day(out, int(p.day)).set_index(["joint_id", "rail"])
        g = joints[joints["pass_id"] == p.pass_id]
        m = g[g["joint_id"] >= 0]
        c_true = truth.loc[list(zip(m["joint_id"], m["rail"])), "chainage"].to_numpy(float)
        err = m["chainage"].to_numpy(float) - c_true
        # where the pass truly was at each detection: odometer position -> time -> true chainage
        t_det = np.interp(m["x"].to_numpy(float), x_rec, t)
        where = np.interp(t_det, tr["track"]["t"], tr["track"]["chainage"])
        shift = float(np.median(where - c_true)) if len(m) else 0.0
        wrong = 0
        for c, rail, jid in zip(where - shift, m["rail"], m["joint_id"]):
            on = truth.xs(rail, level="rail")
            nearest = int(on.index[int(np.argmin(np.abs(on["chainage"].to_numpy(float) - c)))])
            wrong += nearest != int(jid)
        lo, hi = float(np.min(where)), float(np.max(where))
        n_true = int(((truth["chainage"] >= lo) & (truth["chainage"] <= hi)).sum())
        rows.append({"pass_id": p.pass_id, "matched": len(m), "extra": int((g["joint_id"] < 0).sum()),
                     "true_in_span": n_true, "rms": _rms(err), "worst": float(np.max(np.abs(err))),
                     "wrong": wrong, "shift": shift, "store_rms": p.registration_rms,
                     "odometer_scale": tr["odometer_scale"]})
    df = pd.DataFrame(rows)
    return {"table": df, "refused": refused}


# -- 2. fusion ---------------------------------------------------------------------------------------
def score_fusion(out: Path, store: SurveyStore, line, state: pd.DataFrame, last_day: int) -> dict:
    truth = truth_day(out, last_day).set_index(["joint_id", "rail"])
    j = state[state["kind"] == "joint"]
    c_true = truth.loc[list(zip(j["item_id"], j["rail"])), "step"].to_numpy(float)
    err = j["value"].to_numpy(float) - c_true
    grow = (_joint_id(line, *GROWTH), GROWTH[1])
    maint = (_joint_id(line, *MAINTENANCE), MAINTENANCE[1])
    changed = np.array([(int(a), b) in (grow, maint) for a, b in zip(j["item_id"], j["rail"])])
    joints = store.joints()
    single = []
    for pid, g in joints.groupby("pass_id"):
        tday = truth_day(out, int(g["day"].iloc[0])).set_index(["joint_id", "rail"])
        s_true = tday.loc[list(zip(g["joint_id"], g["rail"])), "step"].to_numpy(float)
        single.append(_rms(g["step"].to_numpy(float) - s_true))
    seg_truth = truth_segments(out, last_day).set_index(["start", "rail", "band"])
    seg_truth.index = pd.MultiIndex.from_tuples([(round(a, 6), b, c) for a, b, c in seg_truth.index])
    # the independent check of the stated standard deviations: each state's error against the
    # truth over its value_std, whose RMS is 1 where they are honest
    z = {"joint_step": (err[~changed] / j["value_std"].to_numpy(float)[~changed])}
    for band in ("D1", "D2"):
        b = state[(state["kind"] == "segment") & (state["quantity"] == band)]
        if len(b):
            vt = seg_truth.loc[[(round(a, 6), r, band) for a, r in zip(b["chainage"], b["rail"])], "value"]
            z[band] = (b["value"].to_numpy(float) - vt.to_numpy(float)) / b["value_std"].to_numpy(float)
    s = state[(state["kind"] == "segment") & (state["quantity"] == "D1")]
    key = [(round(a, 6), b, "D1") for a, b in zip(s["chainage"], s["rail"])]
    v_true = seg_truth.loc[key, "value"].to_numpy(float)
    seg_err = s["value"].to_numpy(float) - v_true
    segs = store.segments()
    seg_single = []
    for pid, g in segs[segs["band"] == "D1"].groupby("pass_id"):
        st = truth_segments(out, int(g["day"].iloc[0]))
        st.index = pd.MultiIndex.from_tuples([(round(a, 6), b, c) for a, b, c in
                                              zip(st["start"], st["rail"], st["band"])])
        vt = st.loc[[(round(a, 6), b, "D1") for a, b in zip(g["start"], g["rail"])], "value"].to_numpy(float)
        seg_single.append(_rms(g["value"].to_numpy(float) - vt))
    return {"joint_rails": len(j), "rms": _rms(err), "rms_unchanged": _rms(err[~changed]),
            "worst_unchanged": float(np.max(np.abs(err[~changed]))) if (~changed).any() else float("nan"),
            "bias": float(np.mean(err[~changed])),
            "changed": {f"{a[0]} {a[1]}": float(err[changed][k]) for k, a in
                        enumerate([x for x, c in zip(zip(j["item_id"].astype(int), j["rail"]), changed) if c])},
            "passes_min": int(j["n_recent"].min()), "passes_max": int(j["n_recent"].max()),
            "single_median": float(np.median(single)), "single_range": (float(np.min(single)), float(np.max(single))),
            "d1_segment_rails": len(s), "d1_rms": _rms(seg_err), "d1_bias": float(np.mean(seg_err)) if len(s) else
            float("nan"), "d1_single_median": float(np.median(seg_single)) if seg_single else float("nan"),
            "d1_passes": int(s["n_recent"].median()) if len(s) else 0,
            "z": {q: (_rms(v), int(v.size), float(np.mean(np.abs(v) > 2)) if v.size else float("nan"))
                  for q, v in z.items()}}


# -- 3. change detection and judgement ---------------------------------------------------------------
class _UpTo:
    """The store read up to the end of a day (what :func:`line_state` reads)."""

    def __init__(self, store, day):
        self.store, self.day = store, day

    def passes(self):
        p = self.store.passes()
        return p[p["day"] <= self.day]

    def joints(self):
        j = self.store.joints()
        return j[j["day"] <= self.day]

    def segments(self):
        s = self.store.segments()
        return s[s["day"] <= self.day]

    def landmarks(self):
        return self.store.landmarks()


def score_changes(out: Path, store: SurveyStore, line, days: list[int], arl_days: float) -> dict:
    first_alarm: dict = {}
    observed = {"joint": 0, "segment": 0, "settlement": 0}
    truth0 = truth_day(out, 0).set_index(["joint_id", "rail"])["step"]
    seg0 = truth_segments(out, 0)
    seg0 = {(round(a, 6), b, c): v for a, b, c, v in zip(seg0["start"], seg0["rail"], seg0["band"], seg0["value"])}
    false, true_alarms, settle, dips = [], [], [], []
    joints_all, segs_all = store.joints(), store.segments()
    for day in days:
        state = line_state(_UpTo(store, day), line, arl_days=arl_days)
        if state.empty:
            continue
        state, alarms = judge(state, line)
        tj = truth_day(out, day).set_index(["joint_id", "rail"])["step"]
        ts = truth_segments(out, day)
        ts = {(round(a, 6), b, c): v for a, b, c, v in zip(ts["start"], ts["rail"], ts["band"], ts["value"])}
        observed["joint"] += len(joints_all[joints_all["day"] == day][["joint_id", "rail"]].drop_duplicates())
        today = segs_all[segs_all["day"] == day]
        plain = today["band"] != SETTLEMENT_Q
        observed["segment"] += len(today[plain][["band", "segment_id", "rail"]].drop_duplicates())
        observed["settlement"] += len(today[~plain][["segment_id"]].drop_duplicates())
        for a in alarms.itertuples():
            key = (a.kind, int(a.item_id), a.rail, a.quantity, a.level)
            if key in first_alarm:
                continue
            if a.quantity == SETTLEMENT_Q and a.level == "change":
                # one alarm per dip: the judgement places a dip's alarm where its points' changes fit
                # best, which may move by a point or two from one day to the next
                if any(abs(a.chainage - c) < SETTLEMENT_WIDTH + SETTLEMENT_BAND[1] for c in dips):
                    continue
                dips.append(a.chainage)
            first_alarm[key] = day
            if a.kind == "joint":
                now, then = float(tj[(a.item_id, a.rail)]), float(truth0[(a.item_id, a.rail)])
            elif a.quantity == SETTLEMENT_Q:
                # a settlement point's fit sees the dip within its template's reach (w + 70 m)
                near = abs(a.chainage - SETTLEMENT[0]) < SETTLEMENT_WIDTH + SETTLEMENT_BAND[1]
                now, then = (SETTLEMENT[2] * min(1.0, max(0.0, (day - SETTLEMENT[1]) / SETTLEMENT[3])) if near
                             else 0.0), 0.0
            else:
                k = (round(a.chainage, 6), a.rail, a.quantity)
                now, then = ts[k], seg0[k]
            changed = abs(now - then) > 1e-12
            if a.level == "change":
                real = changed
            else:
                lim = line.limit(a.quantity, a.rail).levels()[a.level]
                real = (abs(now) if a.kind == "joint" else now) > lim
            if a.kind == "segment" and a.level == "change" and (
                    abs(a.chainage - SETTLEMENT[0]) < SETTLEMENT_WIDTH + SETTLEMENT_BAND[1] if a.quantity == SETTLEMENT_Q
                    else a.chainage <= SETTLEMENT[0] < a.chainage + line.segments[a.quantity]):
                settle.append((day, a.quantity, a.rail, a.level))
            (true_alarms if real else false).append({"day": day, "kind": a.kind, "item": int(a.item_id),
                                                     "rail": a.rail, "quantity": a.quantity, "level": a.level,
                                                     "chainage": a.chainage, "true_change_m": now - then,
                                                     "message": a.message})
    gid = _joint_id(line, *GROWTH)
    steps = [float(truth_day(out, d).set_index(["joint_id", "rail"])["step"][(gid, GROWTH[1])]) for d in days]
    cross = next((d for d, s in zip(days, steps) if s - steps[0] > 0.05e-3), None)
    grow_alarm = min((d for (kind, jid, rail, _, _), d in first_alarm.items()
                      if kind == "joint" and jid == gid and rail == GROWTH[1]), default=None)
    mid = _joint_id(line, *MAINTENANCE)
    maint_alarm = min((d for (kind, jid, rail, _, _), d in first_alarm.items()
                       if kind == "joint" and jid == mid and rail == MAINTENANCE[1]), default=None)
    seen = joints_all[(joints_all["joint_id"] == mid) & (joints_all["rail"] == MAINTENANCE[1])]["day"]
    covered = set(zip(joints_all["joint_id"], joints_all["rail"]))
    segs_settle = segs_all[(segs_all["start"] <= SETTLEMENT[0]) & (segs_all["end"] > SETTLEMENT[0])]
    return {"growth_covered": (gid, GROWTH[1]) in covered, "maintenance_covered": (mid, MAINTENANCE[1]) in covered,
            "settlement_covered": len(segs_settle) > 0, "settlement_alarms": settle,
            "maintenance_seen": (int(seen.min()), int(seen.max())) if len(seen) else None,
            "first_alarm": first_alarm, "false": false, "true": true_alarms, "observed": observed,
            "growth_joint": gid, "growth_cross_day": cross, "growth_alarm_day": grow_alarm,
            "maintenance_joint": mid, "maintenance_alarm_day": maint_alarm,
            "maintenance_step": (float(truth0[(mid, MAINTENANCE[1])]),
                                 float(truth_day(out, days[-1]).set_index(["joint_id", "rail"])["step"][
                                     (mid, MAINTENANCE[1])]))}


def score_judgement(out: Path, line, state: pd.DataFrame, alarms: pd.DataFrame, days: list[int]) -> dict:
    """Of the limit alarms of the final judgement, the share truly beyond their level (precision);
    of the items truly beyond a level on each of the last seven days, the share alarmed at it or
    higher (recall); each level apart, joints and segments together and each kind alone
    (``by_kind``: kind -> (truly beyond all the last week, alarmed))."""
    from maglevsim.line.spec import LEVELS

    week = [d for d in days if d > days[-1] - 7]
    tj = {d: truth_day(out, d).set_index(["joint_id", "rail"])["step"] for d in week}
    tsg = {}
    for d in week:
        t = truth_segments(out, d)
        tsg[d] = {(round(a, 6), b, c): v for a, b, c, v in zip(t["start"], t["rail"], t["band"], t["value"])}

    def true_value(kind, item, rail, quantity, chainage, d):
        if kind == "joint":
            return abs(float(tj[d][(item, rail)]))
        return tsg[d][(round(chainage, 6), rail, quantity)]

    lim_alarms = alarms[alarms["level"] != "change"]
    out_rows = {}
    for k, lv in enumerate(LEVELS):
        alarmed = {(a.kind, int(a.item_id), a.rail, a.quantity) for a in lim_alarms.itertuples()
                   if LEVELS.index(a.level) >= k}
        at = [a for a in lim_alarms.itertuples() if a.level == lv]
        right = sum(true_value(a.kind, int(a.item_id), a.rail, a.quantity, a.chainage, days[-1]) >
                    line.limit(a.quantity, a.rail).levels()[lv] for a in at)
        beyond = 0
        caught = 0
        missed = []
        by_kind = {}
        for r in state.itertuples():
            lim = line.limit(r.quantity, r.rail)
            if lim is None:
                continue
            if all(true_value(r.kind, int(r.item_id), r.rail, r.quantity, r.chainage, d) > lim.levels()[lv]
                   for d in week):
                beyond += 1
                hit = (r.kind, int(r.item_id), r.rail, r.quantity) in alarmed
                caught += hit
                n_beyond, n_caught = by_kind.get(r.kind, (0, 0))
                by_kind[r.kind] = (n_beyond + 1, n_caught + int(hit))
                if not hit:     # how far beyond its level the item truly is, in the state's standard deviations
                    margin = true_value(r.kind, int(r.item_id), r.rail, r.quantity, r.chainage, days[-1]) - \
                        lim.levels()[lv]
                    missed.append((r.quantity, r.rail, r.chainage, margin, r.value_std))
        out_rows[lv] = {"alarms": len(at), "right": int(right), "beyond_week": beyond, "caught": caught,
                        "missed": missed, "by_kind": by_kind}
    return out_rows


def score_settlement_noise(store: SurveyStore, *, lags: int = 4, offset: float = 5.0) -> dict | None:
    """The per-pass noise of a settlement point's depth, on the points farther than ``w + 70 m`` and
    ``lags`` points from the settlement (where the truth does not change): each pass's two rails'
    mean of its fits, each rail divided by the pass's profile factor, less each point's own level
    and daily camber (least squares over the passes). Against it the contrast ``y_k - (y_{k-1} +
    y_{k+1}) / 2`` over its response, and the generalized least-squares depth over ``2 lags + 1``
    points (:func:`~maglevsim.line.settlement.matched_depth`) with the covariance estimated from the
    other half of the passes (passes alternately in time), of a dip at a point and ``offset`` from
    one; each the median over the points of the scatter over the passes."""
    segs, passes = store.segments(), store.passes()
    pts = segs[segs["band"] == SETTLEMENT_Q]
    if pts.empty:
        return None
    f = profile_factors(segs, passes)
    pts = pts.merge(f[["pass_id", "rail", "factor"]], on=["pass_id", "rail"], how="left")
    pts = pts.assign(value=pts["value"] / pts["factor"].fillna(1.0))
    mean = pts.pivot_table(index=["pass_id", "segment_id"], columns="rail", values="value").dropna()
    both = mean.mean(axis=1).unstack("segment_id")
    ids = np.arange(int(both.columns.min()), int(both.columns.max()) + 1)
    both = both.reindex(columns=ids)
    where = pts.groupby("segment_id")["start"].first().reindex(ids).to_numpy(float)
    t = passes.set_index("pass_id").loc[both.index, "t"].to_numpy(float)
    order = np.argsort(t)
    Y, t = both.to_numpy(float)[order], t[order]
    tau = (t % DAY) / DAY
    A = np.column_stack([np.ones_like(t), np.cos(2 * np.pi * tau), np.sin(2 * np.pi * tau)])
    R = np.full_like(Y, np.nan)
    for k in range(Y.shape[1]):
        ok = np.isfinite(Y[:, k])
        if ok.sum() > 10:
            R[ok, k] = Y[ok, k] - A[ok] @ np.linalg.lstsq(A[ok], Y[ok, k], rcond=None)[0]
    far = np.abs(where - SETTLEMENT[0]) > SETTLEMENT_WIDTH + SETTLEMENT_BAND[1] + lags * SETTLEMENT_STEP
    R[:, ~far] = np.nan                  # the settlement's points, and those whose neighbours reach it
    n = 2 * lags + 1
    centre = [k for k in range(lags, R.shape[1] - lags) if np.isfinite(R[:, k - lags:k + lags + 1]).all(axis=1).sum() > 20]
    if not centre:
        return None
    single = [np.nanstd(R[:, k]) for k in centre]
    contrast = [np.nanstd(R[:, k] - 0.5 * (R[:, k - 1] + R[:, k + 1])) / (1 - float(settlement_response(SETTLEMENT_STEP)))
                for k in centre]
    halves = [np.arange(R.shape[0]) % 2 == h for h in (0, 1)]
    gls, gls_off, stated, stated_off = [], [], [], []
    for h in (0, 1):
        cov = lag_covariance(R[halves[1 - h]], 2 * lags)
        for k in centre:
            win = R[halves[h], k - lags:k + lags + 1]
            full = np.isfinite(win).all(axis=1)
            a, s = matched_depth(win[full], cov)
            a5, s5 = matched_depth(win[full], cov, offset=offset)
            gls.append(np.std(a)), gls_off.append(np.std(a5)), stated.append(s[0]), stated_off.append(s5[0])
    return {"points": len(centre), "passes": int(np.isfinite(R[:, centre]).any(axis=1).sum()), "lags": lags, "n": n,
            "offset": offset, "single": float(np.median(single)), "contrast": float(np.median(contrast)),
            "gls": float(np.median(gls)), "gls_stated": float(np.median(stated)),
            "gls_offset": float(np.median(gls_off)), "gls_offset_stated": float(np.median(stated_off)),
            "response_offset": float(settlement_response(offset))}


#: The settlement's D2 part grows by this much a day [m]: 0.5 mm over 30 days, of which about three
#: quarters reach an estimate's D2 band (on the settlement's stretch the alarmed point's change on
#: the day of its alarm is 0.78 of the true depth).
SETTLEMENT_RATE = 0.75 * SETTLEMENT[2] / SETTLEMENT[3]


def settlement_delay(sigma: float, per_day: int, *, histories: int = 1000, days: int = 24, arl_days: float = 25000.0,
                     seed: int = 20261225) -> dict:
    """The day the settlement is alarmed over simulated histories of one settlement point: ``per_day``
    passes a day at uniform hours from 6 to 22 h, each the dip's D2 part (:data:`SETTLEMENT_RATE`
    from :data:`SETTLEMENT`'s first day, times the fit's response at the dip's distance from the
    nearest point) plus Gaussian noise of ``sigma`` (the per-pass noise the store's points show), the
    ramp GLR (:func:`~maglevsim.line.fusion.ramp_glr`, the line state's detector) at its threshold
    for ``arl_days`` per point. Returns the 10th, 50th and 90th percentile of the alarm day and the
    share alarmed within a week of the start."""
    rng = np.random.default_rng(seed)
    off = abs(SETTLEMENT[0] - SETTLEMENT_STEP * round(SETTLEMENT[0] / SETTLEMENT_STEP))
    rate = SETTLEMENT_RATE * float(settlement_response(off))
    day = np.repeat(np.arange(days), per_day)
    alarm = np.full(histories, np.inf)
    for i in range(histories):
        t = np.sort(day * DAY + rng.uniform(6.0, 22.0, day.size) * 3600.0)
        y = rate * np.clip(t / DAY - SETTLEMENT[1], 0.0, None) + rng.normal(0.0, sigma, t.size)
        g = ramp_glr(t, y, np.full(t.size, sigma), arl=arl_days * per_day, per_day=per_day)
        if g.alarm >= 0:
            alarm[i] = np.floor(t[g.alarm] / DAY)
    return {"per_day": per_day, "histories": histories, "offset": off, "percentiles": np.percentile(alarm, [10, 50, 90]),
            "within_week": float(np.mean(alarm <= SETTLEMENT[1] + 7))}


# -- the report --------------------------------------------------------------------------------------
def _met(ok: bool) -> str:
    return "met" if ok else "NOT met"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--days", type=int, default=24)
    ap.add_argument("--passes-per-day", type=int, default=4)
    ap.add_argument("--duration", default="50 s")
    ap.add_argument("--start", default="1900 m")
    ap.add_argument("--arl-days", type=float, default=25000.0,
                    help="the change detectors' in-control ARL in days of one item (line_state's arl_days): "
                         "1/ARL false alarms per item-day at any number of passes a day (default 25,000: "
                         "10^5 passes at 4 a day)")
    ap.add_argument("--out", default="line_survey_bench", help="folder of the survey and its store (kept: a rerun "
                                                                 "resumes)")
    ap.add_argument("--quick", action="store_true", help="3 days of one 10 s pass")
    args = ap.parse_args()
    if args.quick:
        args.days, args.passes_per_day, args.duration = 3, 1, "10 s"
    out = Path(args.out)
    survey = survey_from_text(survey_text(args.days, args.passes_per_day, args.start, args.duration),
                              base_dir=EXAMPLE_SURVEY.parent, where="line_survey.toml")
    simulate(survey, out)
    line = load_line(out / "line.toml")
    ingest(out, line)
    refused = json.loads((out / "bench_refused.json").read_text()) if (out / "bench_refused.json").is_file() else {}
    times = _times(out)

    with SurveyStore.open(out / "store", line=line.name) as store:
        reg = score_registration(out, store, refused)
        passes = store.passes()
        days = sorted(int(d) for d in passes["day"].unique())
        t0 = time.perf_counter()
        state = line_state(store, line, arl_days=args.arl_days)
        state, alarms = judge(state, line)
        t_state = time.perf_counter() - t0
        fus = score_fusion(out, store, line, state, days[-1])
        ch = score_changes(out, store, line, days, args.arl_days)
        noise = score_settlement_noise(store)
        jdg = score_judgement(out, line, state, alarms, days)

    r = reg["table"]
    print(f"\nsurvey: {survey.passes} passes ({args.days} days x {args.passes_per_day}), start {args.start}, "
          f"{args.duration} each; ingested {len(r)}, refused {len(refused)}")
    print("\n1. registration (registered chainage of each matched joint vs its true chainage)")
    print(f"   per pass RMS: median {np.median(r['rms']) * 1e3:.2f} mm, worst pass {r['rms'].max() * 1e3:.2f} mm "
          f"(target 5 mm: {_met(r['rms'].max() <= 5e-3)}); worst joint {r['worst'].max() * 1e3:.2f} mm "
          f"(target 10 mm: {_met(r['worst'].max() <= 10e-3)})")
    print(f"   matched {r['matched'].sum()} of {r['true_in_span'].sum()} true joint-rails in the passes' spans, "
          f"{r['extra'].sum()} extra detections; misregistered joints {r['wrong'].sum()} in "
          f"{int((r['wrong'] > 0).sum())} passes, refused {len(refused)} "
          f"(target none: {_met(r['wrong'].sum() == 0 and not refused)})")
    print(f"   odometer scale errors {np.min(r['odometer_scale']) - 1:+.4%} to {np.max(r['odometer_scale']) - 1:+.4%}; "
          f"store's own residual median {np.median(r['store_rms']) * 1e3:.2f} mm")
    print("\n2. fusion (state after all passes vs the last day's truth)")
    print(f"   joints: {fus['joint_rails']} joint-rails, {fus['passes_min']}-{fus['passes_max']} passes fused; "
          f"RMS {fus['rms'] * 1e6:.2f} um all, {fus['rms_unchanged'] * 1e6:.2f} um unchanged "
          f"(bias {fus['bias'] * 1e6:+.2f} um, worst {fus['worst_unchanged'] * 1e6:.2f} um) "
          f"(target 0.5 um: {_met(fus['rms'] <= 0.5e-6)}); changed joints' errors "
          + ", ".join(f"{k}: {v * 1e6:+.2f} um" for k, v in fus["changed"].items()))
    print(f"   single pass: median RMS {fus['single_median'] * 1e6:.2f} um "
          f"({fus['single_range'][0] * 1e6:.2f}-{fus['single_range'][1] * 1e6:.2f})")
    print(f"   D1 segments: {fus['d1_segment_rails']} segment-rails ({fus['d1_passes']} passes), RMS "
          f"{fus['d1_rms'] * 1e6:.2f} um (bias {fus['d1_bias'] * 1e6:+.2f} um) "
          f"(target 5 um: {_met(fus['d1_rms'] <= 5e-6)}); single pass median {fus['d1_single_median'] * 1e6:.2f} um")
    print("   the states' standard deviations against their errors (error / value_std, RMS 1 where honest): "
          + "; ".join(f"{q}: RMS {r:.2f} over {n}, {f:.0%} beyond 2" for q, (r, n, f) in fus["z"].items()))
    print("\n3. change detection and judgement (the state judged after each day)")
    if ch["growth_covered"] and ch["growth_cross_day"] is None:
        print(f"   growing joint {ch['growth_joint']} left: not 0.05 mm above its day-0 step within the survey's days; "
              f"not measured (first alarmed on day {ch['growth_alarm_day']})")
    elif ch["growth_covered"]:
        ok = ch["growth_alarm_day"] is not None and ch["growth_cross_day"] is not None and \
            ch["growth_alarm_day"] <= ch["growth_cross_day"] + 2
        print(f"   growing joint {ch['growth_joint']} left: true step +0.05 mm above day 0 on day "
              f"{ch['growth_cross_day']}, first alarmed on day {ch['growth_alarm_day']} (target within 2 days: {_met(ok)})")
    else:
        print(f"   growing joint {ch['growth_joint']} left: outside the stretch the passes cover; not measured")
    ms = ch["maintenance_step"]
    if ch["maintenance_covered"]:
        print(f"   replaced joint {ch['maintenance_joint']} left (day 20, {ms[0] * 1e3:.3f} -> {ms[1] * 1e3:.3f} mm): "
              f"first alarmed on day {ch['maintenance_alarm_day']}; detected on days {ch['maintenance_seen']}")
    else:
        print(f"   replaced joint {ch['maintenance_joint']} left: outside the stretch the passes cover")
    if ch["settlement_covered"]:
        first = min((a[0] for a in ch["settlement_alarms"]), default=None)
        print(f"   settlement at {SETTLEMENT[0]} m from day {SETTLEMENT[1]}: first change alarm on a segment holding it on day "
              f"{first} (target within a week, by day {SETTLEMENT[1] + 7}: "
              f"{_met(first is not None and first <= SETTLEMENT[1] + 7)}); "
              + ", ".join(f"day {d} {q} {r} {lv}" for d, q, r, lv in ch["settlement_alarms"]))
    else:
        print(f"   settlement at {SETTLEMENT[0]} m: outside the stretch the passes cover; not measured")
    jd, sd = ch["observed"]["joint"], ch["observed"]["segment"]
    fj = [a for a in ch["false"] if a["kind"] == "joint"]
    fs = [a for a in ch["false"] if a["kind"] == "segment" and a["quantity"] != SETTLEMENT_Q]
    fp = [a for a in ch["false"] if a["quantity"] == SETTLEMENT_Q]
    pd_ = ch["observed"]["settlement"]
    print(f"   false alarms: {len(fj)} in {jd} joint-days ({len(fj) / max(jd, 1) * 1e4:.1f} per 10,000; target 1: "
          f"{_met(len(fj) / max(jd, 1) <= 1e-4)}), {len(fs)} in {sd} segment-days, {len(fp)} in {pd_} "
          f"settlement-point-days")
    k_line = len(passes) / max(1, len(days))
    print(f"   the detectors set for {1e4 / args.arl_days:.2g} false alarms per 10,000 item-days (ARL {args.arl_days:,.0f} "
          f"days: {args.arl_days * k_line:,.0f} passes at {k_line:g} a day, {1 / (args.arl_days * k_line):.2g} per pass); "
          f"the ramp GLR's threshold F = {glr_threshold(args.arl_days * k_line, k_line):.2f}")
    if noise:
        print(f"   settlement points' noise per pass ({noise['points']} points far from the settlement, {noise['passes']} "
              f"passes): a point's fit {noise['single'] * 1e6:.1f} um; the contrast y_k - (y_k-1 + y_k+1) / 2 over its "
              f"response {noise['contrast'] * 1e6:.1f} um; the least-squares depth over {noise['n']} points (covariance "
              f"from the other half of the passes) {noise['gls'] * 1e6:.1f} um (stated {noise['gls_stated'] * 1e6:.1f}), "
              f"of a dip {noise['offset']:g} m off a point {noise['gls_offset'] * 1e6:.1f} um (stated "
              f"{noise['gls_offset_stated'] * 1e6:.1f}; the point's own fit over its response "
              f"{noise['response_offset']:.2f}: {noise['single'] / noise['response_offset'] * 1e6:.1f} um)")
        for k in sorted({args.passes_per_day, 4, 8, 12}):
            dl = settlement_delay(noise["single"], k, arl_days=args.arl_days)
            p10, p50, p90 = dl["percentiles"]
            print(f"   the settlement's alarm day at this noise, {dl['histories']} simulated histories of {k} passes a day "
                  f"(the dip {dl['offset']:.2f} m from a point): median {p50:g} (10-90 % {p10:g}-{p90:g}); within a "
                  f"week (by day {SETTLEMENT[1] + 7}) {dl['within_week']:.0%}")
    for a in ch["false"]:
        print(f"     day {a['day']}: [{a['level']}] {a['message']}")
    print(f"   true alarms: {len(ch['true'])}")
    for a in ch["true"]:
        print(f"     day {a['day']}: [{a['level']}] {a['message']}")
    print(f"   alarms of the final judgement: {len(alarms)}; state and judgement {t_state:.1f} s")
    print("   judgement after the last day (limit alarms at 95 % confidence; joints and segments):")
    for lv, v in jdg.items():
        prec = v["right"] / v["alarms"] if v["alarms"] else float("nan")
        rec = v["caught"] / v["beyond_week"] if v["beyond_week"] else float("nan")
        print(f"     {lv}: {v['alarms']} alarms, {v['right']} truly beyond ({prec:.1%}; target 95 %); "
              f"{v['beyond_week']} truly beyond it all the last week, {v['caught']} alarmed ({rec:.1%}; target 99 %)"
              + "".join(f"; {kind}s {c} of {b}" for kind, (b, c) in sorted(v["by_kind"].items())))
        for q, r, c, margin, sd in v["missed"]:
            print(f"       not alarmed: {q} {r} at {c:.1f} m, truly {margin * 1e6:+.1f} um beyond the {lv} level, "
                  f"the state's standard deviation {sd * 1e6:.1f} um ({margin / sd:.2f} of them)")
    print("\n4. speed (seconds of this process: wall / CPU)")
    sim = pd.DataFrame(times["simulate"]).T
    ing = pd.DataFrame(times["ingest"]).T
    if len(sim):
        # the passes come back in batches (several at one commit): the mean, not the median
        print(f"   simulation: {sim['wall'].mean():.2f} / {sim['cpu'].mean():.2f} s per pass (mean of {len(sim)}, the "
              f"record written included; the days' truth files before them not)")
    if len(ing):
        per_min = ing["wall"] / (ing["record"] / 60.0)
        print(f"   ingestion: {ing['wall'].median():.1f} / {ing['cpu'].median():.1f} s per pass of "
              f"{ing['record'].median():.1f} s (median of {len(ing)}); {per_min.median():.1f} s per minute of record "
              f"(target 1 min per 8 min: 7.5 s per minute of record: {_met(per_min.median() <= 7.5)})")


if __name__ == "__main__":
    main()
