"""Commands on measured records: ``validate`` (a record against its scenario) and ``identify``."""

from __future__ import annotations

import sys

from .common import CliError, names, quantity

__all__ = ["cmd_validate", "cmd_identify"]


def cmd_validate(args) -> int:
    """``maglevsim validate``: lay a measured record over the simulation of its scenario.

    Parameters
    ----------
    args : argparse.Namespace
        ``measured``, ``scenario``, ``map``, ``out``, ``channels``, ``max_shift`` (a time with
        unit, or None), ``no_shift``, ``offsets``.
    """
    from ..records import load_record
    from ..scenario import Scenario
    from ..validation import validate, validation_summary, write_validation

    from ..io import check_source

    check_source(args.measured, "record")
    scenario = Scenario.from_toml(args.scenario)
    record = load_record(args.measured, args.map)
    max_shift = quantity("--max-shift", "time")(args.max_shift) if args.max_shift is not None else None
    if max_shift is not None and max_shift < 0:
        raise CliError(f"--max-shift: expected a time >= 0 s, got {args.max_shift!r}")
    v = validate(record, scenario, channels=_channels(args.channels), shift=not args.no_shift,
                 max_shift=max_shift, offsets=args.offsets)
    written = write_validation(v, args.out)
    print(validation_summary(v))
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def _channels(text: str | None) -> list[str] | None:
    """The channels of ``--channels``, each one of :data:`maglevsim.records.CHANNELS`."""
    from ..records.channels import CHANNELS

    chosen = names("--channels", text)
    for k, name in enumerate(chosen or []):
        if name in chosen[:k]:
            raise CliError(f"--channels: {name!r} is given twice; name each channel once")
        if name not in CHANNELS:
            raise CliError(f"--channels: {name!r} is not a channel; expected any of {', '.join(CHANNELS)}")
    return chosen


def _free(scenario, free: list[str], bounds: dict) -> None:
    """Refuse a ``--free`` name twice, unknown to the scenario, or a ``--bounds`` that does not fit it."""
    from ..errors import MaglevError
    from ..identification.quantities import free_quantity

    for name in free:
        if free.count(name) > 1:
            raise CliError(f"--free: {name!r} is given twice; name each quantity once")
    for name in bounds:
        if name not in free:
            raise CliError(f"--bounds: {name!r} is not a free quantity (free: {', '.join(free)})")
    for name in free:
        try:
            free_quantity(scenario, name)
        except MaglevError as exc:
            raise CliError(f"--free: {exc}") from None
        if name in bounds:
            try:
                free_quantity(scenario, name, bounds[name])
            except MaglevError as exc:
                raise CliError(f"--bounds: {exc}") from None


def _bounds(items: list[str] | None) -> dict[str, tuple[str | None, str | None]]:
    """``NAME=LOWER:UPPER`` (either side may be empty) -> {name: (lower, upper)}, as text with units."""
    out = {}
    for item in items or []:
        name, eq, rng = item.partition("=")
        lo, colon, hi = rng.partition(":")
        if not (eq and colon and name.strip()):
            raise CliError(f"--bounds: expected NAME=LOWER:UPPER such as 'K_z=-300 N/mm:-100 N/mm', got {item!r}")
        out[name.strip()] = (lo.strip() or None, hi.strip() or None)
    return out


def cmd_identify(args) -> int:
    """``maglevsim identify``: fit parameters or scenario quantities to a record by least squares.

    Parameters
    ----------
    args : argparse.Namespace
        ``measured``, ``scenario``, ``free``, ``map``, ``out``, ``bounds`` (``NAME=LOWER:UPPER``
        items, with units), ``channels``.
    """
    import warnings

    from ..identification import IdentifiabilityWarning, identification_summary, identify, write_identification
    from ..records import load_record
    from ..scenario import Scenario

    from ..io import check_source

    check_source(args.measured, "record")
    scenario = Scenario.from_toml(args.scenario)
    record = load_record(args.measured, args.map)
    free = names("--free", args.free)
    bounds = _bounds(args.bounds)
    _free(scenario, free, bounds)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentifiabilityWarning)     # printed below, once, from the result
        ident = identify(record, scenario, free, bounds=bounds, channels=_channels(args.channels))
    written = write_identification(ident, args.out)
    print(identification_summary(ident))
    for note in ident.notes:
        print(f"note: {note}")
    for text in ident.warnings:
        sys.stderr.write(f"maglevsim identify: warning: {text}\n")
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
