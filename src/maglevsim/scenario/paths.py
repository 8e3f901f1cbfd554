"""Dotted paths into a scenario's mapping: ``"run.speed"``, ``"guideway.joint.0.height"``.

The addresses by which a campaign's ``[vary]`` and :meth:`maglevsim.scenario.Scenario.with_values`
read and change one value of a scenario: table keys and list indices joined by dots. Errors are
one :class:`~maglevsim.errors.ScenarioError` naming the path.
"""

from __future__ import annotations

from ..errors import ScenarioError

__all__ = ["get_path", "set_path"]


def _step(node, part: str, path: str, where: str, create: bool):
    prefix = f"{where}: " if where else ""
    if isinstance(node, list):
        try:
            i = int(part)
        except ValueError:
            raise ScenarioError(f"{prefix}{path}: {part!r} is not an index into an array of {len(node)}") from None
        if not 0 <= i < len(node):
            raise ScenarioError(f"{prefix}{path}: no entry {i}; the array has {len(node)}")
        return i
    if isinstance(node, dict):
        if part not in node and not create:
            raise ScenarioError(f"{prefix}{path}: no such key")
        return part
    raise ScenarioError(f"{prefix}{path}: cannot look inside the value {node!r}")


def get_path(data: dict, path: str, where: str):
    """The value at a dotted path of a scenario mapping.

    Parameters
    ----------
    data : dict
        The mapping (as read from TOML).
    path : str
        Dotted path: table and key names, indices into arrays of tables (``"jump.0.height"``).
    where : str
        The file name, put in front of error messages.

    Raises
    ------
    ScenarioError
        When a key is missing or an index is out of range.
    """
    node = data
    parts = path.split(".")
    for n, part in enumerate(parts):
        node = node[_step(node, part, ".".join(parts[:n + 1]), where, create=False)]
    return node


def set_path(data: dict, path: str, value, where: str) -> None:
    """Set the value at a dotted path of a scenario mapping, in place; missing tables are created.

    Parameters
    ----------
    data : dict
        The mapping (as read from TOML); changed in place.
    path : str
        Dotted path (``"run.speed"``, ``"guideway.joint.1.position"``).
    value : object
        The value as in a file, with its unit (``"20 m/s"``); not validated here.
    where : str
        The file name, put in front of error messages.

    Raises
    ------
    ScenarioError
        When the path is malformed or indexes past the end of an array.
    """
    parts = path.split(".")
    if not all(parts):
        raise ScenarioError(f"{where + ': ' if where else ''}{path!r}: expected a dotted path such as 'run.speed'")
    node = data
    for n, part in enumerate(parts[:-1]):
        key = _step(node, part, ".".join(parts[:n + 1]), where, create=True)
        if isinstance(node, dict) and key not in node:
            node[key] = {}
        node = node[key]
    key = _step(node, parts[-1], path, where, create=True)
    node[key] = value
