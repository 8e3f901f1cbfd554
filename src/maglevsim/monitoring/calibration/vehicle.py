"""Self-calibration: the vehicle a record came from, estimated from the record itself.

No calibration run: the physics of docs/model.md ties the channels together.

- **Statics** (the carried mass). The magnets' hardware (``I_b``, ``c_0 + d`` of the force law)
  is fixed by the design load; the mean of the four magnet forces computed from the measured
  gaps and currents carries the weight, ``sum_k mean f(g_k, i_k) = m g``. Its error is the
  sensors' offsets (``offset_std``: the gap and current offsets of the installation).
- **The controller** (amplifier bandwidth, delay): the PD controller is known, so the command
  is reconstructible from the measured gap; the measured current answers it through the
  amplifier (eq. 11) and the delay (eq. 13, or the digital loop's hold and delay):
  ``I_k(f) = rho_k H(f) G_k(f)`` (:func:`.spectra.loop_response`).
- **The body** (inertias, sensor gains): the accelerometers measure ``W q''`` (eq. 18), which
  the magnet forces must explain, ``a = gamma_a W M^-1 W^T f(g / gamma_g, i / gamma_i)``.
  Within a few milliseconds of each jump of a gap (a joint) the law of the logged, band-limited
  gap and current is not the force behind the logged accelerations, and off by a different amount
  for heave, roll and pitch: there the relation has a scale of its own per degree of freedom (a
  nuisance of 0.5 %, :func:`.fit.jump_windows`), whose uncertainty the inertias carry.

Every joint and the rails' irregularity excite these relations; they are fitted together in
the frequency domain (:mod:`.spectra`) by nonlinear least squares weighted by each
relation's residual spectrum, including the noise the measured gaps and currents carry into it
(errors in variables, their floors from the band above the logger's passband). Standard errors:
the larger of the Fisher matrix's and a cluster-robust sandwich over time segments (residuals
correlated within a segment, segments nearly independent).

Identifiability, honestly: a common factor of every sensor gain changes no relation of the linear
law (every one is linear and homogeneous in the signals); the nonlinear law's curvature sees it,
but only through the law's exact shape, which is not the real magnet's. So the gaps' and the
currents' common factor is held at the prior's mean, the sensors calibrated to ``gain_tolerance``
(``gain_tolerance / sqrt(n)`` for the mean of their ``n`` log gains), and the record fixes them
relative to each other. Each accelerometer has the tolerance as its prior and is not tied to that
mean: the body relation fixes the accelerometers against the gaps and currents up to the force
law's scale (a 1 % nuisance), and their stated errors include the common factor's. (Holding the
mean of all twelve gains instead would force the accelerometers to carry the gaps' and currents'
curvature-pinned factor, and understate their errors.) The
mass against the accelerometers' common gain is broken by the statics. Each quantity has a weak
prior; one whose posterior spread is more than ``PRIOR_FRACTION`` of its prior's (for a gain: its
spread against the others of its kind) is reported as
undetermined, with the reason (a missing channel, or a record that does not excite it).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np
import scipy.optimize

from ..._threads import one_blas_thread
from ...errors import MaglevError, RecordError
from ...fidelity.magnet import magnet_law, pd_equilibrium
from ...parameters import Parameters
from ...records import Record
from .fit import JUMP_SCALE_SD, DynamicFit

__all__ = ["Calibration", "calibrate", "PRIOR_FRACTION"]

#: A quantity whose posterior standard deviation exceeds this fraction of its prior's is undetermined.
PRIOR_FRACTION = 0.3

_CORNERS = (1, 2, 3, 4)
# parameter vector: (name, kind); "log" parameters are logs of the quantity
_NAMES = (["f_amp", "tau_s", "m", "I_xx", "I_yy"] + [f"gain_a{k}" for k in _CORNERS]
          + [f"gain_g{k}" for k in _CORNERS] + [f"gain_i{k}" for k in _CORNERS])
#: Prior standard deviations of the parameter vector: log f_amp (the amplifier's bandwidth known to
#: 10 %), tau_s [ms], log m, log I_xx, log I_yy, the 12 log gains (the accelerometers' replaced by
#: ``gain_tolerance``; the gaps' and currents' wide, their common factor held).
#: Then: the log of a common scale of the body relation's force law, a nuisance with a prior of
#: 1 %: the law evaluated on band-limited logged signals is that far from the force behind the
#: logged accelerations on the realistic bench; without it the inertias' and the accelerometers'
#: intervals are too narrow by about two.
#: Last: the logs of the body relation's scale within the jumps' windows for heave, roll and pitch
#: (nuisances, ``JUMP_SCALE_SD``): there the law of the logged signals is off by a different amount
#: per degree of freedom (:data:`.fit.JUMP_WINDOW`); fitted with one scale, the joints'
#: heave and pitch put the roll inertia 0.2-0.5 % high, outside its interval in 17 % of the bench's
#: records.
_PRIOR_SD = [0.1, 0.5, 0.5, 0.5, 0.5] + [0.2] * 12 + [0.01] + [JUMP_SCALE_SD] * 3
_N = len(_PRIOR_SD)
_UNITS = {"f_amp": "Hz", "tau_s": "s", "m": "kg", "I_xx": "kg*m^2", "I_yy": "kg*m^2", "K_z": "N/m", "K_i": "N/A"}


@dataclass(frozen=True)
class Calibration:
    """The calibrated vehicle and sensors of one record.

    Parameters
    ----------
    params : Parameters
        The starting parameters with every determined quantity replaced (``m``, ``I_xx``,
        ``I_yy``, ``K_z``, ``K_i`` at the carried load, ``f_amp``, ``tau_s``).
    gains : dict channel -> float, [1]
        Each determined sensor gain (measured = gain x true deviation + offset).
    values : dict name -> (estimate, standard error, unit)
        Every determined quantity, SI (``gain_<channel>`` for the gains).
    undetermined : tuple of (name, reason)
        What the record cannot determine, each with a one-line reason.
    info : dict
        How it was made: band [Hz], segments, Fisher condition, weakest direction, model.
    """

    params: Parameters
    gains: Mapping[str, float]
    values: Mapping[str, tuple[float, float, str]]
    undetermined: tuple[tuple[str, str], ...]
    info: Mapping[str, object] = field(default_factory=dict)

    def corrected(self, record: Record) -> Record:
        """The record with the estimated sensor gains divided out.

        Parameters
        ----------
        record : Record

        Returns
        -------
        Record
            Same times, speed and start; each channel with a determined gain divided by it.
        """
        chans = {n: (v / self.gains[n] if n in self.gains else v) for n, v in record.channels.items()}
        return Record(record.t, chans, record.speed, record.start, source=record.source)

    def to_json(self) -> dict:
        """The calibration as plain data for ``estimate.json``.

        Returns
        -------
        dict
            ``values`` (name -> ``{"value", "std", "unit"}``), ``gains``, ``undetermined``
            (list of ``{"name", "reason"}``) and ``info``.
        """
        return {"values": {k: {"value": float(v), "std": float(s), "unit": u} for k, (v, s, u) in self.values.items()},
                "gains": {k: float(v) for k, v in self.gains.items()},
                "undetermined": [{"name": n, "reason": r} for n, r in self.undetermined],
                "info": {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.info.items()}}


class _Forces:
    """The magnet force per corner and its slopes (the design law, or eq. 2's linear law)."""

    def __init__(self, params: Parameters, design_mass: float, gravity: float, magnet: str):
        self.kind = magnet
        self.law = magnet_law(params.replace(m=design_mass), warn=False, gravity=gravity)
        self.K_z, self.K_i = params.K_z, params.K_i

    def __call__(self, g: np.ndarray, i: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """force f, and g df/dg, i df/di (the changes of f with a gain on g and on i)."""
        if self.kind == "linear":
            return self.law.F_0 + self.K_z * g + self.K_i * i, self.K_z * g, self.K_i * i
        f = self.law.force(g, i)
        return f, -2.0 * f / (self.law.gap_eq + g) * g, 2.0 * f / (self.law.I_b + i) * i

    def slopes(self, g: float, i: float) -> tuple[float, float]:
        """df/dg [N/m], df/di [N/A] at one point."""
        if self.kind == "linear":
            return self.K_z, self.K_i
        f = float(self.law.force(np.asarray(g), np.asarray(i)))
        return -2.0 * f / (self.law.gap_eq + g), 2.0 * f / (self.law.I_b + i)


def _filled(record: Record, name: str) -> np.ndarray:
    v = record.channels[name]
    ok = record.mask[name]
    if ok.all():
        return v
    if not ok.any():
        raise RecordError(f"{record.source}: {name}: no finite sample")
    return np.interp(record.t, record.t[ok], v[ok])


@one_blas_thread()                  # a Jacobian of some thousand rows by 21: BLAS's threads only lose time
def calibrate(record: Record, params: Parameters, *, sample_rate: float | None = None,
              discretization: str = "tustin", design_mass: float | None = None, magnet: str = "nonlinear",
              gain_tolerance: float = 0.02, offset_std: tuple[float, float] = (5e-6, 0.01),
              noise: str | tuple[float, float] = "auto", segment: float = 0.25,
              band: tuple[float, float] | None = None, gravity: float = 9.81) -> Calibration:
    """Estimate the vehicle and the sensor gains from one record (module docstring).

    Parameters
    ----------
    record : Record
        Evenly sampled; gaps ``g1..g4`` [m] and currents ``i1..i4`` [A] as deviations from the
        nominal gap ``c_0`` and the magnets' bias current, accelerations ``a1..a4`` [m/s^2].
        Missing channels leave the quantities that need them undetermined.
    params : Parameters
        The nominal vehicle: the starting point, the controller (``K_p``, ``K_D``, ``tau_D``,
        ``K_sense``, ``K_amp``, ``zeta_amp``, ``f_af``) and, with ``design_mass``, the magnets.
    sample_rate : float or None, [Hz]
        The digital controller's rate when the record comes from a digital loop; None: the
        continuous loop with the Pade delay.
    discretization : str
        The digital PD's discretization (:func:`maglevsim.fidelity.sampled.discrete_pd`).
    design_mass : float, [kg], optional
        The mass the magnets were made for; default ``params.m``.
    magnet : {"nonlinear", "linear", "best"}
        The force law: docs/model.md's nonlinear magnet of the design load, or eq. 2 with
        ``params.K_z``, ``K_i`` held (a record of the linear model; then ``K_z``, ``K_i`` are
        taken as given, not calibrated); "best": both fitted, and the one whose body relation
        leaves the smaller part of the accelerations' power unexplained kept
        (``info["other_law_unexplained"]`` the other's; the nonlinear law where there is no body
        relation to tell them apart, or the linear one cannot be fitted); the linear law's standard
        errors computed only where it is kept.
    gain_tolerance : float, [1]
        The sensors' calibration tolerance (standard deviation of a gain): each accelerometer's
        prior, and the prior that fixes the gaps' and currents' common factor, which a record
        determines only through the force law's curvature (module docstring).
    offset_std : (float, float), [m], [A]
        Standard deviation of a gap and of a current sensor's offset: the statics' error.
    noise : "auto" or (float, float), [m], [A]
        White noise RMS per sample of the gaps and the currents; "auto": from the band above
        the logger's passband (0.47 to 0.5 of the record's rate).
    segment : float, [s]
        Length of the segments of the spectra.
    band : (float, float), [Hz], optional
        Frequencies fitted; default ``(6 / segment, 0.38 x the record's rate)`` (the controller relation of a
        digital loop to a quarter of its rate, the body relation to 150 Hz).
    gravity : float, [m/s^2]

    Returns
    -------
    Calibration

    Raises
    ------
    RecordError
        A record that is not evenly sampled.
    MaglevError
        Nothing at all can be determined (naming what is missing).
    """
    if magnet not in ("nonlinear", "linear", "best"):
        raise MaglevError(f"magnet: expected 'nonlinear', 'linear' or 'best', got {magnet!r}")
    options = dict(sample_rate=sample_rate, discretization=discretization, design_mass=design_mass, gain_tolerance=gain_tolerance, offset_std=offset_std, noise=noise, segment=segment, band=band, gravity=gravity)
    if magnet != "best":
        return _fitted(record, params, magnet=magnet, **options)()
    cal = _fitted(record, params, magnet="nonlinear", **options)()
    mine = cal.info.get("body_unexplained")
    if mine is None:
        return cal
    try:
        linear = _fitted(record, params, magnet="linear", **options)
    except MaglevError:
        return cal
    if linear.unexplained is None:
        return cal
    if linear.unexplained < mine:
        try:
            best, other = linear(), mine
        except MaglevError:
            return cal
    else:
        best, other = cal, linear.unexplained
    return dataclasses.replace(best, info={**best.info, "other_law_unexplained": other})


def _fitted(record: Record, params: Parameters, *, sample_rate, discretization, design_mass, magnet, gain_tolerance,
            offset_std, noise, segment, band, gravity):
    """:func:`calibrate`'s fit with the force law ``magnet``: a callable that makes the
    Calibration (the standard errors, the assembly), its attribute ``unexplained`` the part of
    the accelerations' power the fitted body relation leaves (None without one)."""
    record.require(uniform=True, min_samples=8)
    design_mass = params.m if design_mass is None else float(design_mass)
    forces = _Forces(params, design_mass, gravity, magnet)
    fs = 1.0 / record.dt
    n_per = max(16, int(round(segment * fs)))
    n_seg = record.t.size // n_per
    has = {n: n in record.channels for n in [f"{c}{k}" for c in "gia" for k in _CORNERS]}
    all_gi = all(has[f"g{k}"] and has[f"i{k}"] for k in _CORNERS)
    ctrl = [k for k in _CORNERS if has[f"g{k}"] and has[f"i{k}"]]
    accs = [k for k in _CORNERS if has[f"a{k}"]] if all_gi else []
    data = {n: _filled(record, n) for n in has if has[n]}
    missing: dict[str, str] = {}
    if not ctrl:
        missing["f_amp"] = missing["tau_s"] = "needs the gap and the current of one corner"
    if not all_gi:
        why = "needs the gaps and currents of all four corners (the total magnet force)"
        for n in ("m", "I_xx", "I_yy", "K_z", "K_i") + tuple(f"gain_a{k}" for k in _CORNERS):
            missing.setdefault(n, why)
    elif not accs:
        for n in ("I_xx", "I_yy"):
            missing[n] = "needs an accelerometer"
    for k in _CORNERS:
        for c in "gia":
            if not has[f"{c}{k}"]:
                missing[f"gain_{c}{k}"] = f"channel {c}{k} missing"
    if not ctrl and not all_gi:
        raise MaglevError(f"{record.source}: nothing to calibrate: every quantity needs a gap and a current channel "
                          f"of the same corner (the record has {', '.join(record.names)})")
    fit = None
    if (ctrl or accs) and n_seg >= 8:
        fit = DynamicFit(record, data, params, forces, fs, n_per, ctrl, accs, sample_rate, discretization, noise,
                         band)
        if fit.n_seg < 8:
            fit = None
        elif not fit.excited:
            fit = None
            for n in ("f_amp", "tau_s", "I_xx", "I_yy") + tuple(f"gain_{c}{k}" for c in "gia" for k in _CORNERS):
                missing.setdefault(n, "not determined by this record: the gaps hold only their noise (no excitation)")
    if fit is None and (ctrl or accs):
        for n in ("f_amp", "tau_s", "I_xx", "I_yy") + tuple(f"gain_{c}{k}" for c in "gia" for k in _CORNERS):
            missing.setdefault(n, f"fewer than 8 usable segments of {segment:g} s (a short record, or gaps beyond "
                                  f"half the nominal clearance)")

    # -- the parameter vector, its prior ---------------------------------------------------
    theta0 = np.array([math.log(params.f_amp), params.tau_s * 1e3, math.log(params.m), math.log(params.I_xx),
                       math.log(params.I_yy)] + [0.0] * 16)
    prior_sd = np.array(_PRIOR_SD)
    prior_sd[5:9] = gain_tolerance                  # each accelerometer calibrated to the tolerance
    a_idx = [5 + k - 1 for k in _CORNERS if has[f"a{k}"]]
    gi_idx = [5 + 4 * "agi".index(c) + k - 1 for c in "gi" for k in _CORNERS if has[f"{c}{k}"]]
    sd_common = gain_tolerance / math.sqrt(max(1, len(gi_idx)))
    static_residual = _statics(data, forces, params.c_0, n_per, offset_std, gravity) if all_gi else None

    def centred(th):          # the gaps' and currents' common factor: held at the prior's mean
        th = th.copy()
        if gi_idx:
            th[gi_idx] -= np.mean(th[gi_idx])
        return th

    def prior_residual(th):
        r = (th - theta0) / prior_sd
        return np.append(r, static_residual(centred(th))) if static_residual is not None else r

    lower = np.full(_N, -np.inf)
    lower[1] = 1e-4                                 # the delay [ms] stays positive (0.1 us: none at a logger's rate)
    if fit is not None:
        theta = theta0.copy()
        for rnd in range(3):                        # reweight with the residual spectra, refit
            fit.reweight(centred(theta), per_bin=rnd > 0)
            sol = scipy.optimize.least_squares(lambda th: np.concatenate([fit.residual(centred(th)), prior_residual(th)]),
                                               theta, method="trf", x_scale=prior_sd * 0.05, bounds=(lower, np.inf))
            theta = sol.x
    else:
        sol = scipy.optimize.least_squares(prior_residual, theta0, method="lm")
        theta = sol.x

    def finish() -> Calibration:
        """The Calibration: the information at the fitted vector (the sandwich of the spectra's Fisher
        matrix and the clusters' scores, with the prior), the standard errors, the assembly."""
        if fit is not None:
            A, B, nc = fit.information(centred(theta))
        else:
            A, B, nc = np.zeros((_N, _N)), np.zeros((_N, _N)), 0
        C = np.eye(_N)                                  # d centred / d theta
        if gi_idx:
            C[np.ix_(gi_idx, gi_idx)] -= 1.0 / len(gi_idx)
        A, B = C.T @ A @ C, C.T @ B @ C
        Jp = _jacobian(prior_residual, theta)
        P = Jp.T @ Jp
        Hinv = np.linalg.inv(A + P)
        cov = Hinv @ (B + P) @ Hinv
        var = np.maximum(np.diag(C @ Hinv @ C.T), np.diag(C @ cov @ C.T))
        # a gain is determined when the record fixes it against the others of its kind
        sd_test = np.sqrt(var)
        if len(a_idx) > 1:
            Ca = np.eye(_N)
            Ca[np.ix_(a_idx, a_idx)] -= 1.0 / len(a_idx)
            rel = np.maximum(np.diag(Ca @ C @ Hinv @ C.T @ Ca.T), np.diag(Ca @ C @ cov @ C.T @ Ca.T))
            sd_test[a_idx] = np.sqrt(rel[a_idx] / (1.0 - 1.0 / len(a_idx)))
        # the common factor's spread is the calibration tolerance's; the accelerometers are fixed
        # against the gaps and currents, so it is theirs too
        var[gi_idx + a_idx] += sd_common**2
        sd = np.sqrt(var)
        th = centred(theta)
        n_seg = fit.n_seg if fit is not None else 0
        return _assemble(record, params, th, sd, sd_test, prior_sd, missing, forces, design_mass, gravity, has, A,
                         info={"band_hz": fit.band if fit else None, "segments": n_seg,
                               "body_unexplained": fit.unexplained(th) if fit is not None else None,
                               "segment_s": n_per / fs, "clusters": nc, "magnet": magnet,
                               "loop": "digital" if sample_rate else "continuous", "sample_rate": sample_rate,
                               "design_mass": design_mass, "gain_tolerance": gain_tolerance,
                               "offset_std": tuple(offset_std)})

    finish.unexplained = fit.unexplained(centred(theta)) if fit is not None else None
    return finish


def _statics(data, forces, c_0, n_per, offset_std, gravity):
    """The statics' residual ``(m - m_static(gains)) / sd`` as a function of the parameter vector.

    The weight is the mean magnet force over windows of four segments; windows where a gap
    leaves half the nominal clearance (the law near its singularity, a contact) are left out.
    Its spread: the sensors' offsets through the force's slopes, and the windows' scatter."""
    n_w = 4 * n_per
    n = max(1, data["g1"].size // n_w)
    n_w = min(n_w, data["g1"].size)
    F, P, Q = (np.zeros((n, 4)) for _ in range(3))
    big = np.zeros(n, dtype=bool)
    slopes = []
    for k in _CORNERS:
        g, i = data[f"g{k}"][:n * n_w], data[f"i{k}"][:n * n_w]
        F[:, k - 1], P[:, k - 1], Q[:, k - 1] = (x.reshape(n, n_w).mean(axis=1) for x in forces(g, i))
        big |= np.abs(g).reshape(n, n_w).max(axis=1) > 0.5 * c_0
        slopes.append(forces.slopes(float(np.median(g)), float(np.median(i))))
    ok = ~big if (~big).any() else np.ones(n, dtype=bool)
    scatter = np.var(F[ok].sum(axis=1), ddof=1) / ok.sum() if ok.sum() >= 2 else 0.0
    F, P, Q = F[ok].mean(axis=0), P[ok].mean(axis=0), Q[ok].mean(axis=0)
    slopes = np.array(slopes)
    sd = math.sqrt(np.sum(slopes[:, 0] ** 2 * offset_std[0] ** 2 + slopes[:, 1] ** 2 * offset_std[1] ** 2)
                   + scatter) / gravity

    def residual(th):
        eg, ei = np.exp(-th[9:13]) - 1.0, np.exp(-th[13:17]) - 1.0
        return (math.exp(th[2]) - np.sum(F + eg * P + ei * Q) / gravity) / sd
    return residual


def _jacobian(fun, x, h=1e-6):
    f0 = fun(x)
    J = np.empty((f0.size, x.size))
    for p in range(x.size):
        d = np.zeros_like(x)
        d[p] = h
        J[:, p] = (fun(x + d) - fun(x - d)) / (2 * h)
    return J


def _assemble(record, params, theta, sd, sd_test, prior_sd, missing, forces, design_mass, gravity, has, A, info):
    """The Calibration from the fitted vector: values, the undetermined, the new parameters."""
    values: dict[str, tuple[float, float, str]] = {}
    undetermined: list[tuple[str, str]] = []
    for p, name in enumerate(_NAMES):
        if name in missing:
            undetermined.append((name, missing[name]))
            continue
        if sd_test[p] > PRIOR_FRACTION * prior_sd[p]:
            undetermined.append((name, f"not determined by this record: its spread is {sd_test[p] / prior_sd[p]:.0%} of "
                                       f"the prior's (no excitation of it, or confounded)"))
            continue
        if name == "tau_s":
            values[name] = (theta[p] * 1e-3, sd[p] * 1e-3, "s")
        else:
            v = math.exp(theta[p])
            values[name] = (v, v * sd[p], _UNITS.get(name, "1"))
    if "m" in values and forces.kind == "nonlinear":
        m, s_m = values["m"][:2]
        K = lambda mm: _operating_point(params, mm, design_mass, gravity)
        (Kz, Ki), (Kz2, Ki2) = K(m), K(m * (1 + 1e-4))
        values["K_z"] = (Kz, abs(Kz2 - Kz) / (1e-4 * m) * s_m, "N/m")
        values["K_i"] = (Ki, abs(Ki2 - Ki) / (1e-4 * m) * s_m, "N/A")
    elif "m" not in values:
        for n in ("K_z", "K_i"):
            undetermined.append((n, missing.get(n, "follows the carried mass, which is not determined")))
    elif forces.kind == "linear":
        info = {**info, "assumed": {"K_z": params.K_z, "K_i": params.K_i}}
        for n in ("K_z", "K_i"):
            undetermined.append((n, "taken as told: with eq. 2's linear law the slopes do not follow the mass"))
    if not values:
        raise MaglevError(f"{record.source}: the record determines nothing: "
                          + "; ".join(f"{n}: {r}" for n, r in undetermined[:3]))
    gains = {name[5:]: v[0] for name, v in values.items() if name.startswith("gain_")}
    if any(f"gain_{c}{k}" in values for c in "gia" for k in _CORNERS):
        undetermined.append(("gain scale", "a common factor of the gap and current gains changes no relation of the "
                                           "record but through the force law's exact curvature: the gains are relative "
                                           f"to the prior of a {info['gain_tolerance']:.1%} calibration tolerance"))
    changes = {k: values[k][0] for k in ("m", "I_xx", "I_yy", "K_z", "K_i", "f_amp", "tau_s") if k in values}
    w, V = np.linalg.eigh(A) if np.any(A) else (np.zeros(1), np.eye(_N)[:, :1])
    weak, names = V[:, 0], _NAMES + ["force_scale", "jump_scale_heave", "jump_scale_roll", "jump_scale_pitch"]
    info = {**info, "fisher_condition": float(w[-1] / w[0]) if w[0] > 0 else math.inf,
            "weakest_direction": {names[p]: round(float(weak[p]), 3) for p in np.argsort(-np.abs(weak))[:4]}}
    return Calibration(params.replace(**changes), gains, values, tuple(undetermined), info)


def _operating_point(params: Parameters, m: float, design_mass: float, gravity: float) -> tuple[float, float]:
    """K_z, K_i linearized at the PD loop's own equilibrium with mass ``m`` (docs/model.md)."""
    g, i = pd_equilibrium(params.replace(m=m), design_mass, gravity=gravity)
    law = magnet_law(params.replace(m=design_mass), warn=False, gravity=gravity)
    L = m * gravity / 4.0
    return -2.0 * L / (law.gap_eq + g), 2.0 * L / (law.I_b + i)
