"""What an identification returns: one estimate per free quantity, and the whole result."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from .. import __version__
from ..parameters import Parameters
from ..scenario import Scenario
from ..units import DIMENSIONS
from .quantities import FreeQuantity

__all__ = ["QuantityEstimate", "Identification"]


@dataclass(frozen=True)
class QuantityEstimate:
    """One fitted quantity (SI).

    Not to be confused with :class:`maglevsim.monitoring.Estimate` (the joints and profiles of a
    guideway monitoring run).

    Parameters
    ----------
    quantity : FreeQuantity
        What was fitted, its scaling and bounds.
    value : float, [SI unit of the quantity]
        The estimate (the initial value if it was not identifiable).
    std : float or None, [SI unit of the quantity]
        Standard error; None when it was not identifiable.
    ci95 : (float, float) or None, [SI unit of the quantity]
        The 95 % interval (Student's t, linearized, symmetric).
    identifiable : bool
        False if held at its initial value, poorly determined or ended on a bound.
    note : str
        Why not, in words ("" when it is).
    """

    quantity: FreeQuantity
    value: float
    std: float | None
    ci95: tuple[float, float] | None
    identifiable: bool
    note: str = ""

    @property
    def name(self) -> str:
        """The quantity's name, as given."""
        return self.quantity.name

    def to_dict(self) -> dict:
        """The estimate as ``identified.json`` writes it (SI, with the value shown in its unit)."""
        q = self.quantity
        return {"value": self.value, "std": self.std, "ci95": list(self.ci95) if self.ci95 else None,
                "unit": DIMENSIONS[q.kind], "shown": q.show(self.value), "initial": q.initial,
                "bounds": [None if not math.isfinite(b) else b for b in (q.lower, q.upper)],
                "scaling": "log" if q.log else "linear", "identifiable": self.identifiable, "note": self.note}


@dataclass(frozen=True, eq=False)
class Identification:
    """The result of :func:`maglevsim.identification.identify`.

    Parameters
    ----------
    estimates : tuple of QuantityEstimate
        One per free quantity, in the order given.
    correlation : ndarray, shape (p, p)
        Correlations of the estimates (NaN rows for those not identified).
    fit_before, fit_after : dict channel -> float, [%]
        Fit (MATLAB's ``compare``, offsets removed) at the initial values and at the estimates.
    residual_rms : dict channel -> float, [SI unit of the channel]
        RMS residual at the estimates.
    residual_lag1 : dict channel -> float
        Lag-1 autocorrelation of each channel's residual (about 0 for white noise).
    params : Parameters
        The scenario's parameters with the estimates.
    scenario : Scenario
        The scenario with every estimate.
    channels : tuple of str
        The channels fitted.
    dof : int
        Degrees of freedom of the intervals.
    warnings : tuple of str
        The identifiability warnings issued.
    notes : tuple of str
        Remarks on the residuals.
    simulations : int
        Simulated records, in all.
    elapsed : float, [s]
        Wall time of the identification.
    source : str
        The record.
    """

    estimates: tuple[QuantityEstimate, ...]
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

    def __getitem__(self, name: str) -> QuantityEstimate:
        for e in self.estimates:
            if e.name == name:
                return e
        raise KeyError(name)

    def scenario_values(self) -> dict[str, str]:
        """The estimated scenario quantities as ``Scenario.with_values`` takes them (with units)."""
        return {e.name: e.quantity.written(e.value) for e in self.estimates if e.quantity.param is None}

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
