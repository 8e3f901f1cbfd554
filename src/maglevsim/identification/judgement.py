"""What an identification can claim: identifiability screening, covariance, intervals, warnings.

Uncertainty. With ``J`` the weighted Jacobian at the solution, ``n`` residuals, ``p`` free
quantities, ``c`` channels (offsets), ``dof = n - p - c`` and ``S`` the diagonal of each
residual's channel variance ``(n / dof) mean(r_k^2)`` (about 1 where the weights are right)::

    cov(u) = (J^T J)^-1 J^T S J (J^T J)^-1,   std(x) = |dx/du| std(u),   ci95 = x +- t_0.975(dof) std(x)

(Student's t; a linearized, symmetric interval). It assumes independent errors: the lag-1
autocorrelation of each channel's residual is reported, and a note is added when it is large
(then the intervals are too narrow).

Identifiability. Before fitting, the scaled Jacobian at the start is screened: a quantity whose
column is negligible (it does not change the recorded channels) or that is collinear with others
(the column-normalized Jacobian has a condition number above :data:`COND_LIMIT`: only a
combination is determined, as for two parameters that appear only as a product) is held at its
initial value, reported with ``identifiable = false`` and no interval, and an
:class:`IdentifiabilityWarning` is issued instead of returning a number that means nothing.
After the fit, a quantity whose 95 % interval is wider than half its magnitude, or that ends on
a bound, draws the same warning.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from .quantities import FreeQuantity
from .results import QuantityEstimate

__all__ = ["IdentifiabilityWarning", "COND_LIMIT", "EFFECT_LIMIT", "SCREEN_STEP", "screen", "condition",
           "sandwich_covariance", "judge"]

#: Condition number of the column-normalized Jacobian above which free quantities are collinear.
COND_LIMIT = 1e5
#: Change of the weighted channels, relative to their own variation, per unit change of ``u``
#: (an e-fold change of a parameter) below which a quantity has no effect on the record. The
#: screening's forward differences (step :data:`SCREEN_STEP`) put the simulation's own rounding
#: (about 1e-11 of a signal) at about 1e-9 of it.
EFFECT_LIMIT = 1e-6
#: Step in ``u`` of the screening Jacobian.
SCREEN_STEP = 1e-2


class IdentifiabilityWarning(UserWarning):
    """A free quantity cannot be determined from the recorded channels (or only poorly)."""


def condition(J: np.ndarray) -> float:
    """Condition number of the column-normalized matrix (inf if singular).

    Parameters
    ----------
    J : ndarray, shape (n, p)
        A Jacobian.

    Returns
    -------
    float
    """
    s = np.linalg.svd(J / np.maximum(np.linalg.norm(J, axis=0), 1e-300), compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else math.inf


def screen(J0: np.ndarray, signal: float, qs: Sequence[FreeQuantity], shown: str,
           warn: Callable[[str], None]) -> dict[int, str]:
    """Quantities that cannot be determined: no effect, or collinear with others (module docstring).

    Parameters
    ----------
    J0 : ndarray, shape (n, p)
        Weighted Jacobian in ``u`` at the start (step :data:`SCREEN_STEP`).
    signal : float
        Norm of the weighted, centred record: a quantity's effect is the norm of its column of
        ``J0`` relative to it.
    qs : sequence of FreeQuantity, length p
        The free quantities.
    shown : str
        The channels, for messages.
    warn : callable (str) -> None
        Called with each warning's text.

    Returns
    -------
    dict int -> str
        Index of each quantity held at its initial value -> ``"no effect"`` or ``"collinear"``.
    """
    status: dict[int, str] = {}
    effect = np.linalg.norm(J0, axis=0) / signal
    for i, q in enumerate(qs):
        if not effect[i] > EFFECT_LIMIT:
            status[i] = "no effect"
            warn(f"{q.name} is not identifiable: it has no effect on the recorded channels ({shown}); held at its "
                 f"initial value {q.show(q.initial)}")
    keep = [i for i in range(len(qs)) if i not in status]
    while len(keep) > 1:
        Jn = J0[:, keep] / np.linalg.norm(J0[:, keep], axis=0)
        _, s, Vt = np.linalg.svd(Jn, full_matrices=False)
        cond = s[0] / s[-1] if s[-1] > 0 else math.inf
        if cond <= COND_LIMIT:
            break
        v = np.abs(Vt[-1])
        worst = int(np.flatnonzero(v >= v.max() * (1 - 1e-6))[-1])     # ties: keep the first named
        drop = keep[worst]
        partners = [qs[keep[j]].name for j in range(len(keep)) if j != worst and v[j] > 0.1]
        status[drop] = "collinear"
        q = qs[drop]
        warn(f"{q.name} is not identifiable together with {', '.join(partners) or 'the others'}: their effects on "
             f"{shown} are collinear (condition number {cond:.2g} of the scaled Jacobian), so only a combination is "
             f"determined; {q.name} held at its initial value {q.show(q.initial)}")
        keep.remove(drop)
    return status


def sandwich_covariance(J: np.ndarray, channel: np.ndarray, var: np.ndarray) -> np.ndarray:
    """``(J^T J)^-1 J^T S J (J^T J)^-1`` with ``S`` each residual's channel variance.

    Parameters
    ----------
    J : ndarray, shape (n, p)
        Weighted Jacobian in ``u`` at the solution.
    channel : ndarray of int, shape (n,)
        The channel of each residual.
    var : ndarray, shape (C,)
        Each channel's residual variance in units of its weight (about 1 where the weights are right).

    Returns
    -------
    ndarray, shape (p, p)
        Covariance of ``u``; all infinite where ``J`` is singular (no interval).
    """
    _, s, Vt = np.linalg.svd(J, full_matrices=False)
    if not s[-1] > 1e-14 * s[0]:
        return np.full((J.shape[1], J.shape[1]), np.inf)
    A = (Vt.T / s ** 2) @ Vt                                              # (J^T J)^-1
    return A @ (J.T * var[channel]) @ J @ A


def judge(qs: Sequence[FreeQuantity], status: dict[int, str], keep: Sequence[int], x_hat: np.ndarray,
          u_fit: np.ndarray, std: dict[int, float], bounds_u: tuple[np.ndarray, np.ndarray], tq: float,
          names: Sequence[str], warn: Callable[[str], None]) -> list[QuantityEstimate]:
    """The estimates with their intervals, and what can be said of each (module docstring).

    Parameters
    ----------
    qs : sequence of FreeQuantity, length p
        The free quantities.
    status : dict int -> str
        Those held at their initial values (:func:`screen`).
    keep : sequence of int, length q
        Those fitted, in the order of ``u_fit``.
    x_hat : ndarray, shape (p,), [SI units of the quantities]
        The estimates.
    u_fit : ndarray, shape (q,)
        The scaled estimates of those fitted.
    std : dict int -> float, [SI units of the quantities]
        Standard error of each fitted quantity.
    bounds_u : (ndarray, ndarray), each shape (q,)
        Lower and upper bounds of ``u`` of those fitted.
    tq : float
        Student's t quantile of the 95 % interval.
    names : sequence of str
        The channels fitted, for messages.
    warn : callable (str) -> None
        Called with each warning's text.

    Returns
    -------
    list of QuantityEstimate, length p
    """
    lo, hi = bounds_u
    estimates = []
    for i, q in enumerate(qs):
        if i in status:
            reason = ("it has no effect on the recorded channels" if status[i] == "no effect"
                      else "only a combination with other free quantities is determined")
            estimates.append(QuantityEstimate(q, q.initial, None, None, False,
                                              f"not identifiable: {reason}; held at its initial value"))
            continue
        a = list(keep).index(i)
        x, sd = float(x_hat[i]), std[i]
        ci = (x - tq * sd, x + tq * sd)
        note, ok = "", True
        u = u_fit[a]
        at_lo = math.isfinite(lo[a]) and u - lo[a] <= 1e-6 * max(1.0, abs(lo[a]))
        at_hi = math.isfinite(hi[a]) and hi[a] - u <= 1e-6 * max(1.0, abs(hi[a]))
        if at_lo or at_hi:
            bound = q.from_u(lo[a] if at_lo else hi[a])
            note, ok = f"ended on its bound {q.show(bound)}: the interval is not meaningful", False
            warn(f"{q.name} ended on its bound {q.show(bound)}; the data ask for more: widen its bounds")
        elif not tq * sd <= 0.5 * (abs(x) if q.log else q.scale):
            note, ok = "poorly determined: the 95 % interval is wider than half its magnitude", False
            warn(f"{q.name} is poorly determined from {', '.join(names)}: {q.show(x)} with a 95 % interval of "
                 f"[{q.show(ci[0])}, {q.show(ci[1])}]")
        estimates.append(QuantityEstimate(q, x, sd, ci, ok, note))
    return estimates
