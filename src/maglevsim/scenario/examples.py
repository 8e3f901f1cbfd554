"""The scenarios shipped with the package, as data files: a commented example and the paper's run.

``data/example.toml`` (:data:`EXAMPLE`) has every kind of input, commented
(``maglevsim scenario --example`` prints it); ``data/paper.toml`` (:data:`PAPER`) is the
paper's validation run of Figs. 6 and 7, a 1 mm jump under corner 2 from 2.5 s in a 5 s record
(``maglevsim scenario --paper``; ``maglevsim paper`` runs it, see :func:`paper_scenario`). The
speed at which the sheet was slid in is not in the paper; its 0.2 m/s (a 0.1 s transition over
the 20 mm sensor) is this project's assumption (docs/model.md).
"""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

from .model import Scenario

__all__ = ["EXAMPLE", "PAPER", "paper_scenario"]


def _data(name: str) -> str:
    return files(__package__).joinpath("data", name).read_text(encoding="utf-8")


#: The commented example scenario (TOML text of ``data/example.toml``).
EXAMPLE: str = _data("example.toml")

#: The paper's run as a scenario (TOML text of ``data/paper.toml``).
PAPER: str = _data("paper.toml")


def paper_scenario(*, params: str | os.PathLike | None = None, height: float | None = None,
                   speed: float | None = None) -> Scenario:
    """The scenario :data:`PAPER`, with changes applied as dotted-path values.

    Parameters
    ----------
    params : str or path-like, optional
        Parameter file of the vehicle (``vehicle.params``); default the paper's Table 1.
    height : float, optional, [m]
        Jump height (``jump.0.height``); default the file's 1 mm.
    speed : float, optional, [m/s]
        Speed of the jump under the sensor (``jump.0.speed``); default the file's 0.2 m/s.

    Returns
    -------
    Scenario
        Named ``"paper scenario"`` in error messages.

    Raises
    ------
    ScenarioError
        A bad parameter file or a value the schema refuses (a speed <= 0).
    """
    changes: dict[str, str] = {}
    if height is not None:
        changes["jump.0.height"] = f"{float(height)!r} m"
    if speed is not None:
        changes["jump.0.speed"] = f"{float(speed)!r} m/s"
    if params is not None:
        changes["vehicle.params"] = str(Path(params).resolve())
    scenario = Scenario.from_text(PAPER, where="paper scenario")
    return scenario.with_values(changes) if changes else scenario
