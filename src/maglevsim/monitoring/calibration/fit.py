"""The dynamic relations of the self-calibration as weighted least-squares residuals.

Parameter vector ``theta`` (shape (21,)), in the order of :mod:`.vehicle`: ``log f_amp``,
``tau_s`` [ms], ``log m``, ``log I_xx``, ``log I_yy``, the log gains of ``a1..a4``, ``g1..g4``,
``i1..i4``, the log of the body relation's force-law scale, and the logs of its scales for heave,
roll and pitch within the jumps' windows (nuisances, :func:`jump_windows`).

Relation ``r`` is a residual linear in the data vector ``z`` of a segment at frequency ``f``:
``r = v_r(theta, f)^T z``. Summed over segments, ``sum_s |r_s|^2 = |R v_r^*|^2`` with
``S = sum_s z_s z_s^H = R^H R``: the fit works on the ``n_z`` columns of ``R``, not on the segments.
Each relation is weighted by its variance per segment: the noise the measured gaps and currents
carry into it (errors in variables, ``N_i + |c|^2 N_g`` for the controller), plus the smoothed
excess of the residual's power over it (what the model leaves, the accelerometers' noise).
"""

from __future__ import annotations

import math

import numpy as np

from ...geometry import kinematic_matrix
from .spectra import (accumulate, controller_response, difference_response, loop_response, noise_floor,
                                segment_spectra)

__all__ = ["DynamicFit", "BODY_MAX_HZ", "jump_windows", "JUMP_WINDOW", "JUMP_SCALE_SD"]

#: The body relation is fitted below this frequency [Hz]: above it, the joints' transients put the
#: force law's nonlinearity into content beyond the logger's band, and the law evaluated on the
#: logged (band-limited) gap and current is no longer the force behind the logged acceleration
#: (on the bench it biased the accelerometers' gains against the mass by a few per cent).
BODY_MAX_HZ = 150.0

#: The jumps' windows [s]: from before to after each jump of a gap. The logger's FIR spreads the
#: jump over a few samples, and the current's spike that answers it has content beyond the logger's
#: band for a few milliseconds: there the force law of the logged (band-limited) gap and current is
#: not the force behind the logged accelerations. On ten noise-free records of the calibration bench
#: (``benchmarks/calibrate.py``'s draws, 12 to 24 m/s) the logged forces explain the accelerations
#: within these windows 0.10-0.30 % (heave), 0.00-0.09 % (roll) and 0.08-0.23 % (pitch) short, in the
#: body relation's band; outside them to within 0.03 %.
JUMP_WINDOW = (2e-3, 6e-3)

#: A gap's sample-to-sample change this many robust standard deviations above its median marks a jump.
JUMP_THRESHOLD = 10.0

#: Prior standard deviation of the body relation's scale within the jumps' windows, per degree of
#: freedom (log, [1]): about twice the largest of the deviations measured there (``JUMP_WINDOW``).
JUMP_SCALE_SD = 0.005

_C = (1, 2, 3, 4)


def jump_windows(gaps: list[np.ndarray], fs: float, window: tuple[float, float] = JUMP_WINDOW,
                 threshold: float = JUMP_THRESHOLD) -> np.ndarray:
    """The jumps' windows of a record: 1 within them, 0 elsewhere, with raised-cosine edges of 1 ms.

    A jump is a sample-to-sample change of any gap more than ``threshold`` robust standard
    deviations (1.4826 times the median absolute deviation) above the median change; its window
    runs from ``window[0]`` before to ``window[1]`` after it. The body relation holds at every
    instant, so the signals multiplied by the windows obey it as well: within them it gets a scale
    of its own per degree of freedom (:class:`DynamicFit`).

    Parameters
    ----------
    gaps : list of ndarray, each shape (N,), [m]
        The logged gaps (missing samples interpolated).
    fs : float, [Hz]
        The record's rate.
    window : (float, float), [s]
        Before and after each jump.
    threshold : float
        The jump's size in robust standard deviations of the changes.

    Returns
    -------
    ndarray, shape (N,), in [0, 1]
    """
    n = gaps[0].size
    hit = np.zeros(n, dtype=bool)
    for g in gaps:
        d = np.abs(np.diff(g))
        med = np.median(d)
        scale = 1.4826 * np.median(np.abs(d - med))
        hit[1:] |= d > med + threshold * max(scale, 1e-300)
    u = np.zeros(n)
    if not hit.any():
        return u
    before, after = int(math.ceil(window[0] * fs)), int(math.ceil(window[1] * fs))
    # the samples within some jump's window, by a cumulative count of the windows' starts and ends
    jumps = np.flatnonzero(hit)
    marks = np.zeros(n + 1)
    np.add.at(marks, np.maximum(0, jumps - before), 1.0)
    np.add.at(marks, np.minimum(n, jumps + after + 1), -1.0)
    u[np.cumsum(marks)[:n] > 0] = 1.0
    edge = max(1, int(round(1e-3 * fs)))
    taper = np.hanning(2 * edge + 1)
    taper /= taper.sum()
    return np.maximum(u, np.convolve(u, taper, mode="same")) if n > taper.size else u


def _smooth(x: np.ndarray, width: int = 9) -> np.ndarray:
    k = np.ones(width) / width
    pad = np.pad(x, [(0, 0), (width // 2, width // 2)], mode="edge")
    return np.apply_along_axis(lambda r: np.convolve(r, k, mode="valid"), 1, pad)


class DynamicFit:
    """The controller and body relations of one record, reduced to cross-spectral matrices.

    Parameters
    ----------
    record : Record
    data : dict channel -> ndarray, shape (N,)
        The record's channels with missing samples interpolated.
    params : Parameters
        The nominal vehicle (its controller).
    forces : callable
        ``forces(g, i) -> (f, g df/dg, i df/di)`` [N], and ``forces.slopes(g, i)``.
    fs : float, [Hz]
        The record's rate.
    n_per : int
        Samples per segment.
    ctrl : list of int
        Corners with a gap and a current (the controller relation).
    accs : list of int
        Corners with an accelerometer, when every gap and current is present (the body relation).
    sample_rate : float or None, [Hz]
        The digital controller's rate; None: continuous.
    discretization : str
        The digital PD's discretization.
    noise : "auto" or (float, float), [m], [A]
        White noise RMS per sample of the gaps and currents.
    band : (float, float) or None, [Hz]
        Frequencies fitted.
    """

    def __init__(self, record, data, params, forces, fs, n_per, ctrl, accs, sample_rate, discretization, noise, band):
        self.params, self.sample_rate, self.discretization = params, sample_rate, discretization
        self.ctrl, self.accs = list(ctrl), list(accs)
        cols: list[tuple[str, int]] = [("a", k) for k in self.accs]
        if self.accs:
            cols += [(c, k) for c in ("F", "P", "Q", "J") for k in _C]
        cols += [(c, k) for c in ("g", "i") for k in (_C if self.accs else self.ctrl)]
        n_data = len(cols)
        cols += [("gd", k) for k in self.ctrl]           # the gaps with the taper's derivative
        self.col = {c: n for n, c in enumerate(cols)}
        self.deriv = tuple(self.col["g", k] for k in self.ctrl)
        self.nz = len(cols)
        # the columns J: the forces' deviations from their means (the static loads) within the
        # jumps' windows, where the body relation has a scale of its own per degree of freedom
        self.jumps = jump_windows([data[f"g{k}"] for k in _C], fs) if self.accs else None
        f_static = np.zeros(5)

        def signals(a, b):
            out = np.empty((b - a, n_data))
            for (c, k), n in self.col.items():
                if c in "gia":
                    out[:, n] = data[f"{c}{k}"][a:b]
            if self.accs:
                for k in _C:
                    F, P, Q = forces(data[f"g{k}"][a:b], data[f"i{k}"][a:b])
                    out[:, self.col["F", k]], out[:, self.col["P", k]], out[:, self.col["Q", k]] = F, P, Q
                    out[:, self.col["J", k]] = (F - f_static[k]) * self.jumps[a:b]
            return out

        if self.accs:
            chunk = 64 * n_per
            for k in _C:
                f_static[k] = sum(float(np.sum(forces(data[f"g{k}"][a:a + chunk], data[f"i{k}"][a:a + chunk])[0]))
                                  for a in range(0, record.t.size, chunk)) / record.t.size

        freqs = np.fft.rfftfreq(n_per, 1.0 / fs)
        lo, hi = band if band is not None else (max(6.0 * fs / n_per, 4.0), 0.38 * fs)
        # the controller relation of a digital loop: below a quarter of its rate, where the
        # sampler's images are small (the fundamental alone is modelled)
        hi_c = hi if sample_rate is None or band is not None else min(hi, 0.25 * sample_rate)
        self.bins = np.flatnonzero((freqs >= lo) & (freqs <= hi))
        self.f = freqs[self.bins]
        self.band = (float(self.f[0]), float(self.f[-1]))
        self.signals, self.n_total, self.n_per, self.fs = signals, record.t.size, n_per, fs
        # segments where a gap leaves half the nominal clearance are left out: the force law
        # evaluated on logged (band-limited) signals is not the logged force there
        gaps = [data[f"g{k}"] for k in _C if f"g{k}" in data]
        n_seg = self.n_total // n_per
        big = np.max(np.abs(np.stack(gaps)[:, :n_seg * n_per]), axis=0).reshape(n_seg, n_per).max(axis=1)
        self.keep = big <= 0.5 * params.c_0
        sp = accumulate(segment_spectra(signals, self.n_total, n_per, self.bins, self.keep, self.deriv, fs), self.f, n_per)
        self.n_seg = sp.n_seg
        lam, U = np.linalg.eigh(sp.S)
        self.R = np.sqrt(np.maximum(lam, 0.0))[:, :, None] * np.conj(np.swapaxes(U, 1, 2))
        self.S = sp.S
        # noise floors per bin of a segment (errors in variables)
        wp = sp.window_power
        self.Ng, self.Ni = {}, {}
        for k in (_C if self.accs else self.ctrl):
            if noise == "auto":
                self.Ng[k] = noise_floor(data[f"g{k}"], n_per, fs)
                self.Ni[k] = noise_floor(data[f"i{k}"], n_per, fs)
            else:
                self.Ng[k], self.Ni[k] = noise[0] ** 2 * wp, noise[1] ** 2 * wp
        if self.accs:
            sl = np.array([forces.slopes(float(data[f"g{k}"].mean()), float(data[f"i{k}"].mean())) for k in _C])
            self.Nf = np.array([sl[k - 1, 0] ** 2 * self.Ng[k] + sl[k - 1, 1] ** 2 * self.Ni[k] for k in _C])
        self.D = difference_response(self.f, fs)        # the white floors after the difference
        self.W = kinematic_matrix(params.w_v, params.l_v)
        # excitation of the controller relation: the gaps' power above their noise floor
        on = self.f <= hi_c
        self.excited = any(np.median(self.S[on, self.col["g", k], self.col["g", k]].real / self.n_seg
                                     / np.maximum(self.Ng[k] * self.D[on], 1e-300)) > 4.0 for k in self.ctrl)
        self.rel = [("C", k) for k in self.ctrl] + [("F", k) for k in self.accs]
        self.E = np.zeros((len(self.rel), self.f.size))
        self.mask = np.array([(self.f <= hi_c) if kind == "C" else (self.f <= min(hi, BODY_MAX_HZ)) for kind, _ in self.rel],
                             dtype=float).reshape(len(self.rel), self.f.size)
        self.df = 0.05 * (freqs[1] - freqs[0])        # the step of dH/dw
        self._loop_key, self._loop_value = None, None       # the last controller relation (_loop)
        self.fixed = [controller_response(self.f + d, params, sample_rate, discretization)
                      for d in (0.0, self.df, -self.df)] if self.ctrl else None
        # each relation on its own bins and columns: the factor of its block of S
        self.blocks = []
        for r, (kind, k) in enumerate(self.rel):
            cols = ([self.col["i", k], self.col["g", k], self.col["gd", k]] if kind == "C" else
                    [self.col["a", k]] + [self.col[c, j] for c in ("F", "P", "Q", "J") for j in _C])
            fb = np.flatnonzero(self.mask[r] > 0)
            lam, U = np.linalg.eigh(self.S[np.ix_(fb, cols, cols)])
            Rr = np.sqrt(np.maximum(lam, 0.0))[:, :, None] * np.conj(np.swapaxes(U, 1, 2))
            self.blocks.append((fb, np.ix_(fb, np.array(cols)), Rr))

    # -- the model ----------------------------------------------------------------------------
    def coefficients(self, th: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The coefficients of every relation and their errors-in-variables variance.

        Parameters
        ----------
        th : ndarray, shape (21,)

        Returns
        -------
        v : ndarray, shape (n_rel, n_f, n_z), complex
            ``r = v^T z`` for each relation at each frequency.
        eiv : ndarray, shape (n_rel, n_f), [residual units^2]
            Variance per segment and bin that the gaps' and currents' white noise brings in.
        """
        v = np.zeros((len(self.rel), self.f.size, self.nz), dtype=complex)
        eiv = np.zeros((len(self.rel), self.f.size))
        if self.ctrl:
            H, jdH = self._loop(float(th[0]), float(th[1]))
        B = math.exp(th[17]) * self.W @ np.diag(np.exp(-th[2:5])) @ self.W.T
        BJ = math.exp(th[17]) * self.W @ np.diag(np.exp(-th[2:5] + th[18:21])) @ self.W.T
        ga, gg, gi = np.exp(th[5:9]), np.exp(th[9:13]), np.exp(th[13:17])
        for r, (kind, k) in enumerate(self.rel):
            if kind == "C":
                c = gi[k - 1] / gg[k - 1] * H
                v[r, :, self.col["i", k]] = 1.0
                v[r, :, self.col["g", k]] = -c
                v[r, :, self.col["gd", k]] = -gi[k - 1] / gg[k - 1] * jdH
                eiv[r] = (self.Ni[k] + np.abs(c) ** 2 * self.Ng[k]) * self.D
            else:
                v[r, :, self.col["a", k]] = 1.0
                for j in _C:
                    b = ga[k - 1] * B[k - 1, j - 1]
                    v[r, :, self.col["F", j]] = -b
                    v[r, :, self.col["P", j]] = -b * (1.0 / gg[j - 1] - 1.0)
                    v[r, :, self.col["Q", j]] = -b * (1.0 / gi[j - 1] - 1.0)
                    v[r, :, self.col["J", j]] = -ga[k - 1] * (BJ[k - 1, j - 1] - B[k - 1, j - 1])
                    eiv[r] += b * b * self.Nf[j - 1] * self.D
        return v, eiv

    def _loop(self, log_f_amp: float, tau_ms: float) -> tuple[np.ndarray, np.ndarray]:
        """The controller relation's ``H`` and ``j dH/dw`` at the bins, for the amplifier's corner and the
        delay (the last pair's kept: a Jacobian's columns of the other quantities reuse it)."""
        key = (log_f_amp, tau_ms)
        if self._loop_key != key:
            H, Hp, Hm = (loop_response(self.f + d, self.params, math.exp(log_f_amp), tau_ms * 1e-3, self.sample_rate,
                                       fixed=x) for d, x in zip((0.0, self.df, -self.df), self.fixed))
            self._loop_key, self._loop_value = key, (H, 1j * (Hp - Hm) / (2 * 2 * math.pi * self.df))
        return self._loop_value

    def _power(self, v: np.ndarray) -> np.ndarray:
        e = np.einsum("fab,rfb->rfa", self.R, np.conj(v))
        return e, np.sum(np.abs(e) ** 2, axis=2)

    def reweight(self, th: np.ndarray, per_bin: bool = False) -> None:
        """Set each relation's model-error variance from its residual at ``th``.

        The excess of the residual's power over the errors in variables is taken proportional to
        the power of the relation's measured side (``I_k`` or ``A_k``), ``kappa^2 P_y(f)``, with one
        ``kappa`` per relation (the lower quartile of the ratio over the band): a weight per frequency fitted to
        the residual would let a wrong ``theta`` down-weight the frequencies that refute it.

        With ``per_bin``, the excess is the residual's own smoothed power at each frequency, for a
        ``theta`` already fitted with the first kind of weights.

        Parameters
        ----------
        th : ndarray, shape (21,)
        per_bin : bool
            Weights per frequency from the residual (after a first fit).
        """
        v, eiv = self.coefficients(th)
        _, cost = self._power(v)
        per_seg = cost / self.n_seg
        if per_bin:
            sm = _smooth(per_seg)
            self.E = np.maximum(sm - eiv, 0.0) + 1e-6 * sm.max(axis=1, keepdims=True) + 1e-300
            return
        for r, (kind, k) in enumerate(self.rel):
            y = self.col["i" if kind == "C" else "a", k]
            Py = _smooth(self.S[None, :, y, y].real / self.n_seg)[0]
            Py = Py + 1e-6 * Py.max()               # a band without signal carries no weight
            on = self.mask[r] > 0
            ratio = np.maximum(per_seg[r, on] - eiv[r, on], 0.0) / np.maximum(Py[on], 1e-300)
            kappa2 = max(float(np.quantile(ratio, 0.25)), 1e-12)
            self.E[r] = kappa2 * Py + 1e-300

    def unexplained(self, th: np.ndarray) -> float | None:
        """The body relation's residual power over the accelerations' power, in its band.

        Unweighted, so that two force laws fitted to the same record compare on it.

        Parameters
        ----------
        th : ndarray, shape (21,)

        Returns
        -------
        float or None
            ``sum |a - model|^2 / sum |a|^2`` over the body relations and their frequencies;
            None without a body relation.
        """
        rows = [r for r, (kind, _) in enumerate(self.rel) if kind == "F"]
        if not rows:
            return None
        v, _ = self.coefficients(th)
        _, cost = self._power(v)
        on = self.mask[rows] > 0
        power = np.array([self.S[:, self.col["a", k], self.col["a", k]].real for kind, k in self.rel if kind == "F"])
        return float(np.sum(cost[rows][on]) / np.sum(power[on]))

    def _sigma2(self, eiv: np.ndarray) -> np.ndarray:
        return eiv + self.E

    def residual(self, th: np.ndarray) -> np.ndarray:
        """The normalized residuals (each real component of unit variance), flattened.

        Parameters
        ----------
        th : ndarray, shape (21,)

        Returns
        -------
        ndarray, shape (n_res,)
        """
        v, eiv = self.coefficients(th)
        w = np.sqrt(2.0 / self._sigma2(eiv))
        out = []
        for r, (fb, ix, Rr) in enumerate(self.blocks):
            e = (Rr @ np.conj(v[r][ix])[:, :, None])[:, :, 0] * w[r, fb, None]
            out += [e.real.ravel(), e.imag.ravel()]
        return np.concatenate(out)

    def information(self, th: np.ndarray, h: float = 1e-6, clusters: int = 100
                    ) -> tuple[np.ndarray, np.ndarray, int]:
        """Fisher matrix and the cluster-robust meat of the data at ``th``.

        Parameters
        ----------
        th : ndarray, shape (21,)
        h : float
            Step of the central differences of ``v``.
        clusters : int
            Most clusters of consecutive segments for the sandwich.

        Returns
        -------
        A : ndarray, shape (21, 21)
            ``sum J^T J`` of the normalized residuals (weights held).
        B : ndarray, shape (21, 21)
            ``n_c / (n_c - 1) sum_c u_c u_c^T`` of the clusters' scores.
        n_c : int
            Clusters.
        """
        v, eiv = self.coefficients(th)
        w = self.mask * 2.0 / self._sigma2(eiv)
        dv = np.empty((th.size,) + v.shape, dtype=complex)
        for p in range(th.size):
            d = np.zeros_like(th)
            d[p] = h
            dv[p] = (self.coefficients(th + d)[0] - self.coefficients(th - d)[0]) / (2 * h)
        # the contractions as matrix products batched over the frequencies (BLAS), dv as (f, p r, z)
        n_p, n_r, n_f, n_z = dv.shape
        dv_f = np.ascontiguousarray(dv.transpose(2, 0, 1, 3)).reshape(n_f, n_p * n_r, n_z)
        D = np.matmul(np.conj(dv_f), self.R.transpose(0, 2, 1)).reshape(n_f, n_p, n_r, -1)    # (f, p, r, a)
        Dp = np.ascontiguousarray(D.transpose(1, 2, 0, 3)).reshape(n_p, n_r, -1)             # (p, r, f a)
        A = np.matmul((np.conj(Dp) * np.repeat(w, D.shape[-1], axis=1)).reshape(n_p, -1), Dp.reshape(n_p, -1).T).real
        nc = max(2, min(clusters, self.n_seg))
        U = np.zeros((nc, th.size))
        s0 = 0
        for Z in segment_spectra(self.signals, self.n_total, self.n_per, self.bins, self.keep, self.deriv, self.fs):
            r = np.einsum("rfz,sfz->srf", v, Z)
            dr = np.matmul(dv_f, Z.transpose(1, 2, 0)).reshape(n_f, n_p, n_r, -1)                # (f, p, r, s)
            g = w.T[:, :, None] * r.transpose(2, 1, 0)                                           # (f, r, s)
            u = np.einsum("fprs,frs->sp", np.conj(dr), g).real
            ids = (np.arange(s0, s0 + Z.shape[0]) * nc) // self.n_seg
            np.add.at(U, ids, u)
            s0 += Z.shape[0]
        return A, nc / (nc - 1.0) * U.T @ U, nc
