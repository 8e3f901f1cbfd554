"""Units at the edges: one pint registry, and one place where quantities are parsed.

Inside the package every number is SI. Files and the command line carry units as a person writes
them (``"-215 N/mm"``, ``"1500 Hz"``, ``"1.1 ms"``); :func:`parse_quantity` turns them into SI
floats and rejects anything of the wrong dimension with a one-line error naming the key. The
Python API takes SI floats, pint Quantities or the same strings (:func:`to_si`), and arrays as
SI numbers or pint Quantity arrays, converted, never stripped (:func:`to_si_array`,
:func:`to_si_inputs`).

Grammar
-------
Every quantity text, from a file, the command line or the API, is read by one grammar
(:func:`split_quantity`): a number (``-1.5``, ``2e-3``; a decimal point, never a comma), optional
whitespace, and a unit expression (unit names, ``*``, ``/``, ``^`` or ``**`` with a number
literal as the power, parentheses). Nothing is evaluated: ``"1 mm, 3"``, ``"20 m/s 0.5"``,
``"mm"`` and ``"2**10000 mm"`` are refused at once, and ``"1,5 mm"`` with the value it stands
for (``use a decimal point ("1.5 mm")``). Only the unit expression, once checked, is handed to
pint.

Frequencies
-----------
pint's stock ``hertz`` is ``1/second``, and since the radian is dimensionless it converts
``"1500 Hz"`` to ``1500 rad/s``, not ``2 pi 1500 rad/s``. This registry redefines
``hertz = cycle / second`` (``cycle = 2 pi radian``), so ``"1500 Hz"``, ``"9424.8 rad/s"`` and
``"90000 rpm"`` all read as 1500 cycles per second. Every frequency goes through
:func:`parse_quantity` with ``kind="frequency"``, which returns cycles per second [Hz]; the
angular frequency ``2 pi f`` is formed where a block is built, and nowhere else.
"""

from __future__ import annotations

import functools
import math
import numbers
import re

from typing import Sequence

import numpy as np

__all__ = ["ureg", "Quantity", "parse_quantity", "split_quantity", "split_quantities", "parse_unit", "to_si",
           "to_si_array", "to_si_inputs", "format_quantity", "convert", "DIMENSIONS", "EXPONENT_MAX", "UnitError",
           "QuantitySyntaxError"]



@functools.lru_cache(maxsize=None)
def _registry():
    """The package's pint registry, built at first use (importing pint and building it take 0.5 s)."""
    import pint

    registry = pint.UnitRegistry(on_redefinition="ignore")
    registry.define("hertz = cycle / second = Hz")
    return registry


def _dimensionality_error() -> type:
    import pint

    return pint.DimensionalityError


def __getattr__(name: str):
    """``ureg`` (the registry) and ``Quantity`` (its quantity class), built at first access."""
    if name == "ureg":
        return _registry()
    if name == "Quantity":
        return _registry().Quantity
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

#: SI unit a quantity of each kind is returned in.
DIMENSIONS: dict[str, str] = {
    "mass": "kg",
    "length": "m",
    "time": "s",
    "frequency": "Hz",
    "speed": "m/s",
    "acceleration": "m/s^2",
    "current": "A",
    "voltage": "V",
    "stiffness": "N/m",
    "force": "N",
    "current_rate": "A/s",
    "force_per_current": "N/A",
    "current_per_voltage": "A/V",
    "voltage_per_length": "V/m",
    "inertia": "kg*m^2",
    "dimensionless": "",
    "psd_length": "m^2/(rad/m)",
    "wavenumber": "rad/m",
    "acceleration_random_walk": "m/s^2.5",
}


class UnitError(ValueError):
    """Default error of :func:`to_si`: a quantity of the wrong dimension or that cannot be read."""


def _foreign(value: object) -> bool:
    """True for a pint Quantity of any registry (ours or the user's own)."""
    return hasattr(value, "magnitude") and hasattr(value, "units") and hasattr(value, "dimensionality")


def _from_pint(key: str, value, kind: str, *, error, where: str):
    """A pint Quantity of any registry as an SI magnitude (float or ndarray) of ``kind``.

    The unit is re-read by name in this package's registry, so a user's ``Hz`` (pint's stock
    ``1/second``) is read as cycles per second like every other frequency here.
    """
    prefix = f"{where}: " if where else ""
    target = DIMENSIONS[kind]
    if np.asarray(value.magnitude).dtype.kind == "c":
        raise error(f"{prefix}{key}: expected a real quantity, got complex values")
    try:
        q = _registry().Quantity(np.asarray(value.magnitude, dtype=float), str(value.units))
    except Exception:
        raise error(f"{prefix}{key}: cannot read the pint quantity {value!r} "
                    f"(expected a quantity in {target or 'no unit'})") from None
    try:
        return q.to(target).magnitude if target else q.to("").magnitude
    except _dimensionality_error():
        raise error(f"{prefix}{key}: {value!s} has the wrong dimension: expected a quantity in "
                    f"{target or 'no unit'} ({kind})") from None


def to_si(value: object, kind: str, *, name: str, error: type = UnitError, where: str = "") -> float:
    """The one conversion of a physical scalar at the Python API's edge.

    Every public function that takes a physical quantity calls this once, at its start. A float
    is taken as already SI, a pint Quantity (of any registry) or a string with its unit
    (``"1 mm"``) is converted, and a wrong dimension is refused with a one-line error naming
    ``name``. Files and the command line use :func:`parse_quantity`, which refuses bare numbers.

    Parameters
    ----------
    value : float, int, str or pint.Quantity
        The quantity; a bare number is in the SI unit of ``kind``.
    kind : str
        One of :data:`DIMENSIONS`.
    name : str
        Argument name for the error message (``"height"``).
    error : type
        Exception class raised (a subclass of ValueError).
    where : str
        Optional file name put in front of the message.

    Returns
    -------
    float
        The magnitude in the SI unit of ``kind`` (frequencies in Hz, cycles/s); always finite.
    """
    prefix = f"{where}: " if where else ""
    if isinstance(value, bool):
        raise error(f"{prefix}{name}: expected a number or a quantity in {DIMENSIONS[kind] or 'no unit'}, "
                    f"got {value!r}")
    if isinstance(value, numbers.Real):
        magnitude = float(value)
    elif isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "fiu":
        magnitude = float(value)
    elif _foreign(value):
        mag = np.asarray(_from_pint(name, value, kind, error=error, where=where))
        if mag.ndim != 0:
            raise error(f"{prefix}{name}: expected a single quantity, got an array of shape {mag.shape}")
        magnitude = float(mag)
    elif isinstance(value, str):
        return parse_quantity(name, value, kind, error=error, where=where)
    else:
        raise error(f"{prefix}{name}: expected a number in {DIMENSIONS[kind] or 'no unit'}, a pint Quantity or a "
                    f"string with a unit, got {type(value).__name__} {value!r}")
    if not math.isfinite(magnitude):
        raise error(f"{prefix}{name}: expected a finite number, got {value!r}")
    return magnitude


def to_si_array(value: object, kind: str, *, name: str, error: type = UnitError) -> np.ndarray:
    """Like :func:`to_si` for an array: plain arrays are SI, quantities are converted, never stripped.

    The one conversion of an array at the Python API's edge: a pint Quantity array (of any
    registry) is converted to the SI unit of ``kind``, as is a string with a unit or a (nested)
    list of strings and pint Quantities; a wrong dimension is refused naming ``name``, and so are
    complex values (never cast to their real part).

    Parameters
    ----------
    value : array_like, str or pint.Quantity
        Numbers in the SI unit of ``kind``, a pint Quantity (scalar or array), a string with
        a unit, or a sequence of these.
    kind : str
        One of :data:`DIMENSIONS`.
    name : str
        Argument name for the error message.
    error : type
        Exception class raised (a subclass of ValueError).

    Returns
    -------
    ndarray of float
        The values in the SI unit of ``kind``; non-finite values are left for the caller to judge.
    """
    return _array(value, name, error, lambda v, n: to_si_array(v, kind, name=n, error=error),
                  lambda q: _from_pint(name, q, kind, error=error, where=""),
                  lambda text: parse_quantity(name, text, kind, error=error), DIMENSIONS[kind] or "no unit")


def to_si_inputs(value: object, units: Sequence[str], *, name: str, error: type = UnitError) -> np.ndarray:
    """An array of input signals, its last axis the inputs of ``units``, in SI.

    Plain numbers are SI. A pint Quantity array (one unit for every input) is converted to the
    inputs' common SI unit and refused, naming ``name``, if its dimension is not theirs (or the
    inputs have several units); a string or a list of strings and Quantities likewise.

    Parameters
    ----------
    value : array_like or pint.Quantity, shape (..., m)
        The inputs.
    units : sequence of str, length m
        The SI unit of each input (``"m"``); ``""`` for an input of no stated unit.
    name : str
        Argument name for the error message (``"h"``).
    error : type
        Exception class raised (a subclass of ValueError).

    Returns
    -------
    ndarray of float, the shape of ``value``
    """
    stated = sorted({u for u in units if u})

    def convert_pint(q):
        mag = np.asarray(getattr(q, "magnitude", q))
        if mag.dtype.kind == "c":
            raise error(f"{name}: expected real values, got complex ones")
        if len(stated) != 1 or any(not u for u in units):
            raise error(f"{name}: a quantity carries one unit for every input, but the inputs' units are "
                        f"{', '.join(u or '(none)' for u in units)}; give plain SI numbers")
        try:
            own = _registry().Quantity(np.asarray(mag, dtype=float), str(q.units))
            return np.asarray(own.to(stated[0]).magnitude, dtype=float)
        except _dimensionality_error():
            raise error(f"{name}: a quantity in {q.units} has the wrong dimension: the inputs are in "
                        f"{stated[0]}") from None
        except Exception:
            raise error(f"{name}: cannot read the pint quantity of unit {q.units!s} (the inputs are in "
                        f"{stated[0]})") from None

    def convert_text(text):
        try:
            number, unit = split_quantity(text)
        except QuantitySyntaxError as exc:
            raise error(f"{name}: {exc}") from None
        try:
            q = _registry().Quantity(number, parse_unit(unit))
        except QuantitySyntaxError as exc:
            raise error(f"{name}: {exc} in {text!r}") from None
        return float(convert_pint(q))

    return _array(value, name, error, lambda v, n: to_si_inputs(v, units, name=n, error=error), convert_pint,
                  convert_text, "SI units")


def _has_quantities(value: object, depth: int = 0) -> bool:
    """True if a (nested) list or tuple holds a string or a pint Quantity."""
    for v in value:
        if isinstance(v, str) or _foreign(v):
            return True
        if isinstance(v, (list, tuple)) and depth < 32 and _has_quantities(v, depth + 1):
            return True
        if isinstance(v, np.ndarray) and v.dtype == object and _has_quantities(list(v.flat), depth + 1):
            return True
    return False


def _array(value, name, error, element, convert_pint, convert_text, wanted: str) -> np.ndarray:
    """The shared body of :func:`to_si_array` and :func:`to_si_inputs`."""
    if _foreign(value):
        mag = np.asarray(value.magnitude)
        if mag.dtype.kind == "c":
            raise error(f"{name}: expected real values, got complex ones ({mag.dtype})")
        return np.asarray(convert_pint(value), dtype=float)
    if isinstance(value, str):
        return np.asarray(convert_text(value), dtype=float)
    if isinstance(value, np.ndarray) and value.dtype == object:
        value = value.tolist()
    if isinstance(value, (list, tuple)) and _has_quantities(value):
        parts = [element(v, f"{name}[{i}]") for i, v in enumerate(value)]
        try:
            return np.array(parts, dtype=float)
        except ValueError:
            raise error(f"{name}: expected a regular array, got rows of shapes "
                        f"{sorted({np.shape(p) for p in parts})}") from None
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        raise error(f"{name}: expected an array of numbers in {wanted}, got {type(value).__name__}") from None
    if arr.dtype.kind == "c":
        raise error(f"{name}: expected real values, got complex ones ({arr.dtype})")
    try:
        return np.asarray(arr, dtype=float)
    except (TypeError, ValueError):
        raise error(f"{name}: expected an array of numbers in {wanted}, got {type(value).__name__}") from None


#: The text quantities read so far, ``(text, kind) -> magnitude`` in SI: a campaign reads the same
#: few dozen texts in every scenario, and pint's parsing and conversion of one costs about 0.1 ms.
#: Only texts that read as finite values are kept (an error is raised, with its key, every time).
_PARSED: dict[tuple[str, str], float] = {}
_PARSED_MAX = 4096


def parse_quantity(key: str, value: object, kind: str, *, error=ValueError, where: str = "") -> float:
    """Parse ``value`` (``"-215 N/mm"`` or a bare number for dimensionless kinds) to SI.

    Text is read by the grammar of :func:`split_quantity`: one number, then a unit expression;
    nothing is evaluated. A wrong dimension, an unknown unit or a value that is not finite is
    refused with a one-line error naming ``key``.

    Parameters
    ----------
    key : str
        Name used in error messages (``"K_z"``, ``"run.speed"``).
    value : str or number
        A string ``"<number> <unit>"``; a bare number only where ``kind == "dimensionless"``.
    kind : str
        One of :data:`DIMENSIONS`; the result is in that SI unit (frequencies in Hz, cycles/s).
    error : type
        Exception class raised on bad input (a subclass of ValueError).
    where : str
        Optional file name to put in front of the message.

    Returns
    -------
    float
        The magnitude in the SI unit of ``kind``; always finite.
    """
    prefix = f"{where}: " if where else ""
    target = DIMENSIONS[kind]
    if isinstance(value, bool):
        raise error(f"{prefix}{key}: expected a quantity with a unit of {target or 'no dimension'}, got {value!r}")
    if _foreign(value):
        mag = np.asarray(_from_pint(key, value, kind, error=error, where=where))
        if mag.ndim != 0 or not math.isfinite(float(mag)):
            raise error(f"{prefix}{key}: expected a single finite quantity, got {value!r}")
        return float(mag)
    if isinstance(value, numbers.Real):
        if kind != "dimensionless":
            raise error(f"{prefix}{key}: missing unit: got the bare number {value!r}, expected a quantity in {target} "
                        f"(for example \"{value} {target}\")")
        magnitude = float(value)
    elif isinstance(value, str):
        known = _PARSED.get((value, kind))
        if known is not None:
            return known
        try:
            number, unit = split_quantity(value)
        except QuantitySyntaxError as exc:
            raise error(f"{prefix}{key}: {exc}") from None
        if not unit and kind != "dimensionless":
            raise error(f"{prefix}{key}: missing unit in {value!r}: expected a quantity in {target}")
        magnitude = _in_target(number, unit, value, kind, prefix=f"{prefix}{key}", error=error)
        if math.isfinite(magnitude):
            if len(_PARSED) >= _PARSED_MAX:
                _PARSED.clear()
            _PARSED[(value, kind)] = magnitude
    else:
        raise error(f"{prefix}{key}: expected a string such as \"1.5 {target}\", got {type(value).__name__} {value!r}")
    if not math.isfinite(magnitude):
        raise error(f"{prefix}{key}: expected a finite number, got {value!r}")
    return magnitude


def _in_target(number: float, unit: str, text: str, kind: str, *, prefix: str, error) -> float:
    """``number`` in ``unit`` (checked unit text) as a magnitude in the SI unit of ``kind``."""
    target = DIMENSIONS[kind]
    try:
        units = parse_unit(unit)
    except QuantitySyntaxError as exc:
        raise error(f"{prefix}: {exc} in {text!r}") from None
    try:
        q = _registry().Quantity(number, units)
        return float(q.to(target).magnitude) if target else float(q.to("").magnitude)
    except _dimensionality_error():
        raise error(f"{prefix}: {text!r} has the wrong dimension: expected a quantity in "
                    f"{target or 'no unit'} ({kind})") from None
    except (OverflowError, ZeroDivisionError, ValueError):
        raise error(f"{prefix}: {text!r} does not convert to a finite value in {target or 'no unit'}") from None


# -- the grammar of a quantity ---------------------------------------------------------------------------
class QuantitySyntaxError(ValueError):
    """Text that is not one number followed by a unit expression (:func:`split_quantity`)."""


#: A number as written: sign, digits with a decimal point, an exponent ``e-3``.
_NUMBER = r"[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?"
_NUMBER_RE = re.compile(rf"\s*({_NUMBER}|[-+]?(?:inf|nan)(?![\w.]))", re.IGNORECASE)
_COMMA_RE = re.compile(r"\s*[-+]?\d*,\d")
#: Tokens of a unit expression: a unit name (letters, digits after the first, ``_``; ``%``), an
#: operator, a parenthesis, a number literal (an exponent, or the ``1`` of ``1/s``).
_TOKEN_RE = re.compile(r"\s*(?:(?P<name>[^\W\d]\w*|%)|(?P<op>\*\*|[*/^])|(?P<paren>[()])"
                       r"|(?P<num>[-+]?\d+(?:\.\d+)?(?![\w.])))")
#: Largest exponent in size on a unit (``m^2``, ``s^0.5``); higher powers are no physical unit.
EXPONENT_MAX = 12


def split_quantity(text: str, *, ratio: bool = False) -> tuple[float, str]:
    """``(magnitude, unit text)`` of a quantity as written: one number, then a unit expression.

    The grammar: a number (an optional sign, digits with a decimal point, never a comma, and an
    optional exponent such as ``1e-3``), optional whitespace, then a unit expression, possibly
    empty: unit names joined by ``*``, ``/`` or a space, in parentheses, each with an optional
    power ``^2`` or ``**2`` whose exponent is a number literal (``s^0.5``) of at most
    :data:`EXPONENT_MAX` in size. Nothing is evaluated: a second number (``"1 mm, 3"``,
    ``"20 m/s 0.5"``), a power of the number (``"2**10 mm"``), a unit alone (``"mm"``) and a
    decimal comma (``"1,5 mm"``, refused with the value it stands for) are refused.

    Parameters
    ----------
    text : str
        As a person writes it: ``"-215 N/mm"``, ``"1.5e-3 m"``, ``"2 kHz"``, ``"0.01 %"``, ``"3"``.
    ratio : bool
        Also read a ratio of two numbers without spaces, ``"1/1250 m/V"`` (a mapping file's scale).

    Returns
    -------
    magnitude : float
        The number as written (not converted; may be inf for ``"1e999 m"``).
    unit : str
        The unit expression, stripped (``""`` for a bare number); checked by :func:`parse_unit`.

    Raises
    ------
    QuantitySyntaxError
        A one-line message quoting ``text`` and saying what is wrong.
    """
    if not isinstance(text, str):
        raise QuantitySyntaxError(f"expected a text such as \"1.5 mm\", got {type(text).__name__} {text!r}")
    shown = text.strip()
    if _COMMA_RE.match(text):
        fixed = re.sub(r"(\d*),(\d)", r"\1.\2", shown, count=1)
        raise QuantitySyntaxError(f'"{shown}": use a decimal point ("{fixed}")')
    m = _NUMBER_RE.match(text)
    if m is None:
        what = "no number before the unit" if shown else "empty"
        raise QuantitySyntaxError(f"cannot read {text!r} as a number with a unit ({what}; expected for example "
                                  f"\"1.5 mm\")")
    number = float(m.group(1))
    rest = text[m.end():]
    if ratio:
        d = re.match(r"/((?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?)(?=\s|$)", rest)
        if d:
            if float(d.group(1)) == 0:
                raise QuantitySyntaxError(f"cannot read {text!r} as a number with a unit (a ratio over zero)")
            number, rest = number / float(d.group(1)), rest[d.end():]
    if rest[:1] == "," or re.match(r"\s*(\*\*|\^)", rest):
        why = ("a power of the number is not evaluated; write the number with an exponent such as 1e3"
               if rest.strip()[:1] in "*^" else "a comma after the number")
        raise QuantitySyntaxError(f"cannot read {text!r} as a number with a unit ({why})")
    if rest and not rest[0].isspace() and rest[0] not in "%(" and not rest[0].isalpha():
        raise QuantitySyntaxError(f"cannot read {text!r} as a number with a unit (unexpected {rest[0]!r} after the "
                                  f"number)")
    unit = rest.strip()
    _check_unit(unit, text)
    return number, unit


def _check_unit(unit: str, text: str) -> None:
    """Raise :class:`QuantitySyntaxError` unless ``unit`` is a unit expression of the grammar."""
    tokens: list[tuple[str, str]] = []
    pos = 0
    while pos < len(unit):
        m = _TOKEN_RE.match(unit, pos)
        if m is None or m.end() == pos:
            bad = unit[pos:].strip()[:12]
            raise QuantitySyntaxError(f"cannot read {text!r} as a number with a unit (unexpected {bad!r}; one number, "
                                      f"then a unit such as \"mm\" or \"N/mm\")")
        kind = m.lastgroup
        tokens.append((kind, m.group(kind)))
        pos = m.end()
    if not tokens:
        return

    def fail(why: str):
        return QuantitySyntaxError(f"cannot read {text!r} as a number with a unit ({why})")

    k = 0

    def peek():
        return tokens[k] if k < len(tokens) else ("end", "")

    def exponent():
        nonlocal k
        paren = peek() == ("paren", "(")
        if paren:
            k += 1
        kind, tok = peek()
        if kind != "num":
            raise fail("a power needs a number literal such as ^2, ^-1 or ^0.5")
        k += 1
        if paren:
            if peek() != ("paren", ")"):
                raise fail("a power in parentheses holds one number literal")
            k += 1
        if abs(float(tok)) > EXPONENT_MAX:
            raise fail(f"a power of at most {EXPONENT_MAX} on a unit, got {tok}")

    def factor(first: bool):
        nonlocal k
        kind, tok = peek()
        if kind == "name":
            k += 1
        elif (kind, tok) == ("paren", "("):
            k += 1
            expression()
            if peek() != ("paren", ")"):
                raise fail("unbalanced parentheses")
            k += 1
        elif tok == "1" and first and tokens[k + 1:k + 2] == [("op", "/")]:
            k += 1
            return
        elif kind == "num":
            raise fail(f"a second number {tok!r}; one number, then the unit")
        else:
            raise fail(f"unexpected {tok!r} in the unit" if tok else "the unit ends with an operator")
        if peek()[0] == "op" and peek()[1] in ("^", "**"):
            k += 1
            exponent()

    def expression():
        nonlocal k
        factor(True)
        while True:
            kind, tok = peek()
            if kind == "op" and tok in ("*", "/"):
                k += 1
                factor(False)
            elif kind in ("name", "num") or (kind, tok) == ("paren", "("):
                factor(False)              # units side by side multiply, as pint reads "N m"
            else:
                return

    expression()
    if k != len(tokens):
        raise fail(f"unexpected {tokens[k][1]!r} in the unit")


def split_quantities(text: str) -> list[str]:
    """The quantities of a comma-separated list (``"1 m/s,2 m/s"``), as texts; empty items dropped.

    A decimal comma in the list (``"1,5 m/s,2 m/s"``: an item that is a bare whole number followed
    by one that starts with a digit) is refused with the value it stands for.

    Parameters
    ----------
    text : str

    Returns
    -------
    list of str

    Raises
    ------
    QuantitySyntaxError
    """
    parts = text.split(",")
    for a, b in zip(parts, parts[1:]):
        if re.fullmatch(r"\s*[-+]?\d+", a) and re.match(r"\d", b):
            item = f"{a.strip()},{b.strip()}"
            raise QuantitySyntaxError(f'"{item}": use a decimal point ("{item.replace(",", ".")}")')
    return [p.strip() for p in parts if p.strip()]


def parse_unit(unit: str):
    """The pint unit of a unit expression of the grammar (:func:`split_quantity`), ``""`` for none.

    Parameters
    ----------
    unit : str
        ``"N/mm"``, ``"m/s^2"``, ``"m^2/(rad/m)"``, ``""``.

    Returns
    -------
    pint.Unit

    Raises
    ------
    QuantitySyntaxError
        Not a unit expression of the grammar, or a unit the registry does not know.
    """
    if not isinstance(unit, str):
        raise QuantitySyntaxError(f"expected a unit such as \"mm\", got {type(unit).__name__} {unit!r}")
    unit = unit.strip()
    known = _UNITS.get(unit)
    if known is not None:
        return known
    _check_unit(unit, unit)
    if not unit:
        return _registry().Unit("")
    try:
        parsed = _registry().parse_units(unit)
    except Exception:                   # pint's undefined-unit and syntax errors
        raise QuantitySyntaxError(f"unknown unit {unit!r}") from None
    if len(_UNITS) >= _PARSED_MAX:
        _UNITS.clear()
    _UNITS[unit] = parsed
    return parsed


#: The unit expressions read so far (:func:`parse_unit`; pint's units are immutable), by their text.
_UNITS: dict = {}


def format_quantity(value_si: float, unit: str, kind: str) -> str:
    """Write an SI value in ``unit`` as ``"<number> <unit>"`` with 12 significant digits.

    Parameters
    ----------
    value_si : float
        In the SI unit of ``kind``.
    unit : str
        Unit to write it in (pint syntax); ``""`` for none.
    kind : str
        One of :data:`DIMENSIONS`.

    Returns
    -------
    str
    """
    target = DIMENSIONS[kind]
    mag = _registry().Quantity(value_si, target).to(unit).magnitude if unit else value_si
    text = f"{mag:.12g}"
    return f"{text} {unit}".strip()


def convert(magnitude: float, unit: str, target: str, *, name: str = "value", error: type = UnitError) -> float:
    """A magnitude in ``unit`` expressed in ``target`` (both unit texts, ``"km/h"`` -> ``"m/s"``).

    For tables that keep their own unit (a campaign's distributions); SI conversion at the API's
    edge is :func:`to_si`.

    Parameters
    ----------
    magnitude : float
    unit : str
        Unit of ``magnitude`` (pint syntax).
    target : str
        Unit wanted.
    name : str
        Name for the error message.
    error : type
        Exception class raised when the units are unknown or of different dimensions.

    Returns
    -------
    float
    """
    try:
        return float(_registry().Quantity(float(magnitude), parse_unit(unit)).to(target).magnitude)
    except QuantitySyntaxError as exc:
        raise error(f"{name}: {exc}") from None
    except Exception as exc:           # pint's undefined-unit and dimensionality errors
        raise error(f"{name}: {magnitude!r} {unit} does not convert to {target} ({type(exc).__name__})") from None
