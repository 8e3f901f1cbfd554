"""Every public callable documents every parameter, in the manner of python-control's docstrings_test.

For each module of the package (the command line included), every name in its ``__all__`` that is a
function or a class (its constructor and its public methods) has a numpydoc ``Parameters``
section naming each parameter of its signature with a type line (``name : type``), and names
none that the signature does not have. A dataclass documents its fields, the parameters of its
constructor, in the class docstring's ``Parameters`` section. Physical parameters carry their unit
(and arrays their shape) in that type line (``gap : ndarray, shape (n_t, 4), [m]``); that part is
read by people, not by this test.

A name re-exported by a package is checked once, where it is defined.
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


MODULES = list(_modules())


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
    for module in MODULES:
        for name in module.__all__:
            obj = getattr(module, name)
            if id(obj) in seen:
                continue
            if inspect.isfunction(obj) and obj.__module__.startswith("maglevsim"):
                seen.add(id(obj))
                yield f"{obj.__module__}.{obj.__qualname__}", obj
            elif inspect.isclass(obj) and obj.__module__.startswith("maglevsim") \
                    and not issubclass(obj, BaseException):
                seen.add(id(obj))
                yield f"{obj.__module__}.{obj.__qualname__}", obj
                for meth_name, meth in vars(obj).items():
                    if meth_name.startswith("_"):
                        continue
                    fn = meth.__func__ if isinstance(meth, (classmethod, staticmethod)) else meth
                    if inspect.isfunction(fn):
                        yield f"{obj.__module__}.{obj.__qualname__}.{meth_name}", fn


def _parameters(obj) -> list[str]:
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return []
    return [p.name for p in sig.parameters.values() if p.name not in SKIP_PARAMS]


def _problems(qualname: str, obj) -> list[str]:
    """What is wrong with the docstring of ``obj`` (a function or a class); empty when nothing is."""
    params = _parameters(obj)
    if inspect.isclass(obj) and not dataclasses.is_dataclass(obj) and "__init__" not in vars(obj):
        params = []                     # a plain class without its own constructor takes nothing new
    doc = inspect.getdoc(obj) or ""
    if inspect.isclass(obj) and "__init__" in vars(obj) and not dataclasses.is_dataclass(obj):
        doc = doc + "\n" + (inspect.getdoc(obj.__init__) or "")
    if not doc.strip():
        return [f"{qualname}: no docstring"]
    if not params:
        return []
    documented = _documented(doc)
    problems = []
    missing = [p for p in params if p not in documented]
    if missing:
        problems.append(f"{qualname}: parameters not documented: {missing}")
    extra = [d for d in documented if d not in params and d not in ("args", "kwargs")]
    if extra:
        problems.append(f"{qualname}: documents parameters it does not take: {extra}")
    untyped = [p for p in params if p in documented and not documented[p].strip()]
    if untyped:
        problems.append(f"{qualname}: no type line for {untyped}")
    return problems


CASES = sorted(_callables(), key=lambda c: c[0])


@pytest.mark.parametrize("qualname, obj", CASES, ids=[c[0] for c in CASES])
def test_every_parameter_is_documented(qualname, obj):
    problems = _problems(qualname, obj)
    assert not problems, "; ".join(problems)


@pytest.mark.parametrize("module", MODULES, ids=[m.__name__ for m in MODULES])
def test_every_module_names_its_public_api(module):
    # the check above reads __all__: a module without one, or naming what it does not hold, escapes it
    assert isinstance(getattr(module, "__all__", None), (list, tuple)), f"{module.__name__}: no __all__"
    wrong = [n for n in module.__all__ if not hasattr(module, n)]
    assert not wrong, f"{module.__name__}.__all__ names what the module does not define: {wrong}"


def test_the_reader_reads_numpydoc():
    # both names of "a, b : float" are read, the next section ends the list, an indented line in a
    # description does not count as a parameter
    doc = """Summary.

    Parameters
    ----------
    x : ndarray, shape (n,), [m]
        The thing. Note
        that: this is no parameter.
    a, b : float, [s]
    *args : object

    Returns
    -------
    y : float
    """
    assert _documented(doc) == {"x": "ndarray, shape (n,), [m]", "a": "float, [s]", "b": "float, [s]",
                                "args": "object"}


def test_the_check_sees_what_is_wrong():
    def good(a, b, *, c=1):
        """Doc.

        Parameters
        ----------
        a, b : float, [m]
            Two.
        c : int
        """

    def missing(a, b, *, c=1):
        """Doc.

        Parameters
        ----------
        a, b : float, [m]

        Returns
        -------
        c : float
        """

    def extra(a):
        """Doc.

        Parameters
        ----------
        a : float
        z : float
        """

    def untyped(a):
        """Doc.

        Parameters
        ----------
        a
            No type line.
        """

    def bare(a):
        pass

    @dataclasses.dataclass(frozen=True)
    class Fields:
        """Doc.

        Parameters
        ----------
        speed : float, [m/s]
        """

        speed: float
        height: float

    assert _problems("good", good) == []
    assert _problems("missing", missing) == ["missing: parameters not documented: ['c']"]
    assert _problems("extra", extra) == ["extra: documents parameters it does not take: ['z']"]
    assert _problems("untyped", untyped) == ["untyped: no type line for ['a']"]
    assert _problems("bare", bare) == ["bare: no docstring"]
    assert _problems("Fields", Fields) == ["Fields: parameters not documented: ['height']"]


def test_the_check_finds_the_callables():
    names = {q for q, _ in CASES}
    # a function, a dataclass, a method and a command-line module's function are all among them
    assert {"maglevsim.simulation.core.simulate", "maglevsim.parameters.Parameters",
            "maglevsim.guideway.roughness.RandomIrregularity.profile"} <= names
    assert any(q.startswith("maglevsim.cli.") for q in names)
    assert len(CASES) > 400
