"""Identification: the quantities the paper could not pin down, fitted to a measured record.

Free quantities are named as a parameter (``K_z``, ``I_xx``, ``f_amp``, ...: any key of
:data:`maglevsim.parameters.PARAMETER_SPEC`) or by a dotted path into the scenario file
(``jump.0.height``, ``jump.0.start``, ``jump.0.speed``, ``run.speed``, ``vehicle.sensor_offset``,
``guideway.joint.1.height``, ...). The fit is nonlinear least squares
(:func:`scipy.optimize.least_squares`, trust-region reflective, with bounds)::

    r = [ w_k ((y_k - y_sim,k(theta)) - mean(y_k - y_sim,k(theta))) ]   over channels k, valid samples

each channel centred (its static offset is a nuisance parameter, eliminated) and weighted by
``w_k = 1 / sigma_k``, its noise RMS estimated from the record itself (:func:`noise_level`), so
that every channel counts by its noise. If the residual RMS of a channel then differs from
``sigma_k`` by more than half, the fit is repeated from there with the residual RMS as weights.

Unknowns are scaled for conditioning: a quantity of fixed sign (a parameter, a speed) as
``u = log(x / x_0)``, any other (a jump height or start time) as ``u = (x - x_0) / s`` with ``s``
its initial magnitude (or the run's duration for a time). Jacobians are finite differences in
``u``: forward (step 1e-6) while fitting, central (step 1e-4) for the intervals; the perturbed
cases that share parameters (a scenario quantity's) are simulated as one batch.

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

import dataclasses
import json
import math
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import scipy.optimize
import scipy.stats
import threadpoolctl

from . import __version__
from .errors import InputError, MaglevError, ParameterError, RecordError, ScenarioError
from .io import atomic_write_text
from .loop import closed_loop
from .motion import corner_inputs
from .parameters import PARAMETER_SPEC, Parameters
from .records import Record
from .scenario import Scenario
from .simulate import simulate
from .units import DIMENSIONS, Quantity, parse_quantity
from .validation import fit_percent, time_base

__all__ = ["IdentifiabilityWarning", "FreeQuantity", "Estimate", "Identification", "free_quantity", "identify",
           "write_identification", "identification_summary", "noise_level", "COND_LIMIT", "EFFECT_LIMIT",
           "SCREEN_STEP"]

#: Condition number of the column-normalized Jacobian above which free quantities are collinear.
COND_LIMIT = 1e5
#: Change of the weighted channels, relative to their own variation, per unit change of ``u``
#: (an e-fold change of a parameter) below which a quantity has no effect on the record. The
#: screening's forward differences (step :data:`SCREEN_STEP`) put the simulation's own rounding
#: (about 1e-11 of a signal) at about 1e-9 of it.
EFFECT_LIMIT = 1e-6
#: Step in ``u`` of the screening Jacobian.
SCREEN_STEP = 1e-2
_JUMP_KINDS = {"height": "length", "start": "time", "speed": "speed", "length": "length"}


class IdentifiabilityWarning(UserWarning):
    """A free quantity cannot be determined from the recorded channels (or only poorly)."""


# -- free quantities ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FreeQuantity:
    """A quantity to fit, its scaling and bounds (SI).

    Attributes
    ----------
    name : str
        As given: a parameter key or a dotted scenario path.
    kind : str
        A key of :data:`maglevsim.units.DIMENSIONS`.
    unit : str
        Unit to show it in (a parameter file's, or as written in the scenario).
    initial, lower, upper : float
        SI; ``lower < initial < upper`` (bounds may be infinite).
    log : bool
        Scaled as ``log(x / initial)`` (a quantity of fixed sign), else ``(x - initial) / scale``.
    scale : float
    param : str or None
        The parameter it sets, if any.
    jump : tuple (int, str) or None
        ``(index, attribute)`` of the scenario's jump it sets, if any.
    """

    name: str
    kind: str
    unit: str
    initial: float
    lower: float
    upper: float
    log: bool
    scale: float = 1.0
    param: str | None = None
    jump: tuple[int, str] | None = None

    def to_u(self, x: float) -> float:
        if self.log:
            r = x / self.initial
            return math.log(r) if r > 0 else -math.inf
        return (x - self.initial) / self.scale

    def from_u(self, u: float) -> float:
        return self.initial * math.exp(u) if self.log else self.initial + self.scale * u

    def dx_du(self, u: float) -> float:
        return self.from_u(u) if self.log else self.scale

    def show(self, x: float | None) -> str:
        """``x`` in the display unit, as ``"<number> <unit>"``."""
        if x is None or not math.isfinite(x):
            return "n/a" if x is None else str(x)
        return _show(x, self.unit, self.kind)


def _show(x: float, unit: str, kind: str, digits: int = 5) -> str:
    mag = float(Quantity(x, DIMENSIONS[kind]).to(unit).magnitude) if unit else x
    return f"{mag:.{digits}g} {unit}".strip()


def _display_unit(key: str) -> str:
    unit = PARAMETER_SPEC[key][1]
    return {"V/V": "", "V*s/V": "s"}.get(unit, unit)


def _written_unit(raw: object, kind: str) -> str:
    """The unit a scenario value is written in (``"1 mm"`` -> ``"mm"``), or the SI unit."""
    if isinstance(raw, str):
        try:
            q = Quantity(raw.strip())
            if isinstance(q, Quantity) and not q.unitless:
                return format(q.units, "~").replace(" ", "")
        except Exception:
            pass
    return DIMENSIONS[kind]


def _kind_of(raw: object) -> str | None:
    if not isinstance(raw, str):
        return None
    try:
        q = Quantity(raw.strip())
    except Exception:
        return None
    if not isinstance(q, Quantity):
        return "dimensionless"
    for kind, unit in DIMENSIONS.items():
        if kind in ("psd_length",):
            continue
        if q.dimensionality == Quantity(1.0, unit).dimensionality:
            return kind
    return None


def _parse_bound(name: str, text: object, kind: str) -> float | None:
    if text is None or (isinstance(text, str) and not text.strip()):
        return None
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        return float(text)
    return parse_quantity(f"bounds of {name}", text, kind, error=InputError)


def free_quantity(scenario: Scenario, name: str, bounds: tuple | None = None) -> FreeQuantity:
    """Resolve a free quantity's name against a scenario: kind, initial value, scaling and bounds.

    Parameters
    ----------
    scenario : Scenario
    name : str
        A parameter key (``"K_z"``, also as ``"vehicle.K_z"``) or a dotted path (``"jump.0.start"``).
    bounds : (lower, upper), optional
        SI numbers or strings with units; None for a default side. Defaults: a factor of 10
        either way for a parameter, a jump's speed or length; ``[-max(c_0, 2 |h|), +max(...)]``
        for a jump height; ``[0, duration]`` for a jump start; unbounded otherwise.
    """
    where = scenario.where
    key = name[len("vehicle."):] if name.startswith("vehicle.") and name[len("vehicle."):] in PARAMETER_SPEC else name
    if key in PARAMETER_SPEC:
        kind = PARAMETER_SPEC[key][0]
        x0 = float(getattr(scenario.params, key))
        q = FreeQuantity(name, kind, _display_unit(key), x0, -math.inf, math.inf, x0 != 0, abs(x0) or 1.0, param=key)
        lo, hi = (x0 / 10, x0 * 10) if x0 > 0 else (x0 * 10, x0 / 10)
        if x0 == 0:
            lo, hi = -math.inf, math.inf
    else:
        parts = name.split(".")
        jump = None
        if len(parts) == 3 and parts[0] == "jump" and parts[2] in _JUMP_KINDS:
            try:
                i = int(parts[1])
            except ValueError:
                raise ScenarioError(f"{where}: {name}: {parts[1]!r} is not an index into the jumps") from None
            if not 0 <= i < len(scenario.jumps):
                raise ScenarioError(f"{where}: {name}: no jump {i}; the scenario has {len(scenario.jumps)}")
            jump = (i, parts[2])
            kind = _JUMP_KINDS[parts[2]]
            x0 = float(getattr(scenario.jumps[i], parts[2]))
            raw = scenario.value(name) if parts[2] != "length" or _has(scenario, name) else f"{x0!r} m"
        else:
            if "." not in name:
                raise ScenarioError(f"{where}: {name}: not a parameter ({', '.join(PARAMETER_SPEC)}) nor a dotted "
                                    f"path into the scenario such as jump.0.height")
            raw = scenario.value(name)
            kind = _kind_of(raw)
            if kind is None:
                raise ScenarioError(f"{where}: {name}: expected a quantity with a unit to fit, got {raw!r}")
            x0 = parse_quantity(name, raw, kind, error=ScenarioError, where=where)
        unit = _written_unit(raw, kind)
        if jump is not None and jump[1] == "height":
            m = max(scenario.params.c_0, 2 * abs(x0))
            q = FreeQuantity(name, kind, unit, x0, -m, m, False, abs(x0) or scenario.params.c_0, jump=jump)
            lo, hi = -m, m
        elif jump is not None and jump[1] == "start":
            q = FreeQuantity(name, kind, unit, x0, 0.0, scenario.duration, False, scenario.duration, jump=jump)
            lo, hi = 0.0, scenario.duration
        elif jump is not None or (kind == "speed" and x0 > 0):
            q = FreeQuantity(name, kind, unit, x0, x0 / 10, x0 * 10, True, abs(x0), jump=jump)
            lo, hi = x0 / 10, x0 * 10
        else:
            q = FreeQuantity(name, kind, unit, x0, -math.inf, math.inf, False, abs(x0) or 1.0)
            lo, hi = -math.inf, math.inf
    if bounds is not None:
        if len(bounds) != 2:
            raise InputError(f"bounds of {name}: expected (lower, upper), got {bounds!r}")
        b_lo, b_hi = _parse_bound(name, bounds[0], q.kind), _parse_bound(name, bounds[1], q.kind)
        lo = lo if b_lo is None else b_lo
        hi = hi if b_hi is None else b_hi
    if not lo < q.initial < hi:
        raise InputError(f"bounds of {name}: the initial value {q.show(q.initial)} is not inside "
                         f"[{q.show(lo)}, {q.show(hi)}]")
    if q.log:           # a quantity of fixed sign: a bound across zero means none on that side
        lo, hi = (max(lo, 0.0), hi) if q.initial > 0 else (lo, min(hi, 0.0))
    return dataclasses.replace(q, lower=lo, upper=hi)


def _has(scenario: Scenario, path: str) -> bool:
    try:
        scenario.value(path)
        return True
    except ScenarioError:
        return False


# -- the model ---------------------------------------------------------------------------------------------
class _Failed(Exception):
    pass


class _Model:
    """The record's channels as the model predicts them, for values of the free quantities."""

    def __init__(self, scenario: Scenario, free: Sequence[FreeQuantity], names: Sequence[str], t_eval: np.ndarray):
        self.scenario, self.free, self.names = scenario, list(free), list(names)
        self.t = scenario.time()
        self.generic = [q for q in free if q.param is None and q.jump is None]
        self.static = None
        if not self.generic and not any(q.param == "l_v" for q in free):
            inp = corner_inputs(scenario.guideway, scenario.motion, self.t, scenario.params.l_v,
                                scenario.sensor_offset, ())
            self.static = (inp.h, inp.hs)
        # linear interpolation from the simulation's grid onto the record's time base
        idx = np.clip(np.searchsorted(self.t, t_eval, side="right") - 1, 0, self.t.size - 2)
        w = (t_eval - self.t[idx]) / (self.t[idx + 1] - self.t[idx])
        self.idx, self.w = idx, np.clip(w, 0.0, 1.0)
        # the record on the simulation's own samples (the usual case): no interpolation
        self.rows = np.searchsorted(self.t, t_eval) if np.all(np.isin(t_eval, self.t)) else None
        self.outputs = sorted({(f"c{n[1]}" if n[0] == "g" else n) for n in names})
        self.simulations = 0

    def _case(self, x: np.ndarray):
        sc = self.scenario
        if self.generic:
            try:
                sc = sc.with_values({q.name: f"{Quantity(v, DIMENSIONS[q.kind]).to(q.unit).magnitude!r} {q.unit}"
                                     for q, v in zip(self.free, x) if q.param is None and q.jump is None})
            except MaglevError:
                raise _Failed from None
        changes = {q.param: float(v) for q, v in zip(self.free, x) if q.param is not None}
        try:
            params = sc.params.replace(**changes) if changes else sc.params
        except ParameterError:
            raise _Failed from None
        jumps = list(sc.jumps)
        for q, v in zip(self.free, x):
            if q.jump is not None:
                i, attr = q.jump
                jumps[i] = dataclasses.replace(jumps[i], **{attr: float(v)})
        try:
            if self.static is not None:
                h, hs = self.static[0].copy(), self.static[1].copy()
                for j in jumps:
                    hj = j.inputs(self.t)
                    h += hj
                    hs += hj
            else:
                inp = corner_inputs(sc.guideway, sc.motion, self.t, params.l_v, sc.sensor_offset, jumps)
                h, hs = inp.h, inp.hs
        except MaglevError:
            raise _Failed from None
        return params, h, hs

    def predict(self, X: np.ndarray) -> list[np.ndarray | None]:
        """Predicted channels (n_eval, C) for each row of ``X`` (SI values); None where the model fails
        (an unstable loop, a value the scenario refuses)."""
        out: list[np.ndarray | None] = [None] * len(X)
        groups: dict[tuple, list] = {}
        for b, x in enumerate(X):
            try:
                params, h, hs = self._case(x)
            except _Failed:
                continue
            key = tuple(getattr(params, f.name) for f in dataclasses.fields(params))
            groups.setdefault(key, [params, []])[1].append((b, h, hs))
        for params, cases in groups.values():
            separate = any(not np.array_equal(h, hs) for _, h, hs in cases)
            try:
                sys = closed_loop(params, separate_sensor_input=separate, on_unstable="ignore")
            except MaglevError:
                continue
            if not sys.is_stable():
                continue
            U = np.stack([np.hstack([h, hs]) if separate else h for _, h, hs in cases])
            x0 = np.linalg.solve(sys.A, -sys.B @ U[:, 0, :].T).T       # steady state at t = 0 (run_scenario)
            res = simulate(sys, self.t, U, hold="foh", x0=x0 if np.any(U[:, 0, :]) else None, outputs=self.outputs)
            self.simulations += len(cases)
            for j, (b, h, hs) in enumerate(cases):
                cols = []
                for n in self.names:
                    k = int(n[1])
                    y = res.y[j, :, self.outputs.index(f"c{k}" if n[0] == "g" else n)]
                    if n[0] == "g":
                        y = y + hs[:, k - 1]
                    cols.append(y[self.rows] if self.rows is not None
                                else y[self.idx] * (1 - self.w) + y[self.idx + 1] * self.w)
                out[b] = np.column_stack(cols)
        return out


# -- results ---------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Estimate:
    """One fitted quantity (SI).

    Attributes
    ----------
    quantity : FreeQuantity
    value : float
    std : float or None
        Standard error; None when it was not identifiable.
    ci95 : (float, float) or None
    identifiable : bool
    note : str
    """

    quantity: FreeQuantity
    value: float
    std: float | None
    ci95: tuple[float, float] | None
    identifiable: bool
    note: str = ""

    @property
    def name(self) -> str:
        return self.quantity.name

    def to_dict(self) -> dict:
        q = self.quantity
        return {"value": self.value, "std": self.std, "ci95": list(self.ci95) if self.ci95 else None,
                "unit": DIMENSIONS[q.kind], "shown": q.show(self.value), "initial": q.initial,
                "bounds": [None if not math.isfinite(b) else b for b in (q.lower, q.upper)],
                "scaling": "log" if q.log else "linear", "identifiable": self.identifiable, "note": self.note}


@dataclass(frozen=True, eq=False)
class Identification:
    """The result of :func:`identify`.

    Attributes
    ----------
    estimates : tuple of Estimate
    correlation : ndarray, shape (p, p)
        Correlations of the estimates (NaN rows for those not identified).
    fit_before, fit_after : dict channel -> float, [%]
        Fit (MATLAB's ``compare``, offsets removed) at the initial values and at the estimates.
    residual_rms : dict channel -> float
        RMS residual at the estimates, SI units of the channel.
    residual_lag1 : dict channel -> float
        Lag-1 autocorrelation of each channel's residual (about 0 for white noise).
    params : Parameters
        The scenario's parameters with the estimates.
    scenario : Scenario
        The scenario with every estimate.
    channels : tuple of str
        The channels fitted.
    dof : int
    warnings : tuple of str
    notes : tuple of str
    simulations : int
        Simulated records, in all.
    elapsed : float, [s]
    source : str
        The record.
    """

    estimates: tuple[Estimate, ...]
    correlation: np.ndarray
    fit_before: Mapping[str, float]
    fit_after: Mapping[str, float]
    residual_rms: Mapping[str, float]
    residual_lag1: Mapping[str, float]
    params: Parameters
    scenario: Scenario
    channels: tuple[str, ...]
    dof: int
    warnings: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    simulations: int = 0
    elapsed: float = 0.0
    source: str = ""

    def __getitem__(self, name: str) -> Estimate:
        for e in self.estimates:
            if e.name == name:
                return e
        raise KeyError(name)

    def scenario_values(self) -> dict[str, str]:
        """The estimated scenario quantities as ``Scenario.with_values`` takes them (with units)."""
        return {e.name: _with_unit(e.value, e.quantity) for e in self.estimates if e.quantity.param is None}

    def to_json(self) -> dict:
        """The content of ``identified.json``."""
        clean = lambda v: None if v is None or not math.isfinite(v) else float(v)  # noqa: E731
        names = [e.name for e in self.estimates]
        return {
            "maglevsim_version": __version__,
            "record": self.source,
            "scenario": self.scenario.where,
            "channels": list(self.channels),
            "estimates": {e.name: e.to_dict() for e in self.estimates},
            "interval": f"95 % interval, Student's t with {self.dof} degrees of freedom, from the Jacobian and the "
                        f"residual variance (linearized, symmetric)",
            "correlations": {"names": names, "matrix": [[clean(v) for v in row] for row in self.correlation]},
            "fit_before": {k: clean(v) for k, v in self.fit_before.items()},
            "fit_after": {k: clean(v) for k, v in self.fit_after.items()},
            "residual_rms": {k: clean(v) for k, v in self.residual_rms.items()},
            "residual_lag1_autocorrelation": {k: clean(v) for k, v in self.residual_lag1.items()},
            "dof": self.dof,
            "warnings": list(self.warnings),
            "notes": list(self.notes),
            "scenario_values": self.scenario_values(),
            "parameters": self.params.to_mapping(),
            "simulations": self.simulations,
            "elapsed_s": self.elapsed,
        }


# -- the fit ---------------------------------------------------------------------------------------------------
def noise_level(y: np.ndarray) -> float:
    """Robust estimate of the white-noise RMS of a record channel, from its second differences.

    ``1.4826 median(|y[k+1] - 2 y[k] + y[k-1]|) / sqrt(6)``: for white noise of RMS ``sigma`` on a
    signal smooth at the sampling rate, the second difference has RMS ``sqrt(6) sigma``; the
    median ignores the few samples of a fast transient. NaN samples are left out.
    """
    y = np.asarray(y, dtype=float)
    d2 = y[2:] - 2 * y[1:-1] + y[:-2]
    d2 = d2[np.isfinite(d2)]
    return float(1.4826 * np.median(np.abs(d2)) / math.sqrt(6.0)) if d2.size else 0.0


class _Problem:
    """Weighted, centred residuals of the record against the model, in the scaled unknowns."""

    def __init__(self, model: _Model, qs: Sequence[FreeQuantity], Y: np.ndarray):
        self.model, self.qs, self.Y = model, list(qs), Y
        self.valid = np.isfinite(Y)
        self.active = list(range(len(qs)))
        spread = np.nanstd(Y, axis=0)
        self.sigma = np.maximum([noise_level(Y[:, c]) for c in range(Y.shape[1])], 1e-6 * spread)
        self.penalty = None

    @property
    def n(self) -> int:
        return int(self.valid.sum())

    def x_of(self, u_act: np.ndarray) -> np.ndarray:
        u = np.zeros(len(self.qs))
        u[self.active] = u_act
        return np.array([q.from_u(v) for q, v in zip(self.qs, u)])

    def errors(self, pred: np.ndarray) -> np.ndarray:
        """``Y - pred`` centred channel by channel over the valid samples (the offsets), 0 elsewhere."""
        E = np.where(self.valid, self.Y - pred, 0.0)
        mean = E.sum(axis=0) / self.valid.sum(axis=0)
        return np.where(self.valid, E - mean, 0.0)

    def predict(self, u_act: np.ndarray) -> np.ndarray | None:
        return self.model.predict(self.x_of(u_act)[None, :])[0]

    def batch(self, us: Sequence[np.ndarray]) -> list[np.ndarray | None]:
        preds = self.model.predict(np.array([self.x_of(u) for u in us]))
        return [None if pr is None else (self.errors(pr) / self.sigma)[self.valid] for pr in preds]

    def residual(self, u_act: np.ndarray) -> np.ndarray:
        r = self.batch([u_act])[0]
        if r is None:              # an unstable loop or a refused value: far worse than any fit
            return np.full(self.n, self.penalty)
        return r

    def jacobian(self, u_act: np.ndarray, r0: np.ndarray | None = None, *, central: bool = False,
                 step: float | None = None) -> np.ndarray:
        """Finite differences in ``u`` (forward, step 1e-6; central, step 1e-4 by default), one batch."""
        if r0 is None:
            r0 = self.residual(u_act)
        step = step if step is not None else (1e-4 if central else 1e-6)
        signs = (1.0, -1.0) if central else (1.0,)
        us = []
        for i in range(u_act.size):
            for sgn in signs:
                v = u_act.copy()
                v[i] += sgn * step
                us.append(v)
        rs = self.batch(us)
        J = np.zeros((r0.size, u_act.size))
        for i in range(u_act.size):
            rp = rs[len(signs) * i]
            rm = rs[2 * i + 1] if central else r0
            if rp is not None and rm is not None:
                J[:, i] = (rp - rm) / (step * len(signs))
            elif rp is not None:
                J[:, i] = (rp - r0) / step
            elif rm is not None:
                J[:, i] = (r0 - rm) / step
        return J


def _screen(J0: np.ndarray, signal: float, qs: Sequence[FreeQuantity], shown: str, warn) -> dict[int, str]:
    """Quantities that cannot be determined: no effect, or collinear with others (module docstring).

    ``signal`` is the norm of the weighted, centred record: a quantity's effect is the norm of its
    column of ``J0`` relative to it.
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


def identify(record: Record, scenario: Scenario, free: Sequence[str], *,
             bounds: Mapping[str, tuple] | None = None, channels: Sequence[str] | None = None,
             max_nfev: int = 100) -> Identification:
    """Fit free quantities of a scenario to a measured record.

    Parameters
    ----------
    record : Record
        Channels ``g1..a4``; its time axis is the scenario's (no shift is applied: free
        ``jump.N.start`` to fit the timing of a jump).
    scenario : Scenario
        The run the record was made in; its values are the initial guesses.
    free : sequence of str
        Names of the quantities to fit (see the module docstring).
    bounds : dict name -> (lower, upper), optional
        SI numbers or strings with units; None for a default side (:func:`free_quantity`).
    channels : sequence of str, optional
        Channels to fit; default all of the record's.
    max_nfev : int
        Most residual evaluations of each fit.

    Returns
    -------
    Identification

    Warns
    -----
    IdentifiabilityWarning
        For each quantity that cannot be determined from the channels (held at its initial
        value), is poorly determined, or ends on a bound.
    """
    started = time.perf_counter()
    free = list(dict.fromkeys(free))
    if not free:
        raise InputError("free: expected at least one quantity to fit")
    bounds = dict(bounds or {})
    for k in bounds:
        if k not in free:
            raise InputError(f"bounds: {k!r} is not a free quantity (free: {', '.join(free)})")
    qs = [free_quantity(scenario, n, bounds.get(n)) for n in free]
    names = record.select(channels)
    base = time_base(record, scenario.duration, names)
    Y = np.column_stack([base.data[n] for n in names])
    for c, n in enumerate(names):
        v = Y[np.isfinite(Y[:, c]), c]
        if v.size < 3 or np.std(v) == 0:
            raise RecordError(f"{record.source}: {n}: no variation to fit (constant or missing)")
    messages: list[str] = []

    def warn(text: str) -> None:
        messages.append(text)
        warnings.warn(text, IdentifiabilityWarning, stacklevel=3)

    with threadpoolctl.threadpool_limits(1, user_api="blas"):     # small matrices: one BLAS thread is fastest
        prob = _Problem(_Model(scenario, qs, names, base.t), qs, Y)
        p, C, n_obs = len(qs), len(names), prob.n
        pred0 = prob.predict(np.zeros(p))
        if pred0 is None:
            raise ScenarioError(f"{scenario.where}: the closed loop at the initial values is unstable or refused")
        fit_before = _fits(Y, pred0, prob.valid, names)
        r0 = (prob.errors(pred0) / prob.sigma)[prob.valid]
        prob.penalty = 1e3 * (math.sqrt(float(np.mean(r0 ** 2))) + 1.0)
        signal = float(np.linalg.norm((prob.errors(np.zeros_like(Y)) / prob.sigma)[prob.valid]))
        J0 = prob.jacobian(np.zeros(p), r0, step=SCREEN_STEP)
        status = _screen(J0, signal, qs, ", ".join(names), warn)
        keep = [i for i in range(p) if i not in status]
        prob.active = keep
        # u grows with |x|: for a negative quantity the lower bound of x is the upper one of u
        ends = np.array([sorted((qs[i].to_u(qs[i].lower), qs[i].to_u(qs[i].upper))) for i in keep]).reshape(-1, 2)
        lo, hi = ends[:, 0], ends[:, 1]
        u_fit = np.zeros(len(keep))
        if keep:
            for _ in range(2):
                sol = scipy.optimize.least_squares(prob.residual, u_fit, jac=lambda u: prob.jacobian(u),
                                                   bounds=(lo, hi), x_scale=1.0, method="trf", ftol=1e-9,
                                                   xtol=1e-9, gtol=1e-9, max_nfev=max_nfev)
                u_fit = sol.x
                rms = np.sqrt((prob.errors(prob.predict(u_fit)) ** 2).sum(axis=0) / prob.valid.sum(axis=0))
                ratio = rms / prob.sigma
                if np.all((ratio > 2 / 3) & (ratio < 1.5)):
                    break
                # the noise estimate was off: weigh by the residual instead and fit again from here
                prob.sigma = np.maximum(rms, 1e-6 * np.nanstd(Y, axis=0))
        x_hat = prob.x_of(u_fit)
        pred = prob.predict(u_fit)
        E = prob.errors(pred)
        J = prob.jacobian(u_fit, central=True) if keep else np.zeros((n_obs, 0))
    fit_after = _fits(Y, pred, prob.valid, names)
    counts = prob.valid.sum(axis=0)
    resid_rms = {n: float(np.sqrt((E[:, c] ** 2).sum() / counts[c])) for c, n in enumerate(names)}
    lag1 = {}
    for c, n in enumerate(names):
        e = E[prob.valid[:, c], c]
        lag1[n] = float(np.dot(e[1:], e[:-1]) / np.dot(e, e)) if e.size > 2 and np.dot(e, e) > 0 else float("nan")

    # -- uncertainty: sandwich covariance with each channel's residual variance ----------------------------
    dof = n_obs - len(keep) - C
    if dof < 1:
        raise RecordError(f"{record.source}: {n_obs} samples are too few to fit {len(keep)} quantities and {C} "
                          f"offsets")
    cov_x = np.full((p, p), np.nan)
    std: dict[int, float] = {}
    if keep:
        col = np.broadcast_to(np.arange(C), prob.valid.shape)[prob.valid]     # channel of each residual
        var = (np.array([resid_rms[n] for n in names]) / prob.sigma) ** 2 * n_obs / dof
        _, s, Vt = np.linalg.svd(J, full_matrices=False)
        if s[-1] > 1e-14 * s[0]:
            A = (Vt.T / s ** 2) @ Vt                                              # (J^T J)^-1
            cov_u = A @ (J.T * var[col]) @ J @ A
        else:                                                                    # singular: no interval
            cov_u = np.full((len(keep), len(keep)), np.inf)
        D = np.array([qs[i].dx_du(u) for i, u in zip(keep, u_fit)])
        cov_k = cov_u * np.outer(D, D)
        for a, i in enumerate(keep):
            std[i] = float(math.sqrt(cov_k[a, a])) if math.isfinite(cov_k[a, a]) else math.inf
            for b, j in enumerate(keep):
                cov_x[i, j] = cov_k[a, b]
        sn = np.linalg.svd(J / np.maximum(np.linalg.norm(J, axis=0), 1e-300), compute_uv=False)
        cond = sn[0] / sn[-1] if sn[-1] > 0 else math.inf
        if cond > COND_LIMIT:
            warn(f"the fitted quantities {', '.join(qs[i].name for i in keep)} are nearly collinear at the estimates "
                 f"(condition number {cond:.2g} of the scaled Jacobian): treat their values with caution")
    tq = float(scipy.stats.t.ppf(0.975, dof))
    estimates = []
    for i, q in enumerate(qs):
        if i in status:
            reason = ("it has no effect on the recorded channels" if status[i] == "no effect"
                      else "only a combination with other free quantities is determined")
            estimates.append(Estimate(q, q.initial, None, None, False,
                                      f"not identifiable: {reason}; held at its initial value"))
            continue
        a = keep.index(i)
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
        estimates.append(Estimate(q, x, sd, ci, ok, note))
    sd_all = np.sqrt(np.diag(cov_x))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov_x / np.outer(sd_all, sd_all)
    notes = []
    correlated = [n for n, v in lag1.items() if v > 0.5]
    if correlated:
        notes.append(f"the residuals of {', '.join(correlated)} are correlated from sample to sample (lag-1 "
                     f"autocorrelation above 0.5): model error or coloured noise, so the intervals are too narrow")
    values = {e.name: e.value for e in estimates}
    changes = {q.param: values[q.name] for q in qs if q.param is not None}
    params = scenario.params.replace(**changes) if changes else scenario.params
    written = params.to_mapping()
    fitted = scenario.with_values({**{q.name: _with_unit(values[q.name], q) for q in qs if q.param is None},
                                   **{f"vehicle.{k}": written[k] for k in changes}})
    return Identification(tuple(estimates), corr, fit_before, fit_after, resid_rms, lag1, params, fitted,
                          tuple(names), dof, tuple(messages), tuple(notes), prob.model.simulations,
                          time.perf_counter() - started, record.source)


def _fits(Y: np.ndarray, pred: np.ndarray, valid: np.ndarray, names: Sequence[str]) -> dict[str, float]:
    """Fit [%] of each channel, its offset removed (as :func:`maglevsim.validation.channel_fit`)."""
    out = {}
    for c, n in enumerate(names):
        m = valid[:, c]
        offset = float(np.mean(Y[m, c] - pred[m, c]))
        out[n] = fit_percent(Y[:, c] - offset, pred[:, c], m)
    return out


def _with_unit(x: float, q: FreeQuantity) -> str:
    mag = float(Quantity(x, DIMENSIONS[q.kind]).to(q.unit).magnitude) if q.unit else x
    return f"{mag!r} {q.unit}".strip()


# -- text and files ----------------------------------------------------------------------------------------------
def identification_summary(ident: Identification) -> str:
    """The terminal summary: a table of estimates, then the fits before and after."""
    head = ("quantity", "initial", "estimate", "std", "95 % interval", "")
    rows = []
    for e in ident.estimates:
        q = e.quantity
        if e.std is None:
            rows.append((e.name, q.show(q.initial), "not identifiable", "-", "-", "held at initial value"))
            continue
        ci = f"[{q.show(e.ci95[0])}, {q.show(e.ci95[1])}]"
        rows.append((e.name, q.show(q.initial), q.show(e.value), q.show(e.std), ci, e.note.split(":")[0]))
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    line = lambda cells: "  ".join(c.ljust(w) for c, w in zip(cells, widths)).rstrip()  # noqa: E731
    lines = [line(head), "-" * (sum(widths) + 2 * (len(widths) - 1)), *(line(r) for r in rows)]
    lines.append("fit before -> after [%]: " + ", ".join(
        f"{n} {ident.fit_before[n]:.2f} -> {ident.fit_after[n]:.2f}" for n in ident.channels))
    lines.append(f"{ident.simulations} simulations in {ident.elapsed:.2f} s; intervals: Student's t, {ident.dof} "
                 f"degrees of freedom")
    return "\n".join(lines)


def _scenario_file(ident: Identification) -> str:
    """The scenario with the estimates, its vehicle from ``params.toml`` beside it, file names absolute."""
    import tomli_w

    sc = ident.scenario
    data = sc.to_dict()
    vehicle = {k: v for k, v in data.get("vehicle", {}).items() if k not in PARAMETER_SPEC and k != "params"}
    data["vehicle"] = {"params": "params.toml", **vehicle}
    g = data.get("guideway", {})
    measured = g.get("measured")
    for m in ([measured] if isinstance(measured, dict) else measured or []):
        if isinstance(m, dict) and isinstance(m.get("file"), str):
            m["file"] = str((sc.base_dir / m["file"]).resolve())
    head = (f"# maglevsim scenario with the quantities identified from {ident.source}\n"
            f"# (maglevsim identify; the vehicle's parameters are in params.toml beside this file)\n\n")
    return head + tomli_w.dumps(data)


def write_identification(ident: Identification, out: str | Path) -> list[Path]:
    """Write ``identified.json``, ``params.toml`` and ``scenario.toml`` into ``out``, each atomically."""
    out = Path(out)
    text = json.dumps(ident.to_json(), indent=2, allow_nan=False) + "\n"
    scenario_text = _scenario_file(ident)
    ident.params.to_toml(out / "params.toml")
    atomic_write_text(out / "scenario.toml", scenario_text)
    atomic_write_text(out / "identified.json", text)
    return [out / "identified.json", out / "params.toml", out / "scenario.toml"]
