"""The operator's report of a line: one self-contained HTML page and the state as data.

:func:`write_report` writes, into a folder:

- ``report.html``: the map along the chainage (each rail's joints, their fused steps coloured by
  class, and each band's segment values against the limits), the alarms with their evidence (the
  history of each alarming joint or segment: every pass's value with its error bar, the fused
  state, the limits, where the change began; and the passes that saw it), and each pass's
  quality (vehicle, speeds, calibration, registration residual);
- ``state.csv`` and ``state.json``: every joint and segment's judged state
  (:func:`maglevsim.line.judge.judge`), and ``alarms.csv``: the alarms.

Figures are drawn with matplotlib's object interface (no global state) at a low resolution, and
the histories of at most ``max_figures`` alarms are drawn, so a 10 km line reports in seconds.
"""

from __future__ import annotations

import io
import json
import math
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pandas as pd

from ..io import atomic_write_text
from ..io.html import html_figure, html_page, html_table
from .fusion import DAY
from .judge import assess
from .spec import BANDS, LEVELS, RAILS, Line

__all__ = ["CLASS_COLOURS", "write_report"]

#: Colour of each class on the map.
CLASS_COLOURS = {"no limit": "#999999", "ok": "#2a9d2a", "alert": "#e0c000", "intervention": "#f07800",
                 "immediate": "#d01010"}


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    return buf.getvalue()


def _figure(rows: int, height: float = 2.4):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, height * rows), layout="constrained")
    axes = [fig.add_subplot(rows, 1, k + 1) for k in range(rows)]
    return fig, axes


def _map_joints(state: pd.DataFrame, line: Line) -> bytes:
    fig, axes = _figure(2)
    js = state[state["kind"] == "joint"]
    for ax, rail in zip(axes, RAILS):
        j = js[js["rail"] == rail]
        for cls, colour in CLASS_COLOURS.items():
            sel = j[j["class"] == cls]
            if len(sel):
                ax.scatter(sel["chainage"] / 1e3, np.abs(sel["value"]) * 1e3, s=6 if cls == "ok" else 18, c=colour,
                           label=f"{cls} ({len(sel)})", zorder=3 if cls != "ok" else 2)
        lim = line.limit("joint_step", rail)
        if lim is not None:
            for lv, v in lim.levels().items():
                ax.axhline(v * 1e3, color=CLASS_COLOURS[lv], lw=0.8, ls="--")
        ax.set_ylabel(f"{rail}: |step| [mm]")
        ax.set_xlim(line.chainage_start / 1e3, line.chainage_end / 1e3)
        ax.legend(loc="upper right", fontsize=7, ncol=5)
        for s in line.stations:
            ax.axvline(s.chainage / 1e3, color="#888", lw=0.6)
    axes[-1].set_xlabel("chainage [km]")
    return _png(fig)


def _map_segments(state: pd.DataFrame, line: Line) -> bytes | None:
    seg = state[state["kind"] == "segment"]
    bands = [b for b in BANDS if (seg["quantity"] == b).any()]
    if not bands:
        return None
    fig, axes = _figure(len(bands))
    for ax, band in zip(axes, bands):
        for rail, ls in zip(RAILS, ("-", ":")):
            s = seg[(seg["quantity"] == band) & (seg["rail"] == rail)].sort_values("chainage")
            if len(s):
                x = np.column_stack([s["chainage"], s["end"]]).ravel() / 1e3
                y = np.repeat(s["value"].to_numpy() * 1e3, 2)
                ax.plot(x, y, ls, lw=1, color="#333", label=f"{rail}")
                bad = s[s["class"].isin(LEVELS)]
                for cls in LEVELS:
                    b = bad[bad["class"] == cls]
                    if len(b):
                        ax.scatter((b["chainage"] + b["end"]) / 2e3, b["value"] * 1e3, c=CLASS_COLOURS[cls], s=18,
                                   zorder=3)
        lim = line.limit(band, "left")
        if lim is not None:
            for lv, v in lim.levels().items():
                ax.axhline(v * 1e3, color=CLASS_COLOURS[lv], lw=0.8, ls="--")
        ax.set_ylabel(f"{band} RMS [mm]")
        ax.set_xlim(line.chainage_start / 1e3, line.chainage_end / 1e3)
        ax.legend(loc="upper right", fontsize=7)
    axes[-1].set_xlabel("chainage [km]")
    return _png(fig)


def _history(store, alarm, line: Line) -> bytes:
    if alarm["kind"] == "joint":
        h = store.joint_history(alarm["item_id"], alarm["rail"])
        y, s = h["step"].to_numpy(), h["step_std"].to_numpy()
    elif alarm["rail"] == "both":                  # a settlement point: the two rails' mean
        left, right = (store.segment_history(alarm["quantity"], alarm["item_id"], r) for r in RAILS)
        h = left.merge(right[["pass_id", "value", "value_std"]], on="pass_id", suffixes=("", "_r"))
        y = 0.5 * (h["value"].to_numpy() + h["value_r"].to_numpy())
        s = 0.5 * np.hypot(h["value_std"].to_numpy(dtype=float), h["value_std_r"].to_numpy(dtype=float))
    else:
        h = store.segment_history(alarm["quantity"], alarm["item_id"], alarm["rail"])
        y, s = h["value"].to_numpy(), h["value_std"].to_numpy(dtype=float)
    t0 = float(h["t"].min()) if len(h) else 0.0
    d = (h["t"].to_numpy() - t0) / DAY
    fig, (ax,) = _figure(1, 2.6)
    ax.errorbar(d, y * 1e3, yerr=np.nan_to_num(s) * 1e3, fmt="o", ms=3, lw=0.8, color="#335")
    ax.axhline(alarm["value"] * 1e3, color="#555", lw=0.8, label="state")
    lim = line.limit(alarm["quantity"], alarm["rail"])
    if lim is not None:
        sign = -1 if alarm["kind"] == "joint" and alarm["value"] < 0 else 1
        for lv, v in lim.levels().items():
            ax.axhline(sign * v * 1e3, color=CLASS_COLOURS[lv], lw=0.8, ls="--", label=lv)
    since = alarm.get("since_time")
    if isinstance(since, str) and since:
        ts = datetime.fromisoformat(since).timestamp()
        ax.axvline((ts - t0) / DAY, color="#c22", lw=1, label="since")
    ax.set_xlabel("days since the first pass")
    ax.set_ylabel("[mm]")
    ax.legend(fontsize=7, loc="best")
    return _png(fig)


def _mm(v) -> str:
    return "" if v is None or not np.isfinite(v) else f"{v * 1e3:.3f}"


def write_report(store, line: Line, out: str | Path, *, confidence: float = 0.95, window: float = 14.0,
                 reference: int = 20, arl: float = 1e5, max_figures: int = 20,
                 arl_days: float | None = None) -> dict[str, Path]:
    """Write the report and the state's export (module docstring).

    Parameters
    ----------
    store : maglevsim.line.store.SurveyStore
    line : Line
    out : str or Path
        Folder (made if missing; the files in it replaced).
    confidence : float
        An alarm's least probability (:func:`maglevsim.line.judge.assess`).
    window : float, [day]
        Of :func:`maglevsim.line.judge.assess`.
    reference : int
        Of :func:`maglevsim.line.judge.assess`.
    arl : float, [passes]
        Of :func:`maglevsim.line.judge.assess`.
    max_figures : int
        Alarms whose history is drawn.
    arl_days : float, optional, [days]
        Of :func:`maglevsim.line.judge.assess`.

    Returns
    -------
    dict of str to Path
        ``report``, ``state_csv``, ``state_json``, ``alarms_csv``.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    state, alarms = assess(store, line, confidence=confidence, window=window, reference=reference, arl=arl,
                           arl_days=arl_days)
    passes = store.passes()
    parts = [f"<h1>Line {line.name}: state</h1>"]
    if state.empty:
        parts.append("<p>No passes in the store.</p>")
    else:
        first = datetime.fromtimestamp(float(passes["t"].min()), UTC).isoformat(timespec="minutes")
        last = datetime.fromtimestamp(float(passes["t"].max()), UTC).isoformat(timespec="minutes")
        counts = state.groupby(["kind", "class"]).size()
        verdict = "bad" if len(alarms) else "ok"
        parts.append(f"<p class='verdict {verdict}'>{len(alarms)} alarm(s) at {confidence:.0%} confidence; "
                     f"{len(passes)} passes from {first} to {last}; length {line.length / 1e3:.3f} km.</p>")
        parts.append(html_table(["item", "class", "count"],
                                [[k, c, str(int(n))] for (k, c), n in counts.items()]))
        parts.append("<h2>Map</h2>")
        parts.append(html_figure("joints.png", _map_joints(state, line),
                                 "Each rail's joints along the chainage: the fused step size, coloured by class; "
                                 "dashed: the limits; grey lines: the stations."))
        seg = _map_segments(state, line)
        if seg is not None:
            parts.append(html_figure("segments.png", seg, "Each band's RMS per segment along the chainage (solid "
                                     "left rail, dotted right), the segments beyond a limit marked; dashed: the "
                                     "left rail's limits."))
        parts.append("<h2>Alarms</h2>")
        if alarms.empty:
            parts.append("<p>None.</p>")
        else:
            parts.append(html_table(["level", "kind", "id", "rail", "chainage [m]", "since", "probability",
                                     "message"],
                                    [[a.level, a.kind, str(a.item_id), a.rail, f"{a.chainage:.3f}",
                                      _text(a.since_time), "" if not np.isfinite(a.probability) else
                                      f"{a.probability:.3f}", a.message] for a in alarms.itertuples()]))
            for k, (_, a) in enumerate(alarms.iterrows()):
                if k >= max_figures:
                    parts.append(f"<p>{len(alarms) - max_figures} more alarm(s): their histories are in the store "
                                 f"and alarms.csv.</p>")
                    break
                ev = json.loads(a["evidence"])
                parts.append(f"<h3>{a['level']}: {a['kind']} {a['item_id']}, {a['rail']} rail, "
                             f"{a['chainage']:.3f} m</h3>")
                parts.append(html_figure(f"alarm{k}.png", _history(store, a, line),
                                         f"Every pass's value with its error bar; the state; the limits; since "
                                         f"when. Passes fused: {', '.join(ev.get('passes', []))}."))
        parts.append("<h2>Passes</h2>")
        head = ["pass", "vehicle", "time", "speed [m/s]", "method", "scale", "registration RMS [mm]",
                "worst [mm]", "matched", "missed", "quality"]
        rows = [[_text(p.pass_id), _text(p.vehicle), _text(p.time), f"{p.speed_min:.1f}-{p.speed_max:.1f}",
                 _text(p.method), f"{p.scale:.5f}", _mm(p.registration_rms), _mm(p.registration_worst),
                 f"{p.joints_matched}/{p.joints_detected}", _text(p.joints_missed), _text(p.quality)]
                for p in passes.itertuples()]
        parts.append(html_table(head, rows))
        cal = [(p.pass_id, json.loads(p.calibration)) for p in passes.itertuples() if p.calibration]
        if cal:
            names = sorted({n for _, c in cal for n in c})
            parts.append("<h3>Calibration</h3>")
            parts.append(html_table(["pass", *names], [[pid, *[_cal(c.get(n)) for n in names]] for pid, c in cal]))
    paths = {"report": out / "report.html", "state_csv": out / "state.csv", "state_json": out / "state.json",
             "alarms_csv": out / "alarms.csv"}
    atomic_write_text(paths["report"], html_page(f"line {line.name}", parts,
                                                 footer=f"maglevsim line report; store {store.path}"))
    atomic_write_text(paths["state_csv"], state.to_csv(index=False))
    records = json.loads(state.to_json(orient="records")) if len(state) else []
    atomic_write_text(paths["state_json"], json.dumps({"line": line.name, "confidence": confidence,
                                                       "items": records}, indent=1) + "\n")
    atomic_write_text(paths["alarms_csv"], alarms.to_csv(index=False))
    return paths


def _text(v) -> str:
    """A cell's text: empty for a missing value (None, NaN)."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    return str(v)


def _cal(c) -> str:
    if isinstance(c, dict) and "estimate" in c:
        e, s = c["estimate"], c.get("std", float("nan"))
        return f"{e:.4g} +- {s:.2g} {c.get('unit', '')}".strip() if math.isfinite(float(s)) else f"{e:.4g}"
    return "" if c is None else str(c)
