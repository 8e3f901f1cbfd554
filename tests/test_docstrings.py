"""Every public callable of the modules of the API surface documents every parameter (numpydoc).

A parameter counts as documented when a line of its docstring starts with its name (alone or in a
comma-separated group, ``hold, x0, outputs``), followed by `` : type`` or nothing, as numpydoc
writes it.
"""

from __future__ import annotations

import importlib
import inspect
import re

import pytest

MODULES = [
    "maglevsim.geometry", "maglevsim.inputs", "maglevsim.guideway", "maglevsim.motion", "maglevsim.system",
    "maglevsim.parameters", "maglevsim.noise", "maglevsim.units", "maglevsim.loop", "maglevsim.blocks.body",
    "maglevsim.plots", "maglevsim.simulation.core", "maglevsim.simulation.discrete", "maglevsim.simulation.checks",
    "maglevsim.simulation.stepper", "maglevsim.simulation.streams", "maglevsim.simulation.result",
    "maglevsim.fidelity.options", "maglevsim.fidelity.compare", "maglevsim.analysis.sweep",
    "maglevsim.analysis.comfort", "maglevsim.analysis.loops", "maglevsim.monitoring.templates",
    "maglevsim.campaign.draws",
]
#: Owned by another part of the work (the random profile); checked there.
SKIP = {"maglevsim.guideway": {"RandomIrregularity"}}


def _documented(doc: str, name: str) -> bool:
    for line in doc.splitlines():
        m = re.match(r"^\s*([\w*][\w, *]*?)\s*(:.*)?$", line)
        if m and name in [n.strip().lstrip("*") for n in m.group(1).split(",")]:
            return True
    return False


def _callables(modname: str):
    mod = importlib.import_module(modname)
    for name in mod.__all__:
        obj = getattr(mod, name)
        if getattr(obj, "__module__", None) != modname or name in SKIP.get(modname, ()):
            continue
        if inspect.isfunction(obj):
            yield name, obj
        elif inspect.isclass(obj):
            for attr, member in vars(obj).items():
                f = member.__func__ if isinstance(member, (classmethod, staticmethod)) else member
                if not attr.startswith("_") and inspect.isfunction(f):
                    yield f"{name}.{attr}", f


@pytest.mark.parametrize("modname", MODULES)
def test_every_parameter_is_documented(modname):
    missing = []
    for qualname, f in _callables(modname):
        doc = inspect.getdoc(f) or ""
        if not doc:
            missing.append(f"{qualname}: no docstring")
            continue
        missing += [f"{qualname}({p})" for p in inspect.signature(f).parameters
                    if p not in ("self", "cls") and not _documented(doc, p)]
    assert not missing, f"{modname}: undocumented: {', '.join(missing)}"


def test_the_check_sees_a_missing_parameter():
    def f(speed, height):
        """Doc.

        Parameters
        ----------
        speed : float, [m/s]
        """
    assert _documented(inspect.getdoc(f), "speed") and not _documented(inspect.getdoc(f), "height")
