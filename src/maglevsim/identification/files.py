"""The identification's text and files: the terminal summary, ``identified.json``,
``params.toml`` and ``scenario.toml``."""

from __future__ import annotations

import json
from pathlib import Path

from ..io import atomic_write_text, output_folder
from ..parameters import PARAMETER_SPEC
from .results import Identification

__all__ = ["identification_summary", "write_identification"]


def identification_summary(ident: Identification) -> str:
    """The terminal summary: a table of estimates, then the fits before and after.

    Parameters
    ----------
    ident : Identification
        The result.

    Returns
    -------
    str
        Lines of text, values in their display units.
    """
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
    """Write ``identified.json``, ``params.toml`` and ``scenario.toml`` into ``out``, as one folder
    with its ``manifest.json`` (:func:`maglevsim.io.output_folder`).

    Parameters
    ----------
    ident : Identification
        The result.
    out : str or path
        The output directory (created if needed).

    Returns
    -------
    list of Path
        The files written.
    """
    out = Path(out)
    text = json.dumps(ident.to_json(), indent=2, allow_nan=False) + "\n"
    scenario_text = _scenario_file(ident)
    with output_folder(out, "identify"):
        ident.params.to_toml(out / "params.toml")
        atomic_write_text(out / "scenario.toml", scenario_text)
        atomic_write_text(out / "identified.json", text)
    return [out / "identified.json", out / "params.toml", out / "scenario.toml"]
