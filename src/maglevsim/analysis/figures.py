"""Figures of the analysis report (matplotlib, Agg). Each builder returns a Figure; write it
with :func:`maglevsim.plots.save_figure`."""

from __future__ import annotations

from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np
from matplotlib.ticker import FormatStrFormatter

from ..plots import plt
from .margins import LoopMargins
from .modes import Mode
from .envelope import DIRECTIONS, RATIO_LIMIT
from .sweep import SweepPoint

if TYPE_CHECKING:
    from .envelope import ContactEnvelope

__all__ = ["mode_map", "loop_bode", "sensitivity_figure", "transmissibility_figure", "sweep_figure",
           "contact_risk_figure", "failure_figure"]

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


def _linear_risk(ax, points: Sequence[SweepPoint], margin: float) -> None:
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
    ax.set_title(f"Contact risk: above a line the physical gap falls below {1e3 * margin:g} mm (linear model)")


def contact_risk_figure(points: Sequence[SweepPoint], margin: float, envelope: "ContactEnvelope | None" = None):
    """Largest joint height that keeps the gap above the margin, against speed; risk region shaded.

    With ``envelope``: one panel per joint direction, the nonlinear digital vehicle's envelope
    (solid, the headline) beside the linear model's (dashed) and, with a current limit, the
    envelope without it (dotted); below, the ratio linear / nonlinear, with the band outside
    which the linear figure is not to be used.

    Parameters
    ----------
    points : sequence of SweepPoint
        The linear sweep: one pair of lines (narrowing, widening joint) per ``case``.
    margin : float, [m]
        The clearance margin, quoted in the title.
    envelope : ContactEnvelope, optional
        The contact envelope of the same speeds and cases.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if envelope is None:
        fig, ax = plt.subplots(figsize=(9, 4.8))
        _linear_risk(ax, points, margin)
        axes = [ax]
    else:
        fig, grid = plt.subplots(2, 2, figsize=(11, 7.5), sharex=True, gridspec_kw={"height_ratios": [2.2, 1]})
        axes = list(grid.flat)
        lin = {(p.case, p.speed): p for p in points}
        for col, direction in enumerate(DIRECTIONS):
            ax, rx = grid[0, col], grid[1, col]
            heights = []
            for n, case in enumerate(dict.fromkeys(pt.case for pt in envelope.points)):
                pts = [pt for pt in envelope.points if pt.case == case and pt.direction == direction]
                v = [pt.speed for pt in pts]
                nl = [1e3 * pt.height for pt in pts]
                heights += nl
                ax.plot(v, nl, color=f"C{n}", marker="o", ms=4, lw=1.8, label=f"{case}: nonlinear digital")
                capped = [(pt.speed, 1e3 * pt.height) for pt in pts if pt.capped]
                if capped:
                    ax.plot(*zip(*capped), ls="none", marker="^", color=f"C{n}", ms=7)
                ln = [1e3 * (lin[(case, pt.speed)].max_height_narrowing if direction == "narrowing" else
                             lin[(case, pt.speed)].max_height_widening) if (case, pt.speed) in lin else np.nan
                      for pt in pts]
                heights += [x for x in ln if np.isfinite(x)]
                ax.plot(v, ln, color=f"C{n}", ls="--", lw=1.0, label=f"{case}: linear model")
                if envelope.compared:
                    ax.plot(v, [1e3 * pt.without_limit for pt in pts], color=f"C{n}", ls=":", lw=1.2,
                            label=f"{case}: nonlinear digital, no current limit")
                ratio = [np.nan if pt.ratio is None else min(pt.ratio, 1e3) for pt in pts]
                rx.plot(v, ratio, color=f"C{n}", marker="o", ms=3, label=case)
            speeds = sorted({pt.speed for pt in envelope.points})
            low = [min(1e3 * pt.height for pt in envelope.points if pt.speed == s and pt.direction == direction)
                   for s in speeds]
            finite = [x for x in heights if np.isfinite(x) and x > 0]
            if finite:
                top = max(finite) * 3
                ax.fill_between(speeds, low, top, color="r", alpha=0.06, label="contact risk (nonlinear digital)")
                ax.set_ylim(min(finite) / 2, top)
            ax.set_yscale("log")
            ax.set_ylabel("largest safe joint height [mm]")
            ax.set_title(f"{direction} joint", fontsize=10)
            ax.legend(fontsize=7)
            rx.axhspan(1 / RATIO_LIMIT, RATIO_LIMIT, color="g", alpha=0.1)
            rx.axhline(1.0, color="k", lw=0.6)
            rx.set_yscale("log")
            rx.yaxis.set_major_formatter(FormatStrFormatter("%g"))
            rx.yaxis.set_minor_formatter(FormatStrFormatter("%g"))
            rx.set_ylabel("linear / nonlinear [-]")
            rx.set_xlabel("speed [m/s]")
            rx.set_title(f"outside the band ({1 / RATIO_LIMIT:.2g}..{RATIO_LIMIT:g}): the linear figure is not to be "
                         "used", fontsize=9)
        o = envelope.options
        limit = "no current limit" if o.current_limit is None else f"current limit {o.current_limit:g} A"
        fig.suptitle(f"Contact envelope: above a line the physical gap falls below {1e3 * margin:g} mm\n"
                     f"(sampled-nonlinear, {o.sample_rate:g} Hz, {limit}; triangles: safe up to the "
                     f"{1e3 * envelope.cap:g} mm searched)", fontsize=10)
    for ax in axes:
        ax.set_xscale("log")
        ax.grid(True, which="both", alpha=0.3)
    if envelope is None:
        ax = axes[0]
        ax.set_yscale("log")
        ax.set_xlabel("speed [m/s]")
        ax.set_ylabel("largest safe joint height [mm]")
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def failure_figure(envelope: "ContactEnvelope"):
    """The first unsafe run of each speed and case: gap, current and force of the failing corner.

    One column per case and direction, one line per speed, against the time from the corner's
    stop (its gap at the margin, at the landing clearance or at the singularity); the margin, ``-I_b`` (where the force is least), the current limit
    and the static load are drawn. A line ends where its run ended (the force law's
    singularity, contact at the landing clearance, or the window).

    Parameters
    ----------
    envelope : ContactEnvelope

    Returns
    -------
    matplotlib.figure.Figure
    """
    groups = list(dict.fromkeys((pt.case, pt.direction) for pt in envelope.points))
    fig, axes = plt.subplots(3, len(groups), figsize=(3.4 * len(groups) + 1, 8), sharex=True, squeeze=False)
    speeds = sorted({pt.speed for pt in envelope.points})
    cmap = plt.get_cmap("viridis")
    colour = {v: cmap(k / max(len(speeds) - 1, 1)) for k, v in enumerate(speeds)}
    lim = envelope.options.current_limit
    for col, (case, direction) in enumerate(groups):
        for pt in envelope.points:
            f = pt.failure
            if pt.case != case or pt.direction != direction or f is None:
                continue
            x = 1e3 * (f.t - f.stop_time)
            keep = x >= -40.0
            kw = dict(color=colour[pt.speed], lw=1.0, label=f"{pt.speed:.3g} m/s, {1e3 * abs(f.height):.2g} mm")
            axes[0, col].plot(x[keep], 1e3 * f.gap[keep], **kw)
            axes[1, col].plot(x[keep], f.current[keep], **kw)
            axes[2, col].plot(x[keep], np.clip(f.force[keep], 0, 20 * envelope.load), **kw)
        axes[0, col].axhline(1e3 * envelope.margin, color="r", ls="--", lw=0.8)
        axes[1, col].axhline(-envelope.I_b, color="k", ls="--", lw=0.8)
        if lim is not None:
            for y in (-lim, lim):
                axes[1, col].axhline(y, color="C3", ls=":", lw=0.8)
        axes[2, col].axhline(envelope.load, color="k", ls=":", lw=0.8)
        axes[0, col].set_title(f"{case}, {direction}", fontsize=9)
        axes[2, col].set_xlabel("time from the stop [ms]")
        for ax in axes[:, col]:
            ax.grid(True, alpha=0.3)
    axes[0, 0].set_ylabel("physical gap [mm]\n(red: margin)")
    axes[1, 0].set_ylabel("coil current [A]\n(dashed: -I_b)")
    axes[2, 0].set_ylabel("magnet force [N]\n(dotted: weight; clipped)")
    axes[2, -1].legend(fontsize=6, loc="upper left")
    fig.suptitle("The first unsafe joint at each speed: the corner that stopped the run first", fontsize=10)
    fig.tight_layout()
    return fig
