"""The paper's validation run: a 1 mm jump under corner 2 at 2.5 s, in a 5 s record (Figs. 6, 7).

The speed at which the sheet was slid in is not in the paper; the default 0.2 m/s (a 0.1 s
transition over the 20 mm sensor) is this project's assumption (MODEL.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .inputs import jump
from .loop import closed_loop
from .parameters import Parameters
from .simulation import Result
from .simulation import simulate

__all__ = ["PaperRun", "paper_run", "summary_table"]


@dataclass(frozen=True)
class PaperRun:
    """Settings of the paper's run (SI units)."""

    corner: int = 2
    height: float = 1e-3
    start: float = 2.5
    speed: float = 0.2
    length: float = 0.02
    duration: float = 5.0
    sample_rate: float = 10_000.0

    def time(self) -> np.ndarray:
        n = int(round(self.duration * self.sample_rate)) + 1
        return np.linspace(0.0, self.duration, n)


def paper_run(params: Parameters | None = None, run: PaperRun = PaperRun(), model: str = "linear") -> Result:
    """Simulate the paper's validation scenario; all closed-loop outputs.

    ``model`` other than ``"linear"`` (``"sampled"``, ``"nonlinear"``, ``"sampled-nonlinear"``)
    runs :func:`maglevsim.fidelity.simulate_model` on the same inputs, with its default options.
    """
    t = run.time()
    h = jump(t, run.corner, run.height, run.start, run.speed, run.length)
    if model != "linear":
        from .fidelity import simulate_model

        return simulate_model(model, params, t, h)
    sys = closed_loop(params or Parameters.paper())
    return simulate(sys, t, h, hold="foh")


def summary_table(result: Result) -> str:
    """Peak (largest magnitude, signed) and final value of each clearance and current."""
    lines = [f"{'channel':<8}{'peak':>12}{'at t [s]':>10}{'final':>12}  unit",
             "-" * 48]
    for prefix, scale, unit in (("c", 1e3, "mm"), ("i", 1.0, "A")):
        for k in range(1, 5):
            name = f"{prefix}{k}"
            y = result[name]
            j = int(np.argmax(np.abs(y)))
            lines.append(f"{name:<8}{scale * y[j]:>12.4f}{result.t[j]:>10.4f}{scale * y[-1]:>12.4f}  {unit}")
    return "\n".join(lines)
