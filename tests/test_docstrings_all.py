"""Every public callable documents every parameter, in the manner of python-control's docstrings_test.

For each module of the package (the command line included), every name in its ``__all__`` that is a
function or a class (its constructor and its public methods) has a numpydoc ``Parameters``
section naming each parameter of its signature with a type line (``name : type``), and names
none that the signature does not have. Physical parameters carry their unit in that type line
(``[m]``, ``[s]``); that part is read by people, not by this test.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
import re

import pytest

import maglevsim

SKIP_PARAMS = {"self", "cls"}


def _modules():
    for info in pkgutil.walk_packages(maglevsim.__path__, "maglevsim."):
        if info.name.rsplit(".", 1)[-1] != "__main__":          # importing it runs the command line
            yield importlib.import_module(info.name)


def _documented(doc: str) -> dict[str, str]:
    """Names in the docstring's Parameters section (``a, b : type`` counts for both) -> type line."""
    lines = inspect.cleandoc(doc).splitlines()
    names: dict[str, str] = {}
    inside = False
    for k, line in enumerate(lines):
        if line.strip() == "Parameters" and k + 1 < len(lines) and set(lines[k + 1].strip()) == {"-"}:
            inside = True
            continue
        if inside:
            if k + 1 < len(lines) and lines[k + 1].strip() and set(lines[k + 1].strip()) == {"-"} \
                    and line.strip():
                break                                  # the next section's heading
            m = re.match(r"^(\*{0,2}[A-Za-z_][\w]*(?:\s*,\s*\*{0,2}[A-Za-z_][\w]*)*)\s*(?::\s*(.*))?$", line)
            if m and not line.startswith((" ", "\t")):
                for name in re.split(r"\s*,\s*", m.group(1)):
                    names[name.lstrip("*")] = m.group(2) or ""
    return names


def _callables():
    seen = set()
    for module in _modules():
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name, None)
            if obj is None or id(obj) in seen:
                continue
            if inspect.isfunction(obj) and obj.__module__.startswith("maglevsim"):
                seen.add(id(obj))
                yield f"{obj.__module__}.{obj.__qualname__}", obj, obj
            elif inspect.isclass(obj) and obj.__module__.startswith("maglevsim") \
                    and not issubclass(obj, BaseException):
                seen.add(id(obj))
                # a dataclass documents its fields (the constructor's parameters) in the class docstring
                yield f"{obj.__module__}.{obj.__qualname__}", obj, obj
                for meth_name, meth in vars(obj).items():
                    if meth_name.startswith("_"):
                        continue
                    fn = meth.__func__ if isinstance(meth, (classmethod, staticmethod)) else meth
                    if inspect.isfunction(fn):
                        yield f"{obj.__module__}.{obj.__qualname__}.{meth_name}", fn, fn


def _parameters(obj) -> list[str]:
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return []
    return [p.name for p in sig.parameters.values() if p.name not in SKIP_PARAMS]


CASES = sorted(_callables(), key=lambda c: c[0])


@pytest.mark.parametrize("qualname, obj, target", CASES, ids=[c[0] for c in CASES])
def test_every_parameter_is_documented(qualname, obj, target):
    params = _parameters(target)
    if inspect.isclass(obj) and not dataclasses.is_dataclass(obj) and "__init__" not in vars(obj):
        params = []                     # a plain class without its own constructor takes nothing new
    doc = inspect.getdoc(obj) or ""
    if inspect.isclass(obj) and "__init__" in vars(obj) and not dataclasses.is_dataclass(obj):
        doc = doc + "\n" + (inspect.getdoc(obj.__init__) or "")
    assert doc.strip(), f"{qualname}: no docstring"
    if not params:
        return
    documented = _documented(doc)
    missing = [p for p in params if p not in documented]
    assert not missing, f"{qualname}: parameters not documented: {missing}"
    extra = [d for d in documented if d not in params and d not in ("args", "kwargs")]
    assert not extra, f"{qualname}: documents parameters it does not take: {extra}"
    untyped = [p for p in params if not documented[p].strip()]
    assert not untyped, f"{qualname}: no type line for {untyped}"


def test_the_check_finds_callables_and_reads_numpydoc():
    # the reader against a docstring written here: both names of "a, b : float" are read, the next
    # section ends the list
    doc = """Summary.

    Parameters
    ----------
    x : ndarray, shape (n,), [m]
        The thing.
    a, b : float, [s]
    *args : object

    Returns
    -------
    y : float
    """
    assert _documented(doc) == {"x": "ndarray, shape (n,), [m]", "a": "float, [s]", "b": "float, [s]",
                                "args": "object"}
    assert len(CASES) > 100
