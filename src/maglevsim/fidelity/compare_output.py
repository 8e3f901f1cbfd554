"""compare-models' tables, figures and files: the differences between models and the linearization error.

The rows are those of :func:`maglevsim.fidelity.compare.difference_rows` and
:func:`~maglevsim.fidelity.compare.linearization_sweep`; :func:`maglevsim.fidelity.compare.compare_models`
writes them.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Mapping

import numpy as np

from ..geometry import CORNER_NAMES
from ..io import atomic_write
from ..simulation import Result

__all__ = ["format_differences", "format_linearization", "overlay_figure", "linearization_figure"]


def format_differences(rows: list[dict]) -> str:
    """The difference table as text: one line per case, model and channel.

    Parameters
    ----------
    rows : list of dict
        From :func:`difference_rows`.

    Returns
    -------
    str
    """
    lines = [f"{'case':<7}{'model':<19}{'chan':<6}{'peak':>11}{'at t [s]':>10}{'final':>11}"
             f"{'d peak':>11}{'d final':>11}  unit", "-" * 92]
    nan = float("nan")
    for r in rows:
        flag = "  (stopped at an event)" if r["stopped"] else ""
        lines.append(f"{r['case']:<7}{r['model']:<19}{r['channel']:<6}{r['peak']:>11.5f}{r['t_peak_s']:>10.4f}"
                     f"{r['final']:>11.5f}{r.get('d_peak', nan):>+11.5f}{r.get('d_final', nan):>+11.5f}"
                     f"  {r['unit']}{flag}")
    return "\n".join(lines)


def format_linearization(rows: list[dict]) -> str:
    """The sweep as text.

    Parameters
    ----------
    rows : list of dict
        From :func:`linearization_sweep`.

    Returns
    -------
    str
    """
    lines = [f"{'jump [mm]':>10}{'peak c [mm]':>13}{'max |dc| [mm]':>15}{'% of peak':>11}{'% of peak i':>13}",
             "-" * 62]
    for r in rows:
        lines.append(f"{r['height_mm']:>10.3f}{r['peak_clearance_mm']:>13.5f}{r['max_error_mm']:>15.6f}"
                     f"{r['error_pct']:>11.3f}{r['current_error_pct']:>13.3f}" + ("  contact" if r["contact"] else ""))
    return "\n".join(lines)


def _write_csv(path: Path, rows: list[dict]) -> None:
    keys = list(rows[0].keys()) if rows else []
    for r in rows:
        keys += [k for k in r if k not in keys]

    def write(tmp):
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=keys)
            w.writeheader()
            for r in rows:
                w.writerow({k: (f"{v:.10g}" if isinstance(v, float) else v) for k, v in r.items()})
    atomic_write(path, write)


def overlay_figure(results: Mapping[str, Result], prefix: str, *, scale: float = 1.0, unit: str = "", title: str = "",
                   window: tuple[float, float] | None = None):
    """One panel per corner (laid out as seen from above), one line per model.

    Parameters
    ----------
    results : mapping str -> Result
        Model name -> its run (:func:`~maglevsim.fidelity.compare.run_models`).
    prefix : str
        Channel series plotted: ``"c"`` (clearances ``c1..c4``) or ``"i"`` (currents).
    scale : float
        Factor from SI to the plotted unit (1e3 for mm).
    unit : str
        The plotted unit, for the axis label.
    title : str
    window : (float, float), optional, [s]
        Time span shown; default the whole record.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from ..plots import CORNER_LAYOUT, plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True, sharey=True)
    for k, (r, c) in CORNER_LAYOUT.items():
        ax = axes[r, c]
        for j, (model, res) in enumerate(results.items()):
            sel = slice(None) if window is None else (res.t >= window[0]) & (res.t <= window[1])
            ax.plot(res.t[sel], scale * res[f"{prefix}{k}"][sel], lw=1.4 if j == 0 else 1.0,
                    ls=("-", "--", "-.", ":")[j % 4], label=model)
        ax.set_title(f"{prefix}{k} ({CORNER_NAMES[k]})")
        ax.grid(True, alpha=0.3)
        if c == 0:
            ax.set_ylabel(f"{prefix} [{unit}]")
        if r == 1:
            ax.set_xlabel("t [s]")
    axes[0, 0].legend(loc="best", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def linearization_figure(rows: list[dict]):
    """Error in % of the peak clearance against jump height, and the absolute error on log axes.

    Parameters
    ----------
    rows : list of dict
        :func:`~maglevsim.fidelity.compare.linearization_sweep`'s rows.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from ..plots import plt

    H = np.array([r["height_mm"] for r in rows])
    pct = np.array([r["error_pct"] for r in rows])
    err = np.array([r["max_error_mm"] for r in rows])
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    a.plot(H, pct, "o-")
    a.set_xlabel("jump height [mm]")
    a.set_ylabel("nonlinear - linear [% of peak clearance]")
    a.grid(True, alpha=0.3)
    b.loglog(H, err, "o-", label="max |c_nonlinear - c_linear|")
    if H.size >= 2 and np.all(err > 0):
        b.loglog(H, err[0] * (H / H[0]) ** 2, "k:", label="slope 2 (square law)")
    b.set_xlabel("jump height [mm]")
    b.set_ylabel("error [mm]")
    b.grid(True, which="both", alpha=0.3)
    b.legend(fontsize=8)
    fig.suptitle("Linearization error of the magnet, paper's run (jump at corner 2)")
    fig.tight_layout()
    return fig
