"""The joints of the full-band smoother: steps found in the innovations, their heights as states.

A joint is a step of the rail (eq. 19) that the smooth rail process of :mod:`.model`
cannot follow. Its effect on the record is the closed loop's response ``T`` to a unit step
(:func:`maglevsim.monitoring.templates.step_response`, passed through the logger's anti-aliasing
filter when there is one), and its effect on the innovations of the steady-state predictor
(:mod:`.kalman`) is that response passed through the same predictor, ``phi = Innov(T)``: the
predictor is linear and time-invariant, so ``e = e_0 + sum_j H_j phi(t - tau_j)`` with ``e_0`` white
of covariance ``S`` under the model. The heights, states that never change, are then the
generalized least-squares fit of ``sum_j H_j phi_j`` to ``e`` (weights ``S^-1``): the same estimate
as a Kalman filter with the heights appended to its state (the "regression effects" form), at the
price of one short template per joint.

1. **Detection.** For each rail, the matched filter ``c(n) = sum_k phi_k^T S^-1 e_(n + k)``,
   ``Hhat = c / a`` with ``a = sum_k phi_k^T S^-1 phi_k`` and deviation ``1 / sqrt(a)``; local
   maxima of ``|Hhat| sqrt(a)`` above ``threshold``, at least ``min_separation`` apart.
2. **Fit.** All heights at once from the (sparse: only neighbours overlap) normal equations; each
   joint's time refined on a grid of ``oversample`` phases per sample (the template at each
   phase, the others held), then the heights solved again. The deviations (the diagonal of the
   normal matrix's inverse) are scaled by the reduced chi-square of the innovations left, where it
   exceeds 1 (the model's misfit); steps not significant against them are dropped.
   Detection runs again on the innovations less the fitted steps (``passes``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal
import scipy.sparse
import scipy.sparse.linalg

from ..._jit import njit
from ...geometry import RAIL_CORNERS
from ...logger import fir_design
from .kalman import SteadyGains, innovation_chi2, predict
from ..templates import step_response

__all__ = ["InnovationTemplates", "innovation_templates", "fit_joints", "joints_in_record"]


@dataclass(frozen=True, eq=False)
class InnovationTemplates:
    """Step responses on the record's channels and in the predictor's innovations.

    Parameters
    ----------
    record : dict rail -> ndarray, shape (n_phase, L, n_y)
        The channels' response to a unit step at ``k = pre`` plus ``phase / n_phase`` of a sample.
    innov : dict rail -> ndarray, shape (n_phase, L, n_y)
        The same in the innovations.
    weighted : dict rail -> ndarray, shape (n_phase, L, n_y)
        ``innov S^-1``: detection and timing.
    fit_weighted : dict rail -> ndarray, shape (n_phase, L, n_y)
        The same, zero outside the samples the heights are fitted on (``early``).
    pre : int
        Samples before the step in each template.
    s_inv : ndarray, shape (n_y, n_y)
        The inverse innovation covariance.
    """

    record: dict
    innov: dict
    weighted: dict
    pre: int
    s_inv: np.ndarray
    fit_weighted: dict | None = None

    def __post_init__(self) -> None:
        if self.fit_weighted is None:
            object.__setattr__(self, "fit_weighted", self.weighted)

    @property
    def length(self) -> int:
        """Samples in a template in the record."""
        return next(iter(self.record.values())).shape[1]

    @property
    def fit_length(self) -> int:
        """Samples of a template in the innovations (the fit's window)."""
        return next(iter(self.innov.values())).shape[1]


def _antialias(values: np.ndarray, dtf: float, dt: float) -> np.ndarray:
    """The logger's FIR (:func:`maglevsim.logger.fir_design`), zero-phase, on the fine grid."""
    taps, _, _ = fir_design(1.0 / dtf, 1.0 / dt)
    half = taps.size // 2
    padded = np.concatenate([np.repeat(values[:1], half, 0), values, np.repeat(values[-1:], half, 0)])
    return scipy.signal.fftconvolve(padded, taps[:, None], mode="valid", axes=0)


def through_chain(values: np.ndarray, dtf: float, dt: float, chain=None, anti_aliasing: bool = True) -> np.ndarray:
    """A template on the fine grid ``dtf`` as the record at ``dt`` holds it: through the acquisition
    ``chain`` (:mod:`maglevsim.acquisition`; a linear-phase one as the record's delay compensated:
    an uncompensated delay is taken out of the record's start, :mod:`.estimator`), or, with no
    chain, the logger's FIR where ``anti_aliasing``.

    Parameters
    ----------
    values : ndarray, shape (n, m)
        Starting at rest (its first sample held before).
    dtf, dt : float, [s]
        The fine grid's step and the record's.
    chain : maglevsim.acquisition.Chain, optional
    anti_aliasing : bool
        With no chain: the logger's FIR (True) or point samples.

    Returns
    -------
    ndarray, shape (n, m)
    """
    if chain is None:
        return _antialias(values, dtf, dt) if anti_aliasing else values
    if chain.kind == "linear-phase":
        return _antialias(values, dtf, dt)
    if chain.kind == "hold":
        return values
    return chain.filtered(values, 1.0 / dtf, 1.0 / dt)


def innovation_templates(params, gains: SteadyGains, H: np.ndarray, channels, speed: float, dt: float, *,
                         oversample: int = 16, pre: float = 0.03, post: float = 0.3, length: float = 0.02,
                         anti_aliasing: bool = True, full_channels=None, fit_post: float = 0.06,
                         early: float | None = None, lag: float | None = None, chain=None) -> InnovationTemplates:
    """The step templates of both rails, at ``oversample`` phases of a sample.

    Parameters
    ----------
    params : Parameters
        The vehicle of the templates.
    gains : SteadyGains
        The predictor.
    H : ndarray, shape (n_y, n)
        Its channels.
    channels : tuple of str
    speed : float, [m/s]
    dt : float, [s]
    oversample : int
        Phases per sample.
    pre, post : float, [s]
        Window around the front magnet meeting the step.
    length : float, [m]
        Transition length (eq. 19).
    anti_aliasing : bool
        Pass the template through the logger's FIR (the record is from an anti-aliased logger).
    full_channels : tuple of str, optional
        The record's channels (``channels`` a subset): the templates in the record hold these.
    fit_post : float, [s]
        The fit's window after the front magnet meets the step: the early response, where the
        record is the step seen by the gaps and the model's errors (the body's slower response
        of a vehicle other than the one told) have not grown; a longer window lets a spurious
        small step before a joint take up that error.
    early : float, [s], optional
        Fit only the first ``early`` seconds after each magnet of the rail meets the step (from two
        samples before): there the gaps read the step, whatever the vehicle; after it the loop's
        response (nonlinear for a large joint on a real magnet) grows. None: the whole window.
    lag : float, [s]
        When the rear magnet meets the step after the front one (``l_v / v``; needed with ``early``).
    chain : maglevsim.acquisition.Chain, optional
        The record's acquisition chain: the templates pass it (:func:`through_chain`); None: the
        logger's FIR where ``anti_aliasing``.

    Returns
    -------
    InnovationTemplates
    """
    n_pre = int(np.ceil(pre / dt))
    L = n_pre + int(np.ceil(post / dt)) + 1
    rec, inn, wt, fwt = {}, {}, {}, {}
    Sinv = np.linalg.inv(gains.S)
    full = tuple(full_channels or channels)
    sub = [full.index(c) for c in channels]
    for rail in RAIL_CORNERS:
        s_fine, v_fine = step_response(params, rail, speed, dt, full, oversample=oversample,
                                       pre=(n_pre + 2) * dt, post=post + 2 * dt, length=length)
        fine = dict(s=s_fine, v=through_chain(v_fine, dt / oversample, dt, chain, anti_aliasing))
        # every phase's samples at once: s[ph, k] = (k - n_pre) dt - ph dt / oversample
        s = (np.arange(L) - n_pre)[None, :] * dt - (np.arange(oversample) * dt / oversample)[:, None]
        out = np.stack([np.interp(s, fine["s"], fine["v"][:, j], left=0.0) for j in range(len(full))], axis=-1)
        rec[rail] = out
        n_fit = min(L, n_pre + int(np.ceil(fit_post / dt)) + 1)
        # the predictor is causal: its first n_fit innovations read the first n_fit samples only
        inn[rail] = np.stack([predict(gains, H, out[ph, :n_fit][:, sub], [0])[0] for ph in range(oversample)])
        wt[rail] = inn[rail] @ Sinv
        fwt[rail] = wt[rail]
        if early is not None:
            k = np.arange(n_fit)
            keep = np.zeros(n_fit, dtype=bool)
            for start in (n_pre, n_pre + (lag or 0.0) / dt):
                keep |= (k >= start - 2) & (k <= start + early / dt)
            fwt[rail] = wt[rail] * keep[None, :, None]
    return InnovationTemplates(rec, inn, wt, n_pre, Sinv, fwt)


def _matched(e: np.ndarray, templates: dict) -> dict:
    """For each ``name -> (w, a)`` of ``templates`` (``w`` shape (L, n_y)), ``c(n) / a`` with the
    template starting at sample ``n``, ``c(n) = sum_k sum_j e[n + k, j] w[k, j]``: shape (N,).

    Each channel's correlation by overlap-add (``scipy.signal.oaconvolve`` with the template
    reversed: blocks of a few template lengths, not one transform of the whole record), equal to
    one transform of the whole to rounding."""
    N = e.shape[0]
    out = {}
    for name, (w, a) in templates.items():
        L = w.shape[0]
        c = np.zeros(N)
        for j in range(e.shape[1]):           # a column at a time (scipy reads it into its own blocks)
            c += scipy.signal.oaconvolve(e[:, j], w[::-1, j], mode="full")[L - 1:L - 1 + N]
        out[name] = c / a
    return out


def _peaks(z: np.ndarray, threshold: float, sep: int) -> np.ndarray:
    idx, _ = scipy.signal.find_peaks(np.abs(z), height=threshold, distance=max(1, sep))
    return idx


def _stacked(templates: dict) -> np.ndarray:
    """A dict rail -> (n_phase, L, n_y) of templates as one array, shape (n_rails, n_phase, L, n_y)."""
    return np.ascontiguousarray(np.stack(list(templates.values())), dtype=float)


def _where(joints, rails) -> np.ndarray:
    """The joints (list of (rail, start, phase)) as rows ``(rail's index in rails, start, phase)``."""
    rails = list(rails)
    return np.array([(rails.index(r), n, ph) for r, n, ph in joints], dtype=np.int64).reshape(-1, 3)


def _normal(joints, tpl: InnovationTemplates, e: np.ndarray, weighted: dict | None = None):
    """Sparse normal equations ``A H = b`` of the joints (list of (rail, start, phase)).

    ``b_i = sum w_i e``, ``A_ij = sum w_i f_j`` with ``w`` the ``weighted`` templates (default
    ``tpl.weighted``; ``tpl.fit_weighted`` fits on the early samples only, where ``A`` is not
    symmetric) and ``f`` those in the innovations: the sums of every pair of joints whose templates
    overlap, in one compiled loop over the joints by start (:func:`_normal_sums`)."""
    weighted = tpl.weighted if weighted is None else weighted
    symmetric = weighted is tpl.weighted
    where = _where(joints, tpl.innov)
    order = np.array(sorted(range(len(joints)), key=lambda j: joints[j][1]), dtype=np.int64)
    W, F = _stacked(weighted), _stacked(tpl.innov)
    e = np.ascontiguousarray(e, dtype=float)
    count = _normal_sums(where, order, W, F, e, symmetric, np.empty(0, np.int64), np.empty(0, np.int64),
                         np.empty(0), np.empty(len(joints)))
    rows, cols, vals, b = np.empty(count, np.int64), np.empty(count, np.int64), np.empty(count), np.zeros(len(joints))
    _normal_sums(where, order, W, F, e, symmetric, rows, cols, vals, b)
    A = scipy.sparse.csc_matrix((vals, (rows, cols)), shape=(len(joints), len(joints)))
    return A, b


@njit(cache=True)
def _normal_sums(where, order, W, F, e, symmetric, rows, cols, vals, b):
    """:func:`_normal`'s entries: with ``rows`` of size 0, only their count; else ``A``'s entries
    into ``rows``, ``cols``, ``vals`` and the right-hand side into ``b``. Each joint ``i`` (by start,
    ``order``) against itself and every later one whose template overlaps it: ``sum w_i f_j`` over
    the overlap, and ``sum w_j f_i`` the other way (the same where ``symmetric``)."""
    L = F.shape[2]
    N, ny = e.shape
    fill = rows.size > 0
    count = 0
    for a in range(order.size):
        i = order[a]
        ri, ni, pi = where[i, 0], where[i, 1], where[i, 2]
        lo, hi = max(ni, 0), min(ni + L, N)
        if fill:
            acc = 0.0
            for k in range(lo, hi):
                for c in range(ny):
                    acc += W[ri, pi, k - ni, c] * e[k, c]
            b[i] = acc
        for a2 in range(a, order.size):
            j = order[a2]
            rj, nj, pj = where[j, 0], where[j, 1], where[j, 2]
            if nj - ni >= L:
                break
            if fill:
                lo2, hi2 = max(nj, lo), min(min(ni + L, nj + L), N)
                v = 0.0
                for k in range(lo2, hi2):
                    for c in range(ny):
                        v += W[ri, pi, k - ni, c] * F[rj, pj, k - nj, c]
                rows[count], cols[count], vals[count] = i, j, v
                if j != i:
                    if not symmetric:
                        v = 0.0
                        for k in range(lo2, hi2):
                            for c in range(ny):
                                v += W[rj, pj, k - nj, c] * F[ri, pi, k - ni, c]
                    rows[count + 1], cols[count + 1], vals[count + 1] = j, i, v
            count += 1 if j == i else 2
    return count


def _explained(joints, heights, tpl: InnovationTemplates, N: int, which: str,
               out: np.ndarray | None = None) -> np.ndarray:
    """``sum_j H_j T_j`` in the record (``which="record"``) or the innovations; into ``out`` (shape
    (N, n_y), overwritten) where given: a fit that makes it again and again reuses one array."""
    src = tpl.record if which == "record" else tpl.innov
    stack = _stacked(src)                                    # (rails, phases, L, n_y)
    if out is None:
        out = np.zeros((N, stack.shape[3]))
    else:
        out.fill(0.0)
    if joints:
        _add_steps(out, stack, _where(joints, src), np.asarray(heights, dtype=float))
    return out


@njit(cache=True)
def _add_steps(out, stack, where, heights):
    """``out[n + k] += h stack[rail, phase, k]`` for each joint's ``(rail, n, phase)`` of ``where`` and
    height ``h``, joint after joint (within the record): the numbers of ``out[lo:hi] += h * T[lo - n:hi
    - n]`` one joint at a time."""
    N, ny = out.shape
    L = stack.shape[2]
    for j in range(where.shape[0]):
        r, n, ph = where[j, 0], where[j, 1], where[j, 2]
        h = heights[j]
        T = stack[r, ph]
        for k in range(max(n, 0), min(n + L, N)):
            o = out[k]
            t = T[k - n]
            for c in range(ny):
                o[c] += h * t[c]


def joints_in_record(joints, heights, tpl: InnovationTemplates, N: int) -> np.ndarray:
    """The joints' responses in the record's channels, ``sum_j H_j T_j``.

    Parameters
    ----------
    joints : list of (rail, start, phase)
        As :func:`fit_joints` returns them.
    heights : ndarray, shape (n_joints,), [m]
    tpl : InnovationTemplates
    N : int
        Samples of the record.

    Returns
    -------
    ndarray, shape (N, n_y)
    """
    return _explained(joints, heights, tpl, N, "record")


@njit(cache=True)
def _refined(e, explained, W, F, where, heights):
    """Each joint's start and phase refined (:func:`fit_joints`, 2): on the innovations less the
    other joints' fitted steps (``explained`` less its own), the template of every phase starting a
    sample before, at and after its start, by the matched filter's criterion ``c^2 / a`` (``c = sum
    w e``, ``a = sum w f``); the first best kept, the joint's own where none is better. ``W``, ``F``:
    the weighted templates and those in the innovations with the phase last, shape (n_rails, L, n_y,
    n_phase) (every phase's sums at once); ``where``: rows (rail, start, phase); returns the same,
    refined."""
    N, ny = e.shape
    L, n_phase = F.shape[1], F.shape[3]
    out = where.copy()
    cc, aa = np.empty(n_phase), np.empty(n_phase)
    for j in range(where.shape[0]):
        r, n, ph = where[j, 0], where[j, 1], where[j, 2]
        h = heights[j]
        lo, hi = max(n - 1, 0), min(n + 1 + L, N)
        local = e[lo:hi] - explained[lo:hi]
        for k in range(max(n, 0), min(n + L, N)):
            for c in range(ny):
                local[k - lo, c] += h * F[r, k - n, c, ph]
        best = -np.inf
        for dn in range(-1, 2):
            m = n + dn
            s0, s1 = max(m, lo), min(m + L, hi)
            if s1 <= s0:
                continue
            cc[:] = 0.0
            aa[:] = 0.0
            for k in range(s0, s1):
                for c in range(ny):
                    x = local[k - lo, c]
                    w, f = W[r, k - m, c], F[r, k - m, c]
                    for p in range(n_phase):
                        cc[p] += w[p] * x
                        aa[p] += w[p] * f[p]
            for p in range(n_phase):
                if aa[p] > 0 and cc[p] * cc[p] / aa[p] > best:
                    best = cc[p] * cc[p] / aa[p]
                    out[j, 1], out[j, 2] = m, p
    return out


def _inverse_diagonal(A, block: int = 256) -> np.ndarray:
    """The diagonal of ``A^-1`` for a sparse symmetric ``A`` (blocks of unit columns)."""
    n = A.shape[0]
    lu = scipy.sparse.linalg.splu(scipy.sparse.csc_matrix(A))
    out = np.empty(n)
    for lo in range(0, n, block):
        hi = min(lo + block, n)
        E = np.zeros((n, hi - lo))
        E[np.arange(lo, hi), np.arange(hi - lo)] = 1.0
        out[lo:hi] = lu.solve(E)[np.arange(lo, hi), np.arange(hi - lo)]
    return out


def _solve(A, b) -> np.ndarray:
    return np.atleast_1d(scipy.sparse.linalg.splu(scipy.sparse.csc_matrix(A)).solve(b))


def fit_joints(e: np.ndarray, tpl: InnovationTemplates, *, threshold: float = 8.0, min_separation: int = 1,
               passes: int = 3, min_height: float = 1e-6,
               record_response: bool = True) -> tuple[list, np.ndarray, np.ndarray, np.ndarray | None]:
    """Detect and fit the joints in the innovations (module docstring).

    Parameters
    ----------
    e : ndarray, shape (N, n_y)
        Innovations of the predictor on the record.
    tpl : InnovationTemplates
    threshold : float
        Detection and significance threshold, in standard deviations.
    min_separation : int
        Fewest samples between two joints of one rail.
    passes : int
        Rounds of detection on the innovations less the fitted steps.
    min_height : float, [m]
        Smaller fitted steps are dropped.
    record_response : bool
        Return the joints' response in the record's channels (``explained``); False: None, for a
        caller that fits the heights again and makes it from those (:func:`joints_in_record`).

    Returns
    -------
    joints : list of (rail, start, phase)
        ``start``: the template's first sample; the front magnet meets the step ``tpl.pre +
        phase / n_phase`` samples later.
    heights, stds : ndarray, shape (n_joints,), [m]
    explained : ndarray, shape (N, n_y), or None
        ``sum_j H_j T_j`` in the record's channels (None without ``record_response``).
    """
    N = e.shape[0]
    rails = list(tpl.innov)
    scratch = np.empty(e.shape)            # the steps in the innovations, made again after every fit
    # the templates with the phase last, for the refinement (:func:`_refined`)
    phase_last = [np.ascontiguousarray(_stacked(d).transpose(0, 2, 3, 1)) for d in (tpl.weighted, tpl.innov)]
    a0 = {r: float(np.sum(tpl.weighted[r][0] * tpl.innov[r][0])) for r in tpl.record}
    joints: list = []
    heights = np.zeros(0)
    stds = np.zeros(0)
    for _ in range(passes):
        resid = _explained(joints, heights, tpl, N, "innov", scratch)
        np.subtract(e, resid, out=resid)              # e less the steps, in the steps' array
        new = []
        matched = _matched(resid, {rail: (tpl.weighted[rail][0], a0[rail]) for rail in tpl.record})
        for rail in tpl.record:
            z = matched[rail] * np.sqrt(a0[rail])
            peaks = _peaks(z, threshold, min_separation)
            # a peak within min_separation of a joint of its rail found before is that joint: the
            # nearest such joint is one of the two the peak sorts between
            have = np.sort(np.array([m for r, m, _ in joints if r == rail], dtype=np.int64))
            taken = np.zeros(peaks.size, dtype=bool)
            if have.size:
                k = np.searchsorted(have, peaks)
                taken = ((np.abs(have[np.minimum(k, have.size - 1)] - peaks) < min_separation)
                         | (np.abs(have[np.maximum(k - 1, 0)] - peaks) < min_separation))
            new += [(rail, int(n), 0) for n in peaks[~taken]]
        if not new:
            break
        joints = joints + new
        for sweep in range(3):
            A, b = _normal(joints, tpl, e)
            heights = _solve(A, b)
            if sweep == 2:
                break
            explained = _explained(joints, heights, tpl, N, "innov", scratch)
            moved = _refined(np.ascontiguousarray(e, dtype=float), explained, phase_last[0], phase_last[1],
                             _where(joints, rails), np.asarray(heights, dtype=float))
            joints = [(rails[r], int(n), int(ph)) for r, n, ph in moved]
        A, b = _normal(joints, tpl, e, tpl.fit_weighted)
        heights = _solve(A, b)
        stds = np.sqrt(np.maximum(_inverse_diagonal(A), 0.0))
        # the model's misfit: the innovations left are wider than S says (a vehicle other than the
        # one told, the nonlinear magnet): deviations scaled by their reduced chi-square where above 1
        resid = _explained(joints, heights, tpl, N, "innov", scratch)
        np.subtract(e, resid, out=resid)
        chi2 = innovation_chi2(resid, tpl.s_inv)
        stds = stds * np.sqrt(max(1.0, chi2))
        keep = (np.abs(heights) > threshold * stds) & (np.abs(heights) >= min_height)
        joints = [j for j, k in zip(joints, keep) if k]
        heights, stds = heights[keep], stds[keep]
        if joints:
            A, b = _normal(joints, tpl, e, tpl.fit_weighted)
            heights = _solve(A, b)
    explained = _explained(joints, heights, tpl, N, "record") if record_response else None
    return joints, heights, stds, explained
