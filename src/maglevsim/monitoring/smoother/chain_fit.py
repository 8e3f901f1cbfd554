"""The record's acquisition chain identified from its joints' transients.

A joint's step reaches the record through the logger's chain (:mod:`maglevsim.acquisition`); the
gap and the acceleration pass the same chain, so ``y_k = g_k + z_k`` (the gap plus the acceleration
integrated twice, :mod:`.heights`) is the rail's step through the chain, whatever the vehicle. Its
shape carries the chain's phase: a linear-phase filter is symmetric about the step, a causal analog
low-pass delays it (by ``D_1 / D_0``) and rings after it. Each candidate chain's step shape is
fitted to every joint's windows by :mod:`.heights`' generalized least squares, and the candidates
compared by the fit's restricted log-likelihood over all the windows::

    candidates = linear-phase (delay compensated), hold,
                 butterworth 2, 4, 6 and bessel 2, 4 at corners geometric in [0.1, 0.7] x the record's rate

The rail level and shortest wavelength (:data:`.heights.RAIL_SCALES`, :data:`.heights.RAIL_SHORTEST`)
are chosen for the best chain and the chains compared again at them (twice). An analog chain is
kept only where its log-likelihood exceeds the linear-phase one's by :data:`MARGIN` (a logger that
compensates its delay is the default). Its corner is refined by a parabola in ``log(corner)`` through
the best grid point and its neighbours; the parabola's curvature gives the corner's standard error
(scaled by the windows' reduced chi-square where above 1), and the delay's follows (``delay ~ 1 /
corner``).

A pure delay (a linear-phase filter whose delay is not compensated) shifts the whole record alike:
the record cannot tell it from a shifted start position, so it is not identified (it is told).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...acquisition import AnalogLowPass, Chain, LinearPhase, SampleHold
from .heights import (RAIL_SCALES, RAIL_SHORTEST, Whitened, _fit, _looks, _shapes, _stack, _unit_covariance,
                      _window)

__all__ = ["ChainFit", "identify_chain", "chain_loglik", "MARGIN", "FAMILY_ORDERS"]

#: The analog families and orders among the candidates.
FAMILY_ORDERS = (("butterworth", 2), ("butterworth", 4), ("butterworth", 6), ("bessel", 2), ("bessel", 4))

#: The log-likelihood an analog chain must gain over the linear-phase one to be taken.
MARGIN = 10.0


@dataclass(frozen=True)
class ChainFit:
    """The chain the joints' transients fit best.

    Parameters
    ----------
    chain : Chain
    loglik : float
        Its restricted log-likelihood over the joints' windows.
    loglik_linear_phase : float
        The linear-phase (compensated) chain's.
    corner_std : float or None, [Hz]
        The corner's standard error (an analog chain).
    delay_std : float or None, [s]
        The delay's.
    windows : int
        Joint windows fitted.
    chi2 : float
        Their reduced chi-square at the chain found.
    loglik_told : float or None
        The chain told's, at the same rail level (where one was told).
    """

    chain: Chain
    loglik: float
    loglik_linear_phase: float
    corner_std: float | None
    delay_std: float | None
    windows: int
    chi2: float
    loglik_told: float | None = None


def chain_loglik(looks, chain: Chain, *, n_side: int, dt: float, speed: float, length: float, noise_gap: float,
                 noise_acceleration: float, scale: float, shortest, oversample: int = 8,
                 search: float = 3.0) -> tuple[float, float]:
    """The restricted log-likelihood of the windows ``looks`` (:func:`.heights._looks`) with the step's
    shape through ``chain``, and their reduced chi-square.

    Parameters
    ----------
    looks : list
        The joints' windows.
    chain : Chain
    n_side : int
        Samples each side of a window's centre.
    dt : float, [s]
    speed : float, [m/s]
    length : float, [m]
        The joints' transition length.
    noise_gap, noise_acceleration : float, [m], [m/s^2]
    scale : float
        The rail level.
    shortest : float or None, [m]
        The rail's shortest wavelength.
    oversample : int
    search : float
        Candidate starts within this many samples of the given one.

    Returns
    -------
    loglik : float
    chi2 : float
    """
    return _Rail(looks, n_side, dt, speed, noise_gap, noise_acceleration, scale, shortest).loglik(
        _shapes(n_side, dt, float(speed), float(length), True, int(oversample), float(search), chain), search)


class _Rail:
    """The joints' windows at one rail level, whitened once: each chain's step shapes are then
    fitted with two triangular solves (the window's covariance does not depend on the chain)."""

    def __init__(self, looks, n_side: int, dt: float, speed: float, noise_gap: float, noise_acceleration: float,
                 scale: float, shortest, Y: np.ndarray | None = None, whitened: Whitened | None = None) -> None:
        self.looks, self.n = looks, 2 * n_side + 1
        self.Y = Y                     # the looks' stack (heights._stack), shared by every rail level
        self.sig = (noise_gap, noise_acceleration)
        self.C_rail = scale * _unit_covariance(n_side, float(speed * dt), shortest)
        self.key = (n_side, float(speed * dt), scale, shortest, noise_gap, noise_acceleration)
        self.whitened = whitened
        self.white = self.Yw = None

    def loglik(self, shapes, search: float) -> tuple[float, float]:
        """The restricted log-likelihood of the windows with these step shapes, and the reduced chi-square."""
        if self.white is None:
            Y = _stack(self.looks) if self.Y is None else self.Y
            whitened = self.whitened if self.whitened is not None else Whitened()
            self.white, self.Yw = whitened.get(self.key, Y, shapes, *self.sig, self.C_rail)
        out, loglik = _fit(_window(shapes, *self.sig, self.C_rail, self.white), self.looks, search, self.Yw)
        chi2 = float(np.mean(out.resid / (self.n - 4))) if len(out) else 1.0
        return loglik, chi2


def identify_chain(t: np.ndarray, gaps: dict, accelerations: dict, joints, speed: float, lag, *,
                   noise_gap: float, noise_acceleration: float, length: float = 0.02, window: float = 0.6,
                   max_samples: int = 200, corners: int = 15, search: float = 3.0,
                   told: Chain | None = None, whitened: Whitened | None = None) -> ChainFit | None:
    """The acquisition chain of the record (module docstring).

    Parameters
    ----------
    t : ndarray, shape (N,), [s]
    gaps, accelerations : dict corner (1..4) -> ndarray, shape (N,), [m], [m/s^2]
    joints : sequence of (rail, start)
        Each joint's rail and when the front magnet met it [s] (as found).
    speed : float, [m/s]
    lag : float or ndarray, shape (n_joints,), [s]
        When the rear magnet meets a step after the front one (``l_v / v`` at a constant speed), for
        every joint or for each.
    noise_gap, noise_acceleration : float, [m], [m/s^2]
    length : float, [m]
    window : float, [m]
        Half a joint's window, in the track coordinate.
    max_samples : int
    corners : int
        Grid points of the corner.
    search : float, [samples]
        How far the step's start may move from the one found.
    told : Chain, optional
        A chain told: its log-likelihood too (``loglik_told``).
    whitened : Whitened, optional
        The looks' whitening at each rail level, shared with the heights' fit of the same looks
        (:func:`~.heights.kinematic_heights`).

    Returns
    -------
    ChainFit or None
        None: no joint window to fit.
    """
    dt = float(t[1] - t[0])
    rate = 1.0 / dt
    n_side = int(min(max_samples, max(8, round(window / (speed * dt)))))
    looks = _looks(t, gaps, accelerations, joints, lag, n_side)
    if not looks:
        return None
    grid = np.geomspace(0.1 * rate, 0.7 * rate, corners)
    cands: list[Chain] = [LinearPhase(), SampleHold()]
    cands += [AnalogLowPass(f, o, float(c)) for f, o in FAMILY_ORDERS for c in grid]
    shapes = {}

    def shape(chain):
        if chain not in shapes:
            shapes[chain] = _shapes(n_side, dt, float(speed), float(length), True, 8, float(search), chain)
        return shapes[chain]

    Y = _stack(looks)

    def rail(scale, shortest):
        return _Rail(looks, n_side, dt, speed, noise_gap, noise_acceleration, scale, shortest, Y, whitened)

    rails, levels = {}, {}                # each chain's best rail level, each level's candidates (a repeat is not refitted)

    def best_rail(chain):
        if chain not in rails:
            fits = [(rail(sc, sh).loglik(shape(chain), search)[0], sc, sh) for sh in RAIL_SHORTEST for sc in RAIL_SCALES]
            rails[chain] = max(fits, key=lambda f: f[0])[1:]
        return rails[chain]

    def compared(scale, shortest):
        if (scale, shortest) not in levels:
            level = rail(scale, shortest)
            levels[scale, shortest] = level, np.array([level.loglik(shape(c), search)[0] for c in cands])
        return levels[scale, shortest]

    scale, shortest = best_rail(LinearPhase())
    for _ in range(2):
        _, L = compared(scale, shortest)
        scale, shortest = best_rail(cands[int(np.argmax(L))])
    level, L = compared(scale, shortest)
    best = int(np.argmax(L))
    chain, loglik = cands[best], float(L[best])
    L_lin = float(L[0])
    corner_std = delay_std = None
    if isinstance(chain, AnalogLowPass):
        # the corner refined on a parabola in log(corner) through the best point and its neighbours
        k = (best - 2) % corners
        Lf = L[2:][[(chain.family, chain.order) == (c.family, c.order) for c in cands[2:]]]
        x = np.log(grid)
        if 0 < k < corners - 1:
            a, b, _ = np.polyfit(x[k - 1:k + 2], Lf[k - 1:k + 2], 2)
            if a < 0:
                x0 = float(np.clip(-b / (2 * a), x[k - 1], x[k + 1]))
                refined = AnalogLowPass(chain.family, chain.order, math.exp(x0))
                L0, chi2 = level.loglik(shape(refined), search)
                if L0 >= loglik:
                    chain, loglik = refined, L0
                sd = math.sqrt(-1.0 / (2 * a)) * math.sqrt(max(1.0, chi2))
                corner_std = chain.corner * sd
                delay_std = chain.delay * sd
        if loglik - L_lin < MARGIN:
            chain, loglik, corner_std, delay_std = cands[0], L_lin, None, None
    elif not isinstance(chain, LinearPhase) and loglik - L_lin < MARGIN:
        chain, loglik = cands[0], L_lin
    _, chi2 = level.loglik(shape(chain), search)
    L_told = None if told is None else level.loglik(shape(told), search)[0]
    return ChainFit(chain, loglik, L_lin, corner_std, delay_std, len(looks), chi2, L_told)
