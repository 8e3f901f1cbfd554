"""Figures of the analysis report (matplotlib, Agg). Each builder returns a Figure; write it
with :func:`maglevsim.plots.save_figure`."""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from ..plots import plt
from .margins import LoopMargins
from .modes import Mode
from .sweep import SweepPoint

__all__ = ["mode_map", "loop_bode", "sensitivity_figure", "transmissibility_figure", "sweep_figure",
           "contact_risk_figure"]

_GROUP_COLOURS = {"body": "C0", "amplifier": "C1", "filter": "C2", "delay": "C3", "controller": "C4", "other": "C7"}
_STYLES = {"corner1": ("C0", "-"), "corner2": ("C0", "--"), "corner3": ("C0", "-."), "corner4": ("C0", ":"),
           "heave": ("C1", "-"), "roll": ("C2", "-"), "pitch": ("C3", "--")}


def mode_map(modes: Sequence[Mode]):
    """Natural frequency against damping ratio of every mode, coloured by the block that moves.

    Modes of equal pole (roll and pitch with the plate inertias) share one marker and one label.

    Parameters
    ----------
    modes : sequence of Mode
        As from :func:`~maglevsim.analysis.modes.modes`; those with ``Im(pole) < 0`` are skipped.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = plt.subplots(figsize=(9, 4.8))
    clusters: dict[tuple[float, float], list[Mode]] = {}
    for m in modes:
        if m.pole.imag < 0:
            continue
        key = (float(f"{m.pole.real:.6g}"), float(f"{m.pole.imag:.6g}"))
        clusters.setdefault(key, []).append(m)
    seen = set()
    for n, group in enumerate(clusters.values()):
        m = group[0]
        x = max(m.freq_hz, 1e-3)
        colour = _GROUP_COLOURS.get(m.group, "C7")
        ax.scatter(x, m.damping, color=colour, label=None if m.group in seen else m.group, s=28,
                   marker="o" if m.stable else "x", zorder=3)
        seen.add(m.group)
        if m.group == "body" or not m.stable:
            text = ", ".join(dict.fromkeys(g.label for g in group))
            ax.annotate(text, (x, m.damping), fontsize=7, xytext=(5, -10 if n % 2 else 4),
                        textcoords="offset points")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("natural frequency [Hz]")
    ax.set_ylabel("damping ratio [-]")
    ax.set_title("Closed-loop modes (x: unstable); body modes labelled, all listed in the table")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    return fig


def loop_bode(f_hz: np.ndarray, responses: Mapping[str, np.ndarray], margins: Sequence[LoopMargins] = ()):
    """Bode diagram of each loop transfer ``L`` (closing as ``1/(1+L)``), crossovers marked.

    Parameters
    ----------
    f_hz : ndarray, shape (n_f,), [Hz]
    responses : mapping of str to ndarray, complex, shape (n_f,), [-]
        Loop name -> ``L(j 2 pi f)``.
    margins : sequence of LoopMargins
        Their gain crossovers are marked on the magnitude plot, coloured by ``loop``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for name, L in responses.items():
        colour, style = _STYLES.get(name, ("C7", "-"))
        ax1.semilogx(f_hz, 20 * np.log10(np.abs(L)), color=colour, ls=style, lw=1.2, label=name)
        ax2.semilogx(f_hz, np.degrees(np.unwrap(np.angle(L))), color=colour, ls=style, lw=1.2)
    for m in margins:
        colour, _ = _STYLES.get(m.loop, ("C7", "-"))
        if m.gain_crossover_hz:
            ax1.plot(m.gain_crossover_hz, 0.0, "o", color=colour, ms=4)
    ax1.axhline(0.0, color="k", lw=0.8)
    ax1.set_ylabel("|L| [dB]")
    ax1.set_ylim(-80, 60)
    ax1.legend(fontsize=8, ncol=4)
    ax1.set_title("Loop transfers L (closed loop 1/(1+L)); corners 1-4 coincide, roll and pitch too")
    for y in (-180, 180, -540):
        ax2.axhline(y, color="k", lw=0.6, ls=":")
    ax2.set_ylabel("arg L [deg]")
    ax2.set_xlabel("frequency [Hz]")
    for ax in (ax1, ax2):
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return fig


def sensitivity_figure(f_hz: np.ndarray, responses: Mapping[str, np.ndarray]):
    """``|S| = |1/(1+L)|`` and ``|T| = |L/(1+L)|`` of each loop.

    Parameters
    ----------
    f_hz : ndarray, shape (n_f,), [Hz]
    responses : mapping of str to ndarray, complex, shape (n_f,), [-]
        Loop name -> ``L(j 2 pi f)``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    for name, L in responses.items():
        colour, style = _STYLES.get(name, ("C7", "-"))
        ax1.semilogx(f_hz, 20 * np.log10(np.abs(1 / (1 + L))), color=colour, ls=style, lw=1.2, label=name)
        ax2.semilogx(f_hz, 20 * np.log10(np.abs(L / (1 + L))), color=colour, ls=style, lw=1.2)
    ax1.set_ylabel("|S| [dB]")
    ax1.set_title("Sensitivity S = 1/(1+L) and complementary sensitivity T = L/(1+L)")
    ax1.legend(fontsize=8, ncol=4)
    ax2.set_ylabel("|T| [dB]")
    ax2.set_xlabel("frequency [Hz]")
    for ax in (ax1, ax2):
        ax.axhline(0.0, color="k", lw=0.8)
        ax.grid(True, which="both", alpha=0.3)
        ax.set_ylim(-60, 30)
    fig.tight_layout()
    return fig


def transmissibility_figure(f_hz: np.ndarray, trans: Mapping[str, Mapping[str, np.ndarray]]):
    """Gap and acceleration transmissibility of each jump pattern.

    Parameters
    ----------
    f_hz : ndarray, shape (n_f,), [Hz]
    trans : mapping of str to mapping of str to ndarray, complex, shape (n_f,)
        Pattern name -> ``{"gap": g/h [m/m], "acceleration": a/h [m/s^2 per m]}``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    styles = ("-", "-", "--", ":")
    for n, (pattern, t) in enumerate(trans.items()):
        kw = dict(color=f"C{n}", lw=1.3, ls=styles[n % 4])
        ax1.loglog(f_hz, np.abs(t["gap"]), label=pattern, **kw)
        ax2.loglog(f_hz, np.abs(t["acceleration"]), **kw)
    ax1.set_ylabel("|g / h| [m/m]")
    ax1.set_title("Guideway-to-gap and guideway-to-acceleration transmissibility\n"
                  "(response read through the jump pattern; roll-like and pitch-like coincide when the inertias "
                  "are the plate's)", fontsize=10)
    ax1.legend(fontsize=8)
    ax2.set_ylabel("|a / h| [(m/s^2)/m]")
    ax2.set_xlabel("frequency [Hz]")
    for ax in (ax1, ax2):
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return fig


def _by_case(points: Sequence[SweepPoint]) -> dict[str, list[SweepPoint]]:
    out: dict[str, list[SweepPoint]] = {}
    for pt in points:
        out.setdefault(pt.case, []).append(pt)
    return out


def sweep_figure(points: Sequence[SweepPoint], c_0: float, margin: float):
    """Peak gap deviation, smallest gap, peak corner acceleration and Wk MTVV against speed.

    Parameters
    ----------
    points : sequence of SweepPoint
        One line per ``case``.
    c_0 : float, [m]
        Nominal clearance, drawn as a reference line on the smallest-gap plot.
    margin : float, [m]
        Clearance margin, drawn as a red dashed line on the smallest-gap plot.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    height = points[0].height if points else 0.0
    for n, (case, pts) in enumerate(_by_case(points).items()):
        v = [p.speed for p in pts]
        kw = dict(color=f"C{n}", marker="o", ms=3, lw=1.2, label=case)
        axes[0, 0].plot(v, [1e3 * p.peak_gap_deviation for p in pts], **kw)
        axes[0, 1].plot(v, [1e3 * p.min_gap for p in pts], **kw)
        axes[1, 0].plot(v, [p.peak_acceleration for p in pts], **kw)
        axes[1, 1].plot(v, [p.wk_mtvv for p in pts], **kw)
    axes[0, 1].axhline(1e3 * margin, color="r", lw=0.9, ls="--", label="clearance margin")
    axes[0, 1].axhline(1e3 * c_0, color="k", lw=0.6, ls=":")
    titles = [("peak |g| [mm]", "Peak gap deviation"), ("c_0 + min g [mm]", "Smallest physical gap"),
              ("max |a_k| [m/s^2]", "Peak corner acceleration"), ("Wk MTVV [m/s^2]", "Body comfort (ISO 2631-1 Wk, 1 s)")]
    for ax, (ylabel, title) in zip(axes.flat, titles):
        ax.set_xscale("log")
        ax.set_ylabel(ylabel)
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("speed [m/s]")
    axes[0, 1].legend(fontsize=8)
    fig.suptitle(f"Joint of {1e3 * height:g} mm crossed at speed (positive widens the gap)")
    fig.tight_layout()
    return fig


def contact_risk_figure(points: Sequence[SweepPoint], margin: float):
    """Largest joint height that keeps the gap above the margin, against speed; risk region shaded.

    Parameters
    ----------
    points : sequence of SweepPoint
        One pair of lines (narrowing, widening joint) per ``case``.
    margin : float, [m]
        The clearance margin, quoted in the title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = plt.subplots(figsize=(9, 4.8))
    cases = _by_case(points)
    for n, (case, pts) in enumerate(cases.items()):
        v = [p.speed for p in pts]
        ax.plot(v, [1e3 * p.max_height_narrowing for p in pts], color=f"C{n}", marker="o", ms=3,
                label=f"{case}: narrowing joint")
        ax.plot(v, [1e3 * p.max_height_widening for p in pts], color=f"C{n}", ls="--", marker="s", ms=3,
                label=f"{case}: widening joint")
    finite = [1e3 * p.max_height for p in points if np.isfinite(p.max_height)]
    if finite:
        speeds = sorted({p.speed for p in points})
        lowest = [min(1e3 * p.max_height for p in points if p.speed == v) for v in speeds]
        top = max(finite) * 4
        ax.fill_between(speeds, lowest, top, color="r", alpha=0.06, label="contact risk (some case)")
        ax.set_ylim(min(finite) / 2, top)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("speed [m/s]")
    ax.set_ylabel("largest safe joint height [mm]")
    ax.set_title(f"Contact risk: above a line the physical gap falls below {1e3 * margin:g} mm (linear model)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
