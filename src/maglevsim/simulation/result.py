"""Simulation results: channels by name, with units, and their files."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from ..errors import InputError
from ..io import atomic_write

__all__ = ["Result"]


@dataclass(frozen=True, eq=False)
class Result:
    """Outputs of a simulation.

    Parameters
    ----------
    t : ndarray, shape (N,), [s]
    y : ndarray, shape (N, p) or (B, N, p)
        The selected outputs, SI units; a batch carries its axis first.
    outputs : tuple of str, length p
    units : dict str -> str
    x_final : ndarray, shape (n,) or (B, n)
        State at the last sample ``t[-1]`` (in the system's realization). A run continues
        exactly from there with ``x0=x_final`` on a time vector starting at ``t[-1]``.
    """

    t: np.ndarray
    y: np.ndarray
    outputs: tuple[str, ...]
    units: Mapping[str, str] = field(default_factory=dict)
    x_final: np.ndarray | None = None

    def __getitem__(self, name: str) -> np.ndarray:
        """Channel ``name``: shape (N,) or (B, N), in ``self.units[name]``."""
        try:
            k = self.outputs.index(name)
        except ValueError:
            raise KeyError(f"{name!r}: not a channel of this result; channels: {', '.join(self.outputs)}") from None
        return self.y[..., k]

    def __contains__(self, name: str) -> bool:
        return name in self.outputs

    @property
    def batch(self) -> int | None:
        """Batch size, or None for a single record."""
        return self.y.shape[0] if self.y.ndim == 3 else None

    def channel(self, name: str) -> tuple[np.ndarray, str]:
        """``(values, unit)`` of one channel.

        Parameters
        ----------
        name : str
            One of :attr:`outputs`.

        Returns
        -------
        values : ndarray, shape (N,) or (B, N), SI units
        unit : str
        """
        return self[name], self.units.get(name, "")

    def record(self, b: int) -> "Result":
        """Record ``b`` of a batch, as a single-record result.

        Parameters
        ----------
        b : int
            Index along the batch axis.

        Returns
        -------
        Result
        """
        if self.y.ndim != 3:
            raise InputError("record: this result is a single record, not a batch")
        xf = None if self.x_final is None else self.x_final[b]
        return Result(self.t, self.y[b], self.outputs, self.units, xf)

    def to_dataframe(self):
        """A pandas DataFrame with column ``t`` then one column per channel (SI units)."""
        import pandas as pd

        if self.y.ndim != 2:
            raise InputError("to_dataframe: a batch has no single table; take .record(b) first")
        data = {"t": self.t}
        data.update({name: self.y[:, k] for k, name in enumerate(self.outputs)})
        return pd.DataFrame(data)

    def to_csv(self, path: str | os.PathLike) -> None:
        """Write ``t, c1, ..., theta`` (header row of names, SI units; see docs/manual), atomically.

        Parameters
        ----------
        path : str or os.PathLike
        """
        if self.y.ndim != 2:
            raise InputError("to_csv: a batch has no single table; take .record(b) first")
        header = ",".join(("t",) + self.outputs)
        table = np.column_stack([self.t, self.y])

        def write(tmp):
            np.savetxt(tmp, table, delimiter=",", header=header, comments="", fmt="%.10g")

        atomic_write(path, write)
