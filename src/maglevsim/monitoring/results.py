"""What the estimators return, and how it is written: joints, profiles, notes."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..io import atomic_write, atomic_write_text, output_folder

__all__ = ["StepEstimate", "Estimate", "robust_std", "onboard", "ONBOARD_MIN_SAMPLES", "ONBOARD_UNIFORM"]

#: Fewest samples of an onboard record.
ONBOARD_MIN_SAMPLES = 16
#: Relative tolerance on the evenness of an onboard record's sample steps.
ONBOARD_UNIFORM = 1e-3


def onboard(record):
    """The record, if an estimator can use it: evenly spaced, complete, with a speed.

    Parameters
    ----------
    record : maglevsim.records.Record
        The onboard record.

    Returns
    -------
    maglevsim.records.Record
        ``record``.

    Raises
    ------
    RecordError
        Fewer than :data:`ONBOARD_MIN_SAMPLES` samples, uneven steps (beyond :data:`ONBOARD_UNIFORM`
        of the step: resample first), a missing sample, or no speed.
    """
    return record.require(uniform=ONBOARD_UNIFORM, min_samples=ONBOARD_MIN_SAMPLES, complete=True, speed=True)


def robust_std(x: np.ndarray) -> float:
    """Standard deviation from the median absolute deviation (robust to sparse steps).

    Parameters
    ----------
    x : ndarray, shape (n,)
        Samples, any unit.

    Returns
    -------
    float
        ``1.4826 median |x - median x|``, in the unit of ``x``.
    """
    x = np.asarray(x, dtype=float)
    d = x - np.median(x)
    np.abs(d, out=d)
    return float(1.4826 * np.median(d, overwrite_input=True))       # d is this function's own


@dataclass(frozen=True)
class StepEstimate:
    """One detected joint step.

    Parameters
    ----------
    rail : str
        ``"left"`` (corners 1, 2) or ``"right"`` (corners 3, 4).
    x : float, [m]
        Guideway position of the step (where the front magnet meets it).
    height : float, [m]
        Positive widens the gap (the rail surface steps away from the magnet).
    height_std : float, [m]
        One standard deviation of ``height``.
    t : float, [s]
        When the front magnet met it.
    x_std : float, [m]
        One standard deviation of ``x`` from the speed's error (the distance integrated from the
        record's start); NaN: not estimated.
    """

    rail: str
    x: float
    height: float
    height_std: float
    t: float
    x_std: float = float("nan")


@dataclass(frozen=True, eq=False)
class Estimate:
    """The result of an estimator.

    Parameters
    ----------
    method : str
    joints : tuple of StepEstimate, sorted by rail then position
    x : ndarray, shape (n,), [m]
        Positions of the estimated profile.
    profile : ndarray, shape (n, 2), [m]
        Estimated left and right rail profiles, relative (their mean is arbitrary).
    band : (float, float), [m]
        Wavelengths the profile claims, shortest and longest (steps: every wavelength).
    notes : tuple of str
        What could not be estimated from the channels given, and other remarks.
    channels : tuple of str
        Channels used.
    info : dict
        Method-specific figures (runtime, candidates, noise estimates), written to ``estimate.json``.
    profile_std : ndarray, shape (n, 2), [m], optional
        One standard deviation of each point of ``profile`` (its error within ``band``), from the
        method's own error model; written as ``left_std``, ``right_std``.
    """

    method: str
    joints: tuple[StepEstimate, ...]
    x: np.ndarray
    profile: np.ndarray
    band: tuple[float, float]
    notes: tuple[str, ...] = ()
    channels: tuple[str, ...] = ()
    info: dict = field(default_factory=dict)
    profile_std: np.ndarray | None = None

    def joints_on(self, rail: str) -> list[StepEstimate]:
        """The joints on one rail, in position order.

        Parameters
        ----------
        rail : str
            ``"left"`` or ``"right"``.

        Returns
        -------
        list of StepEstimate
        """
        return [j for j in self.joints if j.rail == rail]

    def write(self, out: str | Path, *, profile: bool = True) -> None:
        """Write ``joints.csv`` (rail, x, height, height_std, and x_std where the method gives it), ``profile.csv`` (x, left, right, and
        left_std, right_std where the method gives them) and
        ``estimate.json`` (method, band, notes), as one folder with its ``manifest.json``
        (:func:`maglevsim.io.output_folder`; inside an ``output_folder`` block of ``out``, into the
        folder being built).

        Parameters
        ----------
        out : str or Path
            Folder: new, empty or a previous output folder (replaced).
        profile : bool
            False: ``profile.csv`` is not written here (the caller writes it into the same output
            folder, as :func:`maglevsim.monitoring.smoother.chunked.estimate_chunked` does core by core).
        """
        out = Path(out)
        lines = ["rail,x,height,height_std"]
        lines += [f"{j.rail},{j.x:.6f},{j.height:.9e},{j.height_std:.3e}" for j in self.joints]
        if any(np.isfinite(j.x_std) for j in self.joints):     # the position's error bar, where known
            lines = [lines[0] + ",x_std"] + [f"{line},{j.x_std:.3e}" for line, j in zip(lines[1:], self.joints)]
        table = np.column_stack([self.x, self.profile])
        header = "x,left,right"
        if self.profile_std is not None:
            table = np.column_stack([table, self.profile_std])
            header += ",left_std,right_std"

        def write_profile(tmp):
            np.savetxt(tmp, table, delimiter=",", header=header, comments="", fmt="%.9g")

        meta = {"method": self.method, "band_m": list(self.band), "notes": list(self.notes),
                "channels": list(self.channels), "joints": len(self.joints), **self.info}
        with output_folder(out, "estimate"):
            atomic_write_text(out / "joints.csv", "\n".join(lines) + "\n")
            if profile:
                atomic_write(out / "profile.csv", write_profile)
            atomic_write_text(out / "estimate.json", json.dumps(meta, indent=2) + "\n")
