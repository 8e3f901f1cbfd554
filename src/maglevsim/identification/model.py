"""The record's channels as the closed-loop model predicts them, for values of the free quantities.

One batch of values is simulated at once: the cases that share parameters (differing only in a
scenario quantity, such as a jump's height) share one closed loop and are simulated as a batch
(:func:`maglevsim.simulation.simulate`), from the steady state at ``t = 0`` as
:func:`maglevsim.scenario.run_scenario` starts.
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import numpy as np

from ..errors import MaglevError, StabilityError
from ..loop import closed_loop
from ..motion import corner_inputs
from ..scenario import Scenario
from ..simulation import simulate
from .quantities import FreeQuantity

__all__ = ["ScenarioModel"]


class _Refused(Exception):
    """A value the scenario, the parameters or the inputs refuse (carries their error)."""


class ScenarioModel:
    """The record's channels as the model predicts them, for values of the free quantities.

    Parameters
    ----------
    scenario : Scenario
        The run the record was made in.
    free : sequence of FreeQuantity
        The quantities whose values :meth:`predict` takes, in order.
    names : sequence of str
        The channels to predict (``g<k>``: the gap sensor's reading ``c_k + hs_k`` [m],
        ``i<k>`` [A], ``a<k>`` [m/s^2]).
    t_eval : ndarray, shape (n,), [s]
        The record's time base, within the scenario's run.

    Attributes
    ----------
    simulations : int
        Cases simulated so far.
    failure : MaglevError or None
        Why the last case of the last :meth:`predict` that failed did: the error of a refused
        value, or a :class:`~maglevsim.errors.StabilityError` for an unstable loop.
    """

    def __init__(self, scenario: Scenario, free: Sequence[FreeQuantity], names: Sequence[str], t_eval: np.ndarray):
        self.scenario, self.free, self.names = scenario, list(free), list(names)
        self.t = scenario.time()
        self.generic = [q for q in free if q.param is None and q.jump is None]
        self.static = None
        if not self.generic and not any(q.param == "l_v" for q in free):
            inp = corner_inputs(scenario.guideway, scenario.motion, self.t, scenario.params.l_v,
                                scenario.sensor_offset, ())
            self.static = (inp.h, inp.hs)
        # linear interpolation from the simulation's grid onto the record's time base
        idx = np.clip(np.searchsorted(self.t, t_eval, side="right") - 1, 0, self.t.size - 2)
        w = (t_eval - self.t[idx]) / (self.t[idx + 1] - self.t[idx])
        self.idx, self.w = idx, np.clip(w, 0.0, 1.0)
        # the record on the simulation's own samples (the usual case): no interpolation
        self.rows = np.searchsorted(self.t, t_eval) if np.all(np.isin(t_eval, self.t)) else None
        self.outputs = sorted({(f"c{n[1]}" if n[0] == "g" else n) for n in names})
        self.simulations = 0
        self.failure: MaglevError | None = None

    def _case(self, x: np.ndarray):
        sc = self.scenario
        try:
            if self.generic:
                sc = sc.with_values({q.name: q.written(v) for q, v in zip(self.free, x)
                                     if q.param is None and q.jump is None})
            changes = {q.param: float(v) for q, v in zip(self.free, x) if q.param is not None}
            params = sc.params.replace(**changes) if changes else sc.params
            jumps = list(sc.jumps)
            for q, v in zip(self.free, x):
                if q.jump is not None:
                    i, attr = q.jump
                    jumps[i] = dataclasses.replace(jumps[i], **{attr: float(v)})
            if self.static is not None:
                h, hs = self.static[0].copy(), self.static[1].copy()
                for j in jumps:
                    hj = j.inputs(self.t)
                    h += hj
                    hs += hj
            else:
                inp = corner_inputs(sc.guideway, sc.motion, self.t, params.l_v, sc.sensor_offset, jumps)
                h, hs = inp.h, inp.hs
        except MaglevError as exc:
            raise _Refused(exc) from None
        return params, h, hs

    def predict(self, X: np.ndarray) -> list[np.ndarray | None]:
        """Predicted channels for each row of values.

        Parameters
        ----------
        X : ndarray, shape (B, p), [SI units of the free quantities]
            Values of the free quantities, one case per row.

        Returns
        -------
        list of (ndarray, shape (n, C)) or None, length B
            The channels on ``t_eval``; None where the model fails (an unstable loop, a value the
            scenario refuses: :attr:`failure` says which).
        """
        out: list[np.ndarray | None] = [None] * len(X)
        groups: dict[tuple, list] = {}
        for b, x in enumerate(X):
            try:
                params, h, hs = self._case(x)
            except _Refused as exc:
                self.failure = exc.args[0]
                continue
            key = tuple(getattr(params, f.name) for f in dataclasses.fields(params))
            groups.setdefault(key, [params, []])[1].append((b, h, hs))
        for params, cases in groups.values():
            separate = any(not np.array_equal(h, hs) for _, h, hs in cases)
            try:
                sys = closed_loop(params, separate_sensor_input=separate, on_unstable="ignore")
            except MaglevError as exc:
                self.failure = exc
                continue
            if not sys.is_stable():
                self.failure = StabilityError(f"{self.scenario.where}: the closed loop is unstable")
                continue
            U = np.stack([np.hstack([h, hs]) if separate else h for _, h, hs in cases])
            x0 = np.linalg.solve(sys.A, -sys.B @ U[:, 0, :].T).T       # steady state at t = 0 (run_scenario)
            res = simulate(sys, self.t, U, hold="foh", x0=x0 if np.any(U[:, 0, :]) else None, outputs=self.outputs)
            self.simulations += len(cases)
            for j, (b, h, hs) in enumerate(cases):
                cols = []
                for n in self.names:
                    k = int(n[1])
                    y = res.y[j, :, self.outputs.index(f"c{k}" if n[0] == "g" else n)]
                    if n[0] == "g":
                        y = y + hs[:, k - 1]
                    cols.append(y[self.rows] if self.rows is not None
                                else y[self.idx] * (1 - self.w) + y[self.idx + 1] * self.w)
                out[b] = np.column_stack(cols)
        return out
