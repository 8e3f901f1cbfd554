"""Model-based joint estimation: a matched filter built from the closed loop, then a
least-squares fit of every step with the exact template.

1. **Templates.** For each rail, the closed loop's response on every channel given to a unit
   joint step (front corner, then rear corner ``l_v / v`` later: the same rail seen twice),
   simulated on a grid ``oversample`` times finer than the record (:mod:`.templates`).
2. **Detection.** First differences remove offsets, accelerometer bias and slow drift. On them,
   each channel is correlated with its differenced template and weighted by its inverse noise
   variance (estimated from the record, robustly); a 2 x 2 solve at every sample separates the
   left and right rails. Local maxima of the height-to-deviation ratio above ``threshold``,
   at least ``min_separation`` apart, are candidates. Detection is repeated (``passes``) on the
   record less the fitted steps: a small step next to a large one on the other rail can hide
   behind the large one's echo (its rear corner seen through the body) until that is removed.
   All this runs with white noise assumed; then, when what it leaves is coloured above the
   window's own frequency (rail roughness passing through the suspension; slower colour, such as
   accelerometer drift, the fit's offset and slope take up), every channel is whitened by an
   autoregressive filter (order ``ar_order``, Yule-Walker) fitted to that residual, and the
   detection and fit run again on the filtered record and templates.
3. **Fit.** For each candidate, on the window ``[-pre, post]`` around it, the channels are fitted
   by ``H T(t - tau) + a + b t`` (one offset and slope per channel: bias, drift and long
   waves), by weighted least squares with ``tau`` found to machine tolerance (variable
   projection, bounded Brent search). Overlapping responses of neighbouring steps are subtracted
   before each fit, in ``sweeps`` passes. Steps whose fitted height is not significant are
   dropped. The height's deviation comes from the fit's covariance, scaled by the residual's
   reduced chi-square where it exceeds 1.
4. **Profile.** The detected steps, plus the irregularity shorter than ``v / f_short``
   (default 150 Hz, above the suspension's modes, where the body cannot follow and the gap
   sensor reads the rail directly), from the front corners' gap residual.
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.linalg
import scipy.ndimage
import scipy.optimize
import scipy.signal

from ..errors import RecordError
from ..inputs import cosine_step
from ..parameters import Parameters
from ..records import CHANNELS, RAIL_CORNERS, Record
from .estimate import Estimate, StepEstimate, onboard, robust_std
from .templates import step_template

__all__ = ["estimate_model"]


def _usable(record: Record) -> tuple[tuple[str, ...], list[str], list[str]]:
    """Channels used, rails estimable, notes on what is missing."""
    chans = tuple(c for c in CHANNELS if c in record.channels)
    notes, rails = [], []
    for rail, corners in RAIL_CORNERS.items():
        own = [c for c in chans if int(c[1]) in corners]
        if own:
            rails.append(rail)
        else:
            notes.append(f"{rail} rail: no channel on corners {corners[0]}, {corners[1]}: its steps are not estimated")
    missing = [p for p, what in (("g", "gap"), ("i", "current"), ("a", "acceleration"))
               if not any(c[0] == p for c in chans)]
    for p in missing:
        notes.append(f"no {dict(g='gap', i='current', a='acceleration')[p]} channels: estimated without them")
    return chans, rails, notes


def _local_speed(record: Record, n: int) -> float:
    return float(record.speed[min(max(n, 0), record.t.size - 1)])


def estimate_model(record: Record, params: Parameters | None = None, *, threshold: float = 8.0,
                   min_height: float = 1e-6, min_separation: float = 1.0, oversample: int = 16,
                   pre: float = 0.02, post: float = 0.3, sweeps: int = 2, sensor_offset: float = 0.0,
                   length: float = 0.02, f_short: float = 150.0, passes: int = 4, ar_order: int = 24,
                   whiten_above: float = 1.5) -> Estimate:
    """Estimate joint steps and rail profiles from an onboard record with the closed-loop model.

    Parameters
    ----------
    record : Record
    params : Parameters, optional
        The vehicle's parameters (default Table 1).
    threshold : float
        Detection and significance threshold, in standard deviations of the height.
    min_height : float, [m]
        Steps smaller than this (default 1 um, far below any joint and any noise) are not reported.
    min_separation : float, [m]
        Two steps on one rail closer than this are taken as one (must exceed ``l_v``).
    oversample : int
        Template grid refinement over the record's step.
    pre, post : float, [s]
        Fit window before and after the front magnet meets a step.
    sweeps : int
        Passes of the fit with the neighbours' responses subtracted.
    sensor_offset : float, [m]
        Gap sensors mounted this far ahead of their magnets.
    length : float, [m]
        Transition length of a joint (eq. 19).
    f_short : float, [Hz]
        The profile's irregularity part is kept above this frequency.
    passes : int
        Rounds of detection on the residual.
    ar_order : int
        Order of the whitening filters fitted to a coloured residual.
    whiten_above : float
        Whiten where some channel's residual variance exceeds its innovations' this many times
        (rough rails: hundreds; a white residual: 1).

    Returns
    -------
    Estimate
    """
    started = time.perf_counter()
    onboard(record)
    p = params or Parameters.paper()
    if min_separation <= p.l_v:
        raise RecordError(f"min_separation: expected more than l_v = {p.l_v:g} m, got {min_separation:g} m")
    chans, rails, notes = _usable(record)
    t, dt = record.t, record.dt
    Y = np.column_stack([record.channels[c] for c in chans])             # (N, n_ch)
    sigma_d = np.array([robust_std(np.diff(Y[:, j])) for j in range(len(chans))])
    # a floor of 1e-6 of each channel's peak: the precision of a simulated, noise-free record
    sigma_d = np.maximum(sigma_d, np.maximum(1e-15, 1e-6 * np.abs(Y - Y[0]).max(axis=0)))
    sigma = sigma_d / math.sqrt(2.0)                                    # white noise of the samples
    v_ref = float(np.median(record.speed))
    templates = {rail: step_template(p, rail, v_ref, dt, chans, oversample=oversample, pre=pre, post=post,
                                     sensor_offset=sensor_offset, length=length) for rail in RAIL_CORNERS}
    setup = dict(templates=templates, t=t, Y=Y, dt=dt, pre=pre, post=post, rails=rails, threshold=threshold,
                 sep_m=min_separation, v_max=float(np.max(record.speed)), passes=passes, sweeps=sweeps)
    # first with white noise assumed; then, if the residual is coloured (rail roughness, drift),
    # again with every channel whitened by an autoregressive filter fitted to that residual
    fitter, steps, n_candidates, passes_used = _run(fir=None, sigma=sigma, **setup)
    # colour the fit's offset and slope cannot take up: the residual above 1 / window
    residual = Y - fitter.explained()
    sos = scipy.signal.butter(2, 1.0 / (pre + post), btype="highpass", fs=1.0 / dt, output="sos")
    fir, sigma_w, gain = _whitening(scipy.signal.sosfiltfilt(sos, residual, axis=0), order=ar_order)
    whitened = fir is not None and gain > whiten_above
    if whitened:
        fitter, steps, n2, passes_used = _run(fir=fir, sigma=sigma_w, **setup)
        n_candidates += n2
    x_front = record.x_front()
    joints = []
    for st in steps:
        if abs(st["H"]) < min_height:
            continue
        x = float(np.interp(st["tau"], t, x_front))
        joints.append(StepEstimate(st["rail"], x, float(st["H"]), float(st["sd"]), float(st["tau"])))
    joints.sort(key=lambda j: (j.rail, j.x))
    # -- profile --------------------------------------------------------------------------------
    xg, prof, band, pnotes = _profile(record, joints, Y - fitter.explained(), chans, f_short, length)
    notes += pnotes
    info = {"runtime_s": time.perf_counter() - started, "candidates": n_candidates, "passes_used": passes_used,
            "noise_std": {c: float(s) for c, s in zip(chans, sigma)}, "whitened": bool(whitened),
            "whitening_gain": float(gain)}
    return Estimate("model", tuple(joints), xg, prof, band, tuple(notes), chans, info)


def _fir_apply(fir: np.ndarray | None, M: np.ndarray) -> np.ndarray:
    """Per-channel FIR ``fir`` (n_ch, q + 1) on ``M`` (n + q, n_ch) -> (n, n_ch); None: identity."""
    if fir is None:
        return M
    q = fir.shape[1] - 1
    n = M.shape[0] - q
    out = fir[:, 0] * M[q:]
    for j in range(1, q + 1):
        out += fir[:, j] * M[q - j:q - j + n]
    return out


def _whitening(R: np.ndarray, order: int) -> tuple[np.ndarray | None, np.ndarray | None, float]:
    """AR(order) whitening filters of each channel of the residual ``R`` (Yule-Walker, Levinson).

    Returns the filters (n_ch, order + 1), the innovations' deviations, and the gain: the
    largest ratio over channels of the residual's variance to its innovations' (1 for white).
    """
    R = R - R.mean(axis=0)
    n, n_ch = R.shape
    if n < 8 * order:
        return None, None, 1.0
    fir = np.zeros((n_ch, order + 1))
    sig = np.zeros(n_ch)
    gain = 1.0
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    for j in range(n_ch):
        F = np.fft.rfft(R[:, j], nfft)
        r = np.fft.irfft(np.abs(F) ** 2, nfft)[:order + 1] / n
        if not r[0] > 0:
            return None, None, 1.0
        a = scipy.linalg.solve_toeplitz(r[:-1], r[1:])
        fir[j, 0], fir[j, 1:] = 1.0, -a
        var = r[0] - a @ r[1:]
        if not var > 0:
            return None, None, 1.0
        sig[j] = math.sqrt(var)
        gain = max(gain, r[0] / var)
    return fir, sig, gain


def _run(*, fir, sigma, templates, t, Y, dt, pre, post, rails, threshold, sep_m, v_max, passes, sweeps):
    """Detection and fit (module docstring, steps 2 and 3) with every channel filtered by ``fir``."""
    names = list(RAIL_CORNERS)
    n_pre = int(math.ceil(templates["left"].pre / dt))
    L = n_pre + int(math.floor(post / dt)) + 1
    s_coarse = (np.arange(L) - n_pre) * dt
    scan_fir = np.tile([1.0, -1.0], (Y.shape[1], 1)) if fir is None else fir    # white: differences
    q = scan_fir.shape[1] - 1
    # filtered templates; the template is zero before its window, so the filter starts at rest
    dT = {rail: _fir_apply(scan_fir, np.vstack([np.zeros((q, Y.shape[1])), tp(s_coarse)])) for rail, tp in templates.items()}
    sig_scan = sigma * (math.sqrt(2.0) if fir is None else 1.0)
    w = 1.0 / sig_scan**2
    G = np.array([[np.sum(w * np.sum(dT[a] * dT[c], axis=0)) for c in names] for a in names])
    Ginv = np.linalg.inv(G)
    sd_scan = np.sqrt(np.diag(Ginv))
    sep = max(1, int(round(sep_m / (v_max * dt))))

    def scan(R: np.ndarray) -> list[tuple[str, float, float]]:
        """Candidates (rail, tau, significance) of the matched filter on the residual ``R``."""
        dR = _fir_apply(scan_fir, R)                                      # sample k <-> R[k + q]
        b = np.zeros((2, max(0, dR.shape[0] - L + 1)))
        for r, rail in enumerate(names):
            for j in range(Y.shape[1]):
                b[r] += w[j] * scipy.signal.oaconvolve(dR[:, j], dT[rail][::-1, j], mode="valid")
        H_scan = Ginv @ b                                                 # tau = t[n + q] + n_pre dt
        found = []
        for r, rail in enumerate(names):
            if rail not in rails:
                continue
            z = np.abs(H_scan[r]) / sd_scan[r]
            peaks = np.flatnonzero((z >= threshold) & (z == scipy.ndimage.maximum_filter1d(z, size=2 * sep + 1)))
            found += [(rail, t[0] + (n + q + n_pre) * dt, float(z[n])) for n in peaks]
        return found

    # detection and fit, repeated on the residual: a step masked by a stronger neighbour's echo
    # shows once that neighbour's response is subtracted
    fitter = _Fitter(templates, t, Y, sigma, dt, pre, post, fir)
    steps: list[dict] = []
    n_candidates = passes_used = 0
    for passes_used in range(1, passes + 1):
        taken = {rail: np.array(sorted(st["tau"] for st in steps if st["rail"] == rail)) for rail in names}
        new = []
        for rail, tau, z in scan(Y - fitter.explained()):
            near = taken[rail]
            if near.size and np.min(np.abs(near - tau)) * v_max < 0.25 * sep_m:
                continue
            new.append({"rail": rail, "tau": tau, "z": z, "fresh": True})
        if not new:
            break
        n_candidates += len(new)
        steps = fitter.fit(steps + new, sweeps=sweeps if passes_used == 1 else 1, threshold=threshold)
    return fitter, steps, n_candidates, passes_used


class _Fitter:
    """Least-squares fits of steps on their windows, with the neighbours' responses handled.

    ``pred`` holds the sum of every fitted step's response (window by window); a step's own fit
    sees the record less its neighbours' responses. Significance is judged by a joint fit of the
    step with the neighbours whose windows overlap its own, so that a step that only echoes a
    neighbour (the rear corner of one rail seen through the body on the other) is dropped.
    """

    def __init__(self, templates, t, Y, sigma, dt, pre, post, fir=None):
        self.templates, self.t, self.Y, self.dt = templates, t, Y, dt
        self.w = 1.0 / sigma**2
        self.fir = fir
        self.q = 0 if fir is None else fir.shape[1] - 1       # samples of filter memory
        self.n_pre, self.n_post = int(math.ceil(pre / dt)), int(math.floor(post / dt))
        self.span = pre + post
        self.pred = np.zeros_like(Y)        # every fitted step's response on its window
        self.levels = np.zeros_like(Y)      # ... and, from its window's end on, its static level

    # -- bookkeeping of the fitted responses ------------------------------------------------
    def _add(self, st: dict, sign: float) -> None:
        a0, a1 = st["win"]
        self.pred[a0:a1] += sign * st["resp"]
        if a1 < self.t.size:
            self.levels[a1] += sign * st["resp"][-1]

    def explained(self) -> np.ndarray:
        """The fitted steps' responses over the whole record, shape (N, n_ch)."""
        return self.pred + np.cumsum(self.levels, axis=0)

    def residual(self, a0: int, a1: int, add_back=()) -> np.ndarray:
        """Filtered record less the fitted responses on [a0, a1) (less those of ``add_back``).

        Static levels of steps ending before the window are a constant there, which the fit's
        offset absorbs; those ending inside it are subtracted from their end on."""
        b0 = a0 - self.q
        R = self.Y[b0:a1] - self.pred[b0:a1]
        R[1:] -= np.cumsum(self.levels[b0 + 1:a1], axis=0)
        for st in add_back:
            if st.get("resp") is not None:
                c0, c1 = st["win"]
                lo, hi = max(b0, c0), min(a1, c1)
                if hi > lo:
                    R[lo - b0:hi - b0] += st["resp"][lo - c0:hi - c0]
                if b0 < c1 < a1:
                    R[c1 - b0:] += st["resp"][-1]
        return _fir_apply(self.fir, R)

    def template(self, rail: str, a0: int, a1: int, tau: float, derivative: bool = False) -> np.ndarray:
        tp = self.templates[rail]
        s = self.t[a0 - self.q:a1] - tau
        return _fir_apply(self.fir, tp.derivative(s) if derivative else tp(s))

    # -- one step ---------------------------------------------------------------------------
    def window(self, tau: float) -> tuple[int, int]:
        n0 = int(round((tau - self.t[0]) / self.dt))
        return max(self.q, n0 - self.n_pre), min(self.t.size, n0 + self.n_post + 1)

    @staticmethod
    def projector(n: int):
        tc = np.arange(n) - 0.5 * (n - 1)
        Q, _ = np.linalg.qr(np.column_stack([np.ones(n), tc / max(1.0, np.abs(tc).max())]))
        return lambda M: M - Q @ (Q.T @ M)   # removes an offset and a slope per channel

    def refine(self, st: dict) -> None:
        """Fit ``st``'s height and time on its window with the neighbours subtracted."""
        if st.get("resp") is not None:
            self._add(st, -1.0)
        a0, a1 = self.window(st["tau"])
        if a1 - a0 < 8:
            st.update(H=0.0, resp=None, win=None)
            return
        w, rail = self.w, st["rail"]
        project = self.projector(a1 - a0)
        Rp = project(self.residual(a0, a1))

        def solve(tau):
            Tp = project(self.template(rail, a0, a1, tau))
            den = np.sum(w * np.sum(Tp * Tp, axis=0))
            H = np.sum(w * np.sum(Tp * Rp, axis=0)) / den if den > 0 else 0.0
            return H, np.sum(w * np.sum((Rp - H * Tp) ** 2, axis=0))

        tau0, dt = st["tau"], self.dt
        tau = _gauss_newton(lambda tau, d=False: project(self.template(rail, a0, a1, tau, d)), Rp, w, tau0, dt)
        if tau is None:                            # far from the optimum: a bounded search
            opt = scipy.optimize.minimize_scalar(lambda tau: solve(tau)[1], bounds=(tau0 - 2 * dt, tau0 + 2 * dt),
                                                 method="bounded", options={"xatol": 1e-9 * dt, "maxiter": 200})
            tau = float(opt.x)
        H, _ = solve(tau)
        a0, a1 = self.window(tau)
        st.update(tau=tau, H=float(H), resp=H * self.templates[rail](self.t[a0:a1] - tau), win=(a0, a1))
        self._add(st, +1.0)

    def quick(self, st: dict) -> tuple[float, float]:
        """Height and deviation of a candidate at its detected time, on the residual (no search)."""
        a0, a1 = self.window(st["tau"])
        if a1 - a0 < 8:
            return 0.0, math.inf
        project = self.projector(a1 - a0)
        Tp = project(self.template(st["rail"], a0, a1, st["tau"]))
        Rp = project(self.residual(a0, a1))
        den = np.sum(self.w * np.sum(Tp * Tp, axis=0))
        if not den > 0:
            return 0.0, math.inf
        return float(np.sum(self.w * np.sum(Tp * Rp, axis=0)) / den), 1.0 / math.sqrt(den)

    def joint(self, steps: list, j: int, neighbours: list[int]) -> tuple[float, float]:
        """Height and deviation of step ``j`` fitted jointly with its neighbours on its window."""
        st = steps[j]
        a0, a1 = self.window(st["tau"])
        if a1 - a0 < 8:
            return 0.0, math.inf
        project = self.projector(a1 - a0)
        members = [j] + [i for i in neighbours if i != j]
        cols = [project(self.template(steps[i]["rail"], a0, a1, steps[i]["tau"])) for i in members]
        # a neighbour whose response has not begun inside this window takes no part
        energy = [np.sum(self.w * np.sum(c * c, axis=0)) for c in cols]
        keep = [a for a in range(len(members)) if a == 0 or energy[a] > 1e-9 * energy[0]]
        members, cols = [members[a] for a in keep], [cols[a] for a in keep]
        Rp = project(self.residual(a0, a1, add_back=[steps[i] for i in members]))
        k = len(cols)
        A = np.array([[np.sum(self.w * np.sum(cols[a] * cols[b], axis=0)) for b in range(k)] for a in range(k)])
        rhs = np.array([np.sum(self.w * np.sum(cols[a] * Rp, axis=0)) for a in range(k)])
        try:
            cov = np.linalg.inv(A)
        except np.linalg.LinAlgError:
            return 0.0, math.inf
        if not np.all(np.isfinite(cov)) or cov[0, 0] <= 0:
            return 0.0, math.inf
        H = cov @ rhs
        res = Rp - sum(H[a] * cols[a] for a in range(k))
        dof = max(1, Rp.size - k - 2 * Rp.shape[1])
        chi2 = np.sum(self.w * np.sum(res**2, axis=0)) / dof
        var = cov[0, 0] * max(1.0, chi2)
        return float(H[0]), math.sqrt(var) if var > 0 else math.inf

    # -- all steps --------------------------------------------------------------------------
    def neighbours(self, steps: list) -> list[list[int]]:
        taus = np.array([s["tau"] for s in steps])
        lo = np.searchsorted(taus, taus - self.span, side="left")
        hi = np.searchsorted(taus, taus + self.span, side="right")
        return [list(range(a, b)) for a, b in zip(lo, hi)]

    @staticmethod
    def _sorted(steps: list, marks: set[int]) -> tuple[list, set[int]]:
        """Steps in time order (refinement may move one past a neighbour), marks carried along."""
        order = sorted(range(len(steps)), key=lambda i: steps[i]["tau"])
        if order == list(range(len(steps))):
            return steps, marks
        where = {old: new for new, old in enumerate(order)}
        return [steps[i] for i in order], {where[i] for i in marks}

    def fit(self, steps: list, *, sweeps: int, threshold: float) -> list:
        """Refine the steps marked ``fresh`` and their neighbours, then drop the insignificant
        ones (the weakest of a neighbourhood first), refitting their neighbours, until every step
        judged is significant. Returns the steps kept, in time order."""
        # fresh candidates, strongest first: one that the record less the steps already fitted
        # no longer supports (an echo of a stronger neighbour) is dropped before any refinement
        fresh = sorted((st for st in steps if st.get("fresh")), key=lambda st: -st.get("z", 0.0))
        for st in fresh:
            H, sd = self.quick(st)
            if abs(H) < threshold * sd:
                st["drop"] = True
            else:
                self.refine(st)
        steps = [st for st in steps if not st.get("drop")]
        steps.sort(key=lambda s: s["tau"])
        nb = self.neighbours(steps)
        active = sorted({i for j, st in enumerate(steps) if st.get("fresh") for i in nb[j]})
        for _ in range(max(1, sweeps) - 1):
            for i in active:
                self.refine(steps[i])
        judge = set(active)
        retouched: set[int] = set()            # ids of steps whose neighbours were dropped
        for _ in range(100):
            steps, judge = self._sorted(steps, judge)
            nb = self.neighbours(steps)
            for j in judge:
                steps[j]["H_joint"], steps[j]["sd"] = self.joint(steps, j, nb[j])
            z = {j: _significance(steps[j]) for j in range(len(steps))}
            weak = [j for j in judge if z[j] < threshold and z[j] <= min(z[i] for i in nb[j])]
            if not weak:
                break
            drop: set[int] = set()
            for j in sorted(weak, key=lambda j: (z[j], j)):  # of tied neighbours, only one per round
                if not drop.intersection(nb[j]):
                    drop.add(j)
            weak = sorted(drop)
            touched = set()
            for j in weak:
                if steps[j].get("resp") is not None:
                    self._add(steps[j], -1.0)
                touched.update(nb[j])
            retouched.update(id(steps[i]) for i in touched - drop)
            keep = [i for i in range(len(steps)) if i not in drop]
            remap = {old: new for new, old in enumerate(keep)}
            steps = [steps[i] for i in keep]
            nb_kept = self.neighbours(steps)
            judge = {k for i in touched - drop for k in nb_kept[remap[i]]}
        # the neighbours of dropped steps: refit once without them, then judge them again
        again = [i for i, st in enumerate(steps) if id(st) in retouched]
        if again:
            for i in again:
                self.refine(steps[i])
            steps, _ = self._sorted(steps, set())
            nb = self.neighbours(steps)
            for j in sorted({k for i, st in enumerate(steps) if id(st) in retouched for k in nb[i]}):
                steps[j]["H_joint"], steps[j]["sd"] = self.joint(steps, j, nb[j])
        for st in steps:
            st["fresh"] = False
            st["H"] = st.get("H_joint", st["H"])   # the height of the joint fit with the neighbours
        return steps


def _gauss_newton(template, Rp, w, tau0: float, dt: float, iterations: int = 8) -> float | None:
    """Gauss-Newton on (H, tau) for ``Rp ~ H template(tau)``; None if it leaves +-2 samples.

    ``template(tau)`` is the projected, filtered template; ``template(tau, True)`` its
    derivative in the template's own time (d/dtau is minus that)."""
    tau = tau0
    for _ in range(iterations):
        Tp = template(tau)
        dTp = -template(tau, True)
        den = np.sum(w * np.sum(Tp * Tp, axis=0))
        if den <= 0:
            return None
        H = np.sum(w * np.sum(Tp * Rp, axis=0)) / den
        e = Rp - H * Tp
        J2 = H * dTp
        a12 = np.sum(w * np.sum(Tp * J2, axis=0))
        a22 = np.sum(w * np.sum(J2 * J2, axis=0))
        b1 = np.sum(w * np.sum(Tp * e, axis=0))
        b2 = np.sum(w * np.sum(J2 * e, axis=0))
        det = den * a22 - a12 * a12
        if not det > 0:
            return None
        step = (den * b2 - a12 * b1) / det
        tau += step
        if abs(tau - tau0) > 2 * dt:
            return None
        if abs(step) < 1e-7 * dt:
            break
    return float(tau)


def _significance(st: dict) -> float:
    sd = st.get("sd", math.inf)
    return abs(st.get("H_joint", st.get("H", 0.0))) / sd if np.isfinite(sd) and sd > 0 else 0.0


def _profile(record: Record, joints, residual: np.ndarray, chans, f_short: float, length: float):
    """Steps plus the short-wavelength residual of the front corners' gaps, on a uniform x grid."""
    x_front = record.x_front()
    dx = float(np.median(record.speed)) * record.dt
    xg = np.arange(x_front[0], x_front[-1], dx)
    prof = np.zeros((xg.size, 2))
    notes = []
    for r, (rail, (front, _rear)) in enumerate(RAIL_CORNERS.items()):
        for j in joints:
            if j.rail == rail:
                prof[:, r] += cosine_step(xg - j.x, j.height, length)
        name = f"g{front}"
        if name in chans and record.t.size > 32:
            fs = 1.0 / record.dt
            if f_short < 0.45 * fs:
                sos = scipy.signal.butter(4, f_short, btype="highpass", fs=fs, output="sos")
                short = scipy.signal.sosfiltfilt(sos, residual[:, chans.index(name)])
                prof[:, r] += np.interp(xg, x_front, short)
        else:
            notes.append(f"{rail} rail profile: no gap channel {name}: the profile holds the steps only")
    v_min = float(np.min(record.speed))
    band = (2 * float(np.max(record.speed)) * record.dt, v_min / f_short)
    return xg, prof, band, notes
