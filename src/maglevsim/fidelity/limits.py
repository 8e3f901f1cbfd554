"""What the linear model leaves out, as a remainder added to it: the magnet beyond its
linearization, the amplifier's current saturation and slew limit, and contact.

Every fidelity model is its linear counterpart plus this remainder::

    x' = A x + B w + E n(x, w, w')          (A, B: the linear closed loop or sampled plant)

with ``n = [df_1..df_4, dr_1..dr_4]``:

- ``df_k`` [N]: the force of corner k beyond eq. 2,
  ``f(g_k, i_k*) - m g / 4 - K_z g_k - K_i i_k + f_contact,k``, where ``f`` is the nonlinear law of
  :mod:`~maglevsim.fidelity.magnet` (or ``m g / 4 + K_z g + K_i i*`` for the linear magnet) and
  ``i_k*`` is the delivered current. It enters the body as ``M^-1 W^T df`` (eq. 6). The law's
  hardware comes from its design load ``F_0`` (``static_load``); the weight it carries is the
  vehicle's own, ``m g / 4`` per magnet (``p.m``, ``options.gravity``). On design (``F_0 = m g / 4``)
  ``df`` vanishes at ``g = i = 0``; off design it is the constant ``F_0 - m g / 4`` there, and the
  loop settles away from the nominal gap (:func:`~maglevsim.fidelity.magnet.pd_equilibrium`).
- ``dr_k`` [A/s]: the correction of the amplifier's current rate ``i_k'`` (eq. 11).

Current saturation ``+-I_max`` is a clip of the amplifier's *state* (a hard stop): while the
current is at a limit and the amplifier drives it further out, ``i' = 0``; it leaves the limit as
soon as its linear rate turns back. The amplifier's second state (the rate, ``i'/w_a``, its inner
loop's voltage) is left free, so there is no wind-up beyond the amplifier's own lag. The current
the magnet sees and the ``i`` channel report are clipped as well, so they never exceed the limit
even by an integrator's tolerance. The slew limit clips the rate: ``|i'| <= S``.

Contact (``on_contact="continue"``): a one-sided penalty spring and damper at corner k while its
physical gap ``c_0 + g_k`` is below ``contact_gap``: with the penetration ``p = contact_gap -
(c_0 + g_k)``, the force ``-max(0, k_c p + c_c p')`` (downward, away from the rail; it never pulls),
``c_c = 2 zeta_c sqrt(k_c m / 4)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..parameters import Parameters
from ..system import LinearSystem, series_names
from ..blocks import kinematics
from .magnet import MagnetLaw
from .options import ModelOptions

__all__ = ["ContactEvent", "Remainder", "Threshold", "SINGULAR_MARGIN"]

#: A run with the nonlinear magnet stops when the equivalent gap ``c_0 + d + g`` falls to this
#: fraction of ``c_0 + d`` (the law's singularity is at zero).
SINGULAR_MARGIN = 0.05


@dataclass(frozen=True)
class ContactEvent:
    """A corner's physical gap crossing a threshold.

    Parameters
    ----------
    time : float, [s]
    corner : int, 1..4
    kind : {"contact", "release", "singularity"}
        ``"contact"``: the gap fell to ``contact_gap``; ``"release"``: it rose back above it
        (continued runs); ``"singularity"``: it fell to where the nonlinear law is singular
        (the run stops).
    gap : float, [m]
        The threshold crossed (physical gap ``c_0 + g``).
    """

    time: float
    corner: int
    kind: str
    gap: float


@dataclass(frozen=True)
class Threshold:
    """A physical-gap threshold watched by the simulators.

    Parameters
    ----------
    kind : {"contact", "singularity"}
    gap : float, [m]
        The physical gap at or below which the threshold is crossed.
    terminal : bool
        Whether crossing it stops the run.
    """

    kind: str          # "contact" or "singularity"
    gap: float         # [m]
    terminal: bool


class Remainder:
    """The remainder ``n(x, w, w')`` and its injection ``E`` for one linear realization.

    Parameters
    ----------
    sys : LinearSystem
        The linear closed loop or sampled plant; outputs include ``g1..g4``, ``i1..i4``,
        ``a1..a4``; states include the body's ``z_dot, phi_dot, theta_dot`` and the amplifiers'
        ``i1..i4``.
    scale : ndarray, shape (n,)
        Natural-unit state = ``scale * x`` (ones for an unscaled realization).
    p : Parameters
    options : ModelOptions
    law : MagnetLaw or None
        None: the linear magnet of eq. 2.
    """

    def __init__(self, sys: LinearSystem, scale: np.ndarray, p: Parameters, options: ModelOptions,
                 law: MagnetLaw | None):
        self.p, self.options, self.law = p, options, law
        if options.contact_gap is not None and not options.contact_gap < p.c_0:
            raise ParameterError(f"contact_gap: expected less than the nominal gap c_0 = {p.c_0 * 1e3:g} mm, got "
                                 f"{options.contact_gap * 1e3:g} mm")
        A, B = sys.A, sys.B
        gi, ii, ai = (sys.output_index(series_names(s)) for s in ("g", "i", "a"))
        self.Cg, self.Dg = sys.C[gi], sys.D[gi]
        self.Ci = sys.C[ii]
        if np.any(sys.D[ii] != 0):
            raise ParameterError("the amplifier current must be a state (no feedthrough) for the limits")
        self.CgA, self.CgB = self.Cg @ A, self.Cg @ B
        self.CiA, self.CiB = self.Ci @ A, self.Ci @ B
        # the local variables [g, g', i, i'] = Lx x + Lw w + Lwd w' in one product each
        m = B.shape[1]
        Z = np.zeros((4, m))
        self._Lx = np.vstack([self.Cg, self.CgA, self.Ci, self.CiA])
        self._Lw = np.vstack([self.Dg, self.CgB, Z, self.CiB])
        self._Lwd = np.vstack([Z, self.Dg, Z, Z])
        self.a_index, self.i_index = ai, ii
        n = sys.n_states
        W = kinematics(p)
        Minv = np.diag([1.0 / p.m, 1.0 / p.I_xx, 1.0 / p.I_yy])
        E = np.zeros((n, 8))
        vel = [sys.states.index(s) for s in ("z_dot", "phi_dot", "theta_dot")]
        E[vel, :4] = (Minv @ W.T) / scale[vel, None]
        for k in range(4):
            j = sys.states.index(f"i{k + 1}")
            E[j, 4 + k] = 1.0 / scale[j]
        self.E = E
        self.a_from_df = W @ Minv @ W.T                      # corner accelerations from df (eq. 18)
        self.K_z, self.K_i = p.K_z, p.K_i
        self.load = p.m * options.gravity / 4.0            # the vehicle's weight per magnet [N]
        self.I_max = options.current_limit
        self.S_max = options.slew_limit
        self.penalty = options.contact_gap is not None and options.on_contact == "continue"
        self.k_c = options.contact_stiffness
        self.c_c = 2.0 * options.contact_damping_ratio * math.sqrt(options.contact_stiffness * p.m / 4.0)
        # typical size of each remainder component, for the stepping's convergence test
        f_scale = law.F_0 if law is not None else abs(p.K_z) * p.c_0
        self.n_scale = np.r_[np.full(4, f_scale), np.full(4, p.w_amp * abs(p.K_z) * p.c_0 / p.K_i)]

    # -- what is active ------------------------------------------------------------------------
    @property
    def active(self) -> bool:
        """False where ``n`` is identically zero (the model is exactly linear)."""
        return self.law is not None or self.I_max is not None or self.S_max is not None or self.penalty

    def thresholds(self) -> list[Threshold]:
        """Physical-gap thresholds to watch, highest first."""
        out = []
        opt = self.options
        if opt.contact_gap is not None:
            out.append(Threshold("contact", opt.contact_gap, opt.on_contact == "stop"))
        if self.law is not None:
            sing = self.law.singular_gap + SINGULAR_MARGIN * self.law.gap_eq
            if opt.contact_gap is None or sing > opt.contact_gap:
                out.append(Threshold("singularity", sing, True))
        return sorted(out, key=lambda th: -th.gap)

    def kernel_parameters(self) -> tuple[np.ndarray, int, np.ndarray]:
        """What the compiled stepping (:mod:`.kernels`) needs of the remainder.

        Returns
        -------
        prm : ndarray, shape (14,)
            ``[has_law, F_0, I_b, gap_eq, K_z, K_i, I_max, S_max, penalty, contact_gap, k_c, c_c, c_0, load]``
            (``I_max``, ``S_max`` infinite where off; ``load = m g / 4``).
        r_active : int
            Remainder components that can be non-zero: 0 (linear), 4 (forces) or 8 (and rates).
        rows : ndarray of int
            The local variables ``[g, g', i, i']`` (16 rows) the remainder reads.
        """
        law = self.law
        inf = math.inf
        prm = np.array([law is not None, law.F_0 if law else 0.0, law.I_b if law else 1.0,
                        law.gap_eq if law else 1.0, self.K_z, self.K_i,
                        inf if self.I_max is None else self.I_max, inf if self.S_max is None else self.S_max,
                        self.penalty, self.options.contact_gap or 0.0, self.k_c, self.c_c, self.p.c_0, self.load],
                       dtype=float)
        rates = self.I_max is not None or self.S_max is not None
        r_active = 0 if not self.active else (8 if rates else 4)
        rows = list(range(4)) + list(range(8, 12))
        if self.penalty:
            rows += list(range(4, 8))
        if rates:
            rows += list(range(12, 16))
        return prm, r_active, np.array(sorted(rows), dtype=np.int64)

    def local_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(Lx (16, n), Lw (16, m), Lwd (16, m))``: ``[g, g', i, i'] = Lx x + Lw w + Lwd w'``."""
        return self._Lx, self._Lw, self._Lwd

    # -- local variables -----------------------------------------------------------------------
    def gap(self, x: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Physical gaps ``c_0 + g`` [m], shape (..., 4).

        Parameters
        ----------
        x : ndarray, shape (..., n)
            State(s) of the realization.
        w : ndarray, shape (..., m), [m]
            Input(s) (guideway irregularities).
        """
        return self.p.c_0 + x @ self.Cg.T + w @ self.Dg.T

    def _local(self, x, w, wd):
        v = x @ self._Lx.T + w @ self._Lw.T + wd @ self._Lwd.T
        return v[..., 0:4], v[..., 4:8], v[..., 8:12], v[..., 12:16]

    def delivered(self, i: np.ndarray) -> np.ndarray:
        """The current the magnet sees: the state clipped to ``+-I_max`` [A].

        Parameters
        ----------
        i : ndarray, any shape, [A]
            Amplifier currents (deviations from the bias).

        Returns
        -------
        ndarray, shape of ``i``, [A]
        """
        return i if self.I_max is None else np.clip(i, -self.I_max, self.I_max)

    def _terms(self, x, w, wd, *, jac: bool):
        g, gd, i, ip = self._local(x, w, wd)
        i_del = self.delivered(i)
        inside = None if self.I_max is None else np.abs(i) < self.I_max
        # force beyond eq. 2, and its partial derivatives (only where asked)
        if self.law is not None:
            f, f_g, f_i = self.law.partials(g, i_del)
            df = f - self.load - self.K_z * g - self.K_i * i
            if jac:
                ddf_dg = f_g - self.K_z
                ddf_di = (f_i if inside is None else np.where(inside, f_i, 0.0)) - self.K_i
        else:
            df = self.K_i * (i_del - i)
            if jac:
                ddf_dg = np.zeros_like(g)
                ddf_di = np.zeros_like(i) if inside is None else np.where(inside, 0.0, -self.K_i)
        if jac:
            ddf_dgd = np.zeros_like(g)
        if self.penalty:
            pen = self.options.contact_gap - (self.p.c_0 + g)
            push = self.k_c * pen - self.c_c * gd
            on = (pen > 0) & (push > 0)
            df = df - np.where(on, push, 0.0)
            if jac:
                ddf_dg = ddf_dg + np.where(on, self.k_c, 0.0)
                ddf_dgd = ddf_dgd + np.where(on, self.c_c, 0.0)
        # amplifier rate: slew clip, then the hard stop at the current limit
        if self.S_max is None and self.I_max is None:
            dr = np.zeros_like(ip)
            ddr = dr
        else:
            ip_act = ip if self.S_max is None else np.clip(ip, -self.S_max, self.S_max)
            ddr = np.zeros_like(ip) if self.S_max is None else np.where(np.abs(ip) < self.S_max, 0.0, -1.0)
            if self.I_max is not None:
                stop = ((i >= self.I_max) & (ip > 0)) | ((i <= -self.I_max) & (ip < 0))
                ip_act = np.where(stop, 0.0, ip_act)
                ddr = np.where(stop, -1.0, ddr)
            dr = ip_act - ip
        n = np.concatenate([df, dr], axis=-1)
        if not jac:
            return n, None
        J = np.vstack([ddf_dg[:, None] * self.Cg + ddf_dgd[:, None] * self.CgA + ddf_di[:, None] * self.Ci,
                       ddr[:, None] * self.CiA])
        return n, J

    def value(self, x: np.ndarray, w: np.ndarray, wd: np.ndarray) -> np.ndarray:
        """``n`` at state(s) ``x`` (..., n), input ``w`` (..., m) and its rate ``wd``: shape (..., 8).

        Parameters
        ----------
        x : ndarray, shape (..., n)
            State(s) of the realization.
        w : ndarray, shape (..., m), [m]
            Input(s) (guideway irregularities).
        wd : ndarray, shape (..., m), [m/s]
            The inputs' time rate.

        Returns
        -------
        ndarray, shape (..., 8)
            Force remainders ``df`` [N] of corners 1..4, then current-rate remainders [A/s].
        """
        return self._terms(x, w, wd, jac=False)[0]

    def value_and_jacobian(self, x: np.ndarray, w: np.ndarray, wd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``n`` (8,) and ``dn/dx`` (8, n) at one state.

        Parameters
        ----------
        x : ndarray, shape (n,)
            The state of the realization.
        w : ndarray, shape (m,), [m]
            The input (guideway irregularities).
        wd : ndarray, shape (m,), [m/s]
            The input's time rate.

        Returns
        -------
        n : ndarray, shape (8,)
        J : ndarray, shape (8, n)
        """
        return self._terms(x, w, wd, jac=True)

    def correct_outputs(self, y: np.ndarray, outputs: tuple[str, ...], X: np.ndarray, W: np.ndarray,
                        WD: np.ndarray) -> np.ndarray:
        """Linear outputs ``y`` (N, p) made exact: delivered currents, accelerations with ``df``.

        Parameters
        ----------
        y : ndarray, shape (N, p)
            Outputs of the linear realization (SI).
        outputs : tuple of str, length p
            Their names.
        X : ndarray, shape (N, n)
            The states at the same instants.
        W : ndarray, shape (N, m), [m]
            The inputs there.
        WD : ndarray, shape (N, m), [m/s]
            Their rates.

        Returns
        -------
        ndarray, shape (N, p)
            A corrected copy (``y`` itself when the remainder is inactive).
        """
        if not self.active:
            return y
        return self.apply_remainder(y.copy(), outputs, self.value(X, W, WD))

    def force_outputs(self, outputs: tuple[str, ...]) -> np.ndarray:
        """``Ka`` (4, p): the outputs' share of the force remainder, ``y += df @ Ka`` (the corner
        accelerations, eq. 18; zero columns for the other outputs).

        Parameters
        ----------
        outputs : tuple of str, length p
            Output names.

        Returns
        -------
        ndarray, shape (4, p), [m/s^2 per N]
        """
        Ka = np.zeros((4, len(outputs)))
        for k in range(4):
            if f"a{k + 1}" in outputs:
                Ka[:, outputs.index(f"a{k + 1}")] = self.a_from_df[k]
        return Ka

    def clip_currents(self, y: np.ndarray, outputs: tuple[str, ...]) -> np.ndarray:
        """In place: the current outputs of ``y`` (N, p) as delivered (clipped); returns ``y``.

        Parameters
        ----------
        y : ndarray, shape (N, p)
            Outputs of the linear realization (SI).
        outputs : tuple of str, length p
            Their names.
        """
        if self.I_max is not None:
            for k in range(4):
                if f"i{k + 1}" in outputs:
                    col = outputs.index(f"i{k + 1}")
                    y[:, col] = self.delivered(y[:, col])
        return y

    def apply_remainder(self, y: np.ndarray, outputs: tuple[str, ...], n: np.ndarray) -> np.ndarray:
        """In place: linear outputs ``y`` (N, p) made exact with the remainder ``n`` (N, 8) at the
        same instants (accelerations with ``df``, currents as delivered); returns ``y``.

        Parameters
        ----------
        y : ndarray, shape (N, p)
            Outputs of the linear realization (SI).
        outputs : tuple of str, length p
            Their names.
        n : ndarray, shape (N, 8)
            The remainder, as from :meth:`value`.
        """
        y += n[:, :4] @ self.force_outputs(outputs)
        return self.clip_currents(y, outputs)
