"""Records of one vehicle estimated together: the vehicle's set-up made once, every record on it.

A vehicle's calibration (its mass, inertias, magnets' slopes, amplifier and sensors' gains), the
acquisition chain of its logger and the rail level of the kinematic height fit do not change from
one record of a run to the next; each record estimated alone pays for them again (the calibration's
two force-law fits, the chain's identification and the choice of the rail level: most of a
one-minute record's cost). :func:`estimate_records` makes them once, as
:func:`~.chunked.estimate_chunked` does on a long record's first window, and estimates every
record on them:

- **Set-up, on the first record** (or given, :class:`VehicleSetup`): the vehicle calibrated from
  its first ``calibration_span`` seconds (as :func:`~.estimator.estimate_smoother` does); then, on
  that record's estimate, the acquisition chain identified (or compared with the chain told) and
  the kinematic height fit's rail level and shortest wave chosen (where ``"auto"``).
- **Per record**, each whole, with its own start, speed, noise levels and speed scale: the models,
  the joints and the profile (:func:`~.estimator._estimate`) with the set-up fixed; its
  ``info["setup"]`` names the record (or the estimate file) each part of the set-up came from.

A record after the first is estimated exactly as :func:`~.estimator.estimate_smoother` estimates it
given the set-up's calibration, its chain as ``logger`` and its rail level as
``height_rail_scale`` / ``height_rail_shortest``, less the comparison of the chain told with the
record's transients. :func:`setup_from_estimate` reads a set-up back from an ``estimate.json``, so
that another batch of the same vehicle pays for none of it.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from dataclasses import dataclass
from typing import Iterable, Iterator, Mapping

from ..._threads import one_blas_thread
from ...acquisition import FAMILIES, AnalogLowPass, Chain, chain_from_mapping
from ...errors import InputError, RecordError
from ...parameters import Parameters
from ...records import Record
from ..results import Estimate
from .estimator import LABELS, _calibrated, _estimate, _settings
from .options import SmootherOptions

__all__ = ["VehicleSetup", "estimate_records", "estimate_with_setup", "setup_from_estimate", "CALIBRATED_KEYS"]

#: The vehicle's quantities a calibration replaces in the vehicle told (``Calibration.params``).
CALIBRATED_KEYS = ("m", "I_xx", "I_yy", "K_z", "K_i", "f_amp", "tau_s")


@dataclass(frozen=True)
class VehicleSetup:
    """What the estimates of one vehicle's records share (module docstring).

    Parameters
    ----------
    calibration : Calibration or None
        The vehicle's calibration (:class:`maglevsim.monitoring.Calibration`), or None (not
        calibrated: ``calibrate="off"``, or a record it could not calibrate from).
    apply : bool
        The calibration applied to the records and the vehicle (``calibrate`` ``"auto"``/``"on"``),
        or only reported (``"report"``).
    label : str
        The estimates' method (:data:`~.estimator.LABELS`).
    chain : Chain or None
        The acquisition chain the records are estimated with; None: not yet chosen (the first
        record's estimate chooses it).
    options : SmootherOptions
        The smoother's settings, the kinematic fit's rail level among them once chosen.
    notes : tuple of str
        The calibration's notes, given to every estimate.
    calibration_from, chain_from : str
        The record (or the estimate file) the calibration and the chain came from.
    """

    calibration: object | None
    apply: bool
    label: str
    chain: Chain | None
    options: SmootherOptions
    notes: tuple[str, ...] = ()
    calibration_from: str = ""
    chain_from: str = ""

    def to_dict(self) -> dict:
        """Where the set-up came from, for an estimate's ``info["setup"]``.

        Returns
        -------
        dict
            ``calibration_from`` (None without a calibration), ``chain_from``, ``chain`` (its
            description), ``height_rail_scale``, ``height_rail_shortest_m``.
        """
        o = self.options
        return {"calibration_from": self.calibration_from if self.calibration is not None else None,
                "calibration_applied": bool(self.apply) if self.calibration is not None else None,
                "chain_from": self.chain_from or None,
                "chain": self.chain.describe() if self.chain is not None else None,
                "height_rail_scale": o.height_rail_scale, "height_rail_shortest_m": o.height_rail_shortest}


def _first_span(record: Record, span: float | None) -> Record:
    """The record's first ``span`` seconds (as :func:`~.estimator.estimate_smoother` calibrates on)."""
    if span is None or record.t[-1] - record.t[0] <= span:
        return record
    import numpy as np

    n = int(np.searchsorted(record.t, record.t[0] + span))
    speed = record.speed[:n] if np.ndim(record.speed) else record.speed
    return Record(record.t[:n], {c: v[:n] for c, v in record.channels.items()}, speed, record.start, record.source)


def _calibration_setup(record: Record, p: Parameters, o: SmootherOptions, calibrate) -> VehicleSetup:
    """The set-up's calibration from ``record`` (its first ``calibration_span``), the chain not yet chosen."""
    if not isinstance(calibrate, str):               # a calibration object, applied as it is
        return VehicleSetup(calibrate, True, "model", None, o, (), record.source or "the calibration given")
    calibration, notes = _calibrated(_first_span(record, o.calibration_span) if calibrate != "off" else record,
                                     p, o, calibrate)
    return VehicleSetup(calibration, calibrate in ("auto", "on"), LABELS[calibrate], None, o, tuple(notes),
                        record.source or "the first record")


def _fixed_rail(o: SmootherOptions, kin: Mapping | None) -> SmootherOptions:
    """``o`` with the kinematic fit's rail level and shortest wave an estimate chose (its
    ``info["kinematic_heights"]``), where ``"auto"``."""
    if kin is None:
        return o
    return o.replace(**{k: v for k, v, told in (
        ("height_rail_scale", kin["rail_scale"], o.height_rail_scale),
        ("height_rail_shortest", kin["rail_shortest_m"], o.height_rail_shortest)) if told == "auto"})


def estimate_with_setup(record: Record, setup: VehicleSetup | None = None, params: Parameters | None = None, *,
                        options: SmootherOptions | Mapping | None = None, calibrate="auto",
                        index: int = 0) -> tuple[Estimate, VehicleSetup]:
    """One record's estimate on a vehicle's set-up, and the set-up for the records after it.

    Parameters
    ----------
    record : Record
        Estimated whole.
    setup : VehicleSetup, optional
        The set-up to estimate it on (then ``options`` and ``calibrate`` are not read); None: made
        on this record (its calibration from its first ``calibration_span``); where its chain is
        None, this record's estimate chooses the chain and the rail level.
    params : Parameters, optional
        The vehicle told (default Table 1), as :func:`~.estimator.estimate_smoother`'s.
    options : SmootherOptions or mapping, optional
        As :func:`~.estimator.estimate_smoother`'s (without ``setup``).
    calibrate : {"auto", "on", "report", "off", True, False, None} or a calibration
        As :func:`~.estimator.estimate_smoother`'s (without ``setup``).
    index : int
        The record's place in its batch (``info["batch_index"]``).

    Returns
    -------
    estimate : Estimate
        As :func:`~.estimator.estimate_smoother` returns it, with ``info["setup"]``
        (:meth:`VehicleSetup.to_dict`) and ``info["batch_index"]``.
    setup : VehicleSetup
        The set-up with this record's chain and rail level where they were not chosen.

    Raises
    ------
    InputError
        ``calibrate``, ``options`` or ``setup`` is not as above.
    MaglevError, RecordError
        As :func:`~.estimator.estimate_smoother`.
    """
    if setup is not None and not isinstance(setup, VehicleSetup):
        raise InputError(f"setup: expected a VehicleSetup, got a {type(setup).__name__}")
    if not isinstance(record, Record):
        raise InputError(f"record: expected a Record, got a {type(record).__name__}")
    o, p, calibrate = _settings(options if setup is None else setup.options, params, calibrate)
    with one_blas_thread():                 # small matrices, as estimate_smoother's
        if setup is None:
            setup = _calibration_setup(record, p, o, calibrate)
        state: dict = {}
        est = _estimate(record, p, setup.options, setup.calibration, setup.apply, setup.label,
                        fixed_chain=setup.chain, state=state)
    if setup.chain is None:                 # the chain and the rail level: this record's, kept
        setup = dataclasses.replace(setup, chain=state["chain"],
                                    options=_fixed_rail(setup.options, est.info.get("kinematic_heights")),
                                    chain_from=record.source or f"record {index}")
    est = dataclasses.replace(est, notes=est.notes + setup.notes,
                              info={**est.info, "setup": setup.to_dict(), "batch_index": index})
    return est, setup


def estimate_records(records: Iterable[Record], params: Parameters | None = None, *,
                     options: SmootherOptions | Mapping | None = None, calibrate="auto",
                     setup: VehicleSetup | None = None) -> Iterator[Estimate]:
    """Joints and profiles of several records of one vehicle, its set-up made once (module docstring).

    Parameters
    ----------
    records : iterable of Record
        The records, in order (a generator reading each file as it is needed keeps one record in
        memory at a time); each is estimated whole.
    params : Parameters, optional
        The vehicle told (default Table 1), as :func:`~.estimator.estimate_smoother`'s.
    options : SmootherOptions or mapping, optional
        The smoother's settings, as :func:`~.estimator.estimate_smoother`'s.
    calibrate : {"auto", "on", "report", "off", True, False, None} or a calibration
        As :func:`~.estimator.estimate_smoother`'s, on the first record; a calibration object is
        applied to every record.
    setup : VehicleSetup, optional
        The set-up to estimate every record on (:func:`setup_from_estimate`; then ``options`` and
        ``calibrate`` are not read); where its chain is None, the first record's estimate chooses it.

    Yields
    ------
    Estimate
        Each record's, in order (:func:`estimate_with_setup`).

    Raises
    ------
    InputError
        ``calibrate``, ``options``, ``setup`` or a record is not as above.
    MaglevError, RecordError
        As :func:`~.estimator.estimate_smoother` for the record being estimated (the records
        before it have been yielded; :func:`estimate_with_setup` goes on past a record that fails).
    """
    _settings(options, params, calibrate)           # a bad option refused before the first record is read
    for k, record in enumerate(records):
        est, setup = estimate_with_setup(record, setup, params, options=options, calibrate=calibrate, index=k)
        yield est


def _chain_of(acquisition: Mapping) -> Chain:
    """The chain an estimate's ``acquisition`` report describes (an analog low-pass by its exact corner)."""
    kind, corner, order = acquisition.get("kind"), acquisition.get("corner_hz"), acquisition.get("order")
    if kind in FAMILIES and isinstance(corner, (int, float)) and isinstance(order, int):
        return AnalogLowPass(kind, order, float(corner))
    return chain_from_mapping(dict(acquisition))


def setup_from_estimate(estimate: Mapping, params: Parameters | None = None, *,
                        options: SmootherOptions | Mapping | None = None, source: str = "estimate.json") -> VehicleSetup:
    """The vehicle's set-up an estimate was made on, read back from its ``estimate.json``.

    The calibration is rebuilt from the estimate's ``calibration`` (every determined quantity and
    gain, as :func:`maglevsim.monitoring.calibration.calibrate` gave them: the vehicle told with
    the determined quantities replaced, the gains divided out of the records), its
    ``undetermined``, and the calibration's default ``gain_tolerance``; the chain from its
    ``acquisition``; the kinematic fit's rail level from its ``kinematic_heights`` (where
    ``options`` has ``"auto"``). It is applied to the records whatever ``calibration_applied``
    says.

    Parameters
    ----------
    estimate : mapping
        The contents of an ``estimate.json`` of the method ``model`` (``json.load``).
    params : Parameters, optional
        The vehicle told (default Table 1): the one the estimate was made on.
    options : SmootherOptions or mapping, optional
        The smoother's settings of the records to come.
    source : str
        The estimate's file, named in the set-up and in messages.

    Returns
    -------
    VehicleSetup

    Raises
    ------
    InputError
        The estimate holds no calibration (estimated with ``calibrate="off"``, or from a record it
        could not calibrate from) or its calibration or chain cannot be read.
    """
    from ..calibration.vehicle import Calibration, calibrate as run_calibration

    o, p, _ = _settings(options, params, "auto")
    if not isinstance(estimate, Mapping):
        raise InputError(f"{source}: expected an estimate's JSON object, got a {type(estimate).__name__}")
    cal = estimate.get("calibration")
    if not isinstance(cal, Mapping) or not cal:
        raise InputError(f"{source}: holds no calibration (estimated with --calibrate off, by another method, or "
                         f"from a record it could not calibrate from: see its notes)")
    try:
        values = {str(k): (float(v["estimate"]), float(v["std"]), str(v["unit"])) for k, v in cal.items()}
        undetermined = tuple((str(k), str(r)) for k, r in (estimate.get("undetermined") or {}).items())
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise InputError(f"{source}: its calibration cannot be read ({exc!r}); expected name -> "
                         f"{{estimate, std, unit}}") from None
    if not all(math.isfinite(v[0]) and v[0] > 0 for k, v in values.items() if k in CALIBRATED_KEYS and k != "K_z"):
        raise InputError(f"{source}: its calibration has a vehicle quantity that is not a positive number")
    tolerance = inspect.signature(run_calibration).parameters["gain_tolerance"].default
    calibration = Calibration(p.replace(**{k: values[k][0] for k in CALIBRATED_KEYS if k in values}),
                              {k[5:]: v[0] for k, v in values.items() if k.startswith("gain_")}, values, undetermined,
                              {"gain_tolerance": tolerance})
    chain = None
    acquisition = estimate.get("acquisition")
    if isinstance(acquisition, Mapping):
        try:
            chain = _chain_of(acquisition)
        except (InputError, RecordError, TypeError, ValueError) as exc:
            raise InputError(f"{source}: its acquisition chain cannot be read ({exc})") from None
    kin = estimate.get("kinematic_heights")
    if isinstance(kin, Mapping) and "rail_scale" in kin:
        o = _fixed_rail(o, kin)
    calibrated_from = (estimate.get("setup") or {}).get("calibration_from") if isinstance(estimate.get("setup"), Mapping) \
        else None
    origin = f"{calibrated_from} (by {source})" if calibrated_from else source
    return VehicleSetup(calibration, True, "model", chain, o, (), origin, source if chain is not None else "")

