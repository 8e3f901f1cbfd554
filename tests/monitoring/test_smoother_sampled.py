"""The smoother's model of a digital controller (maglevsim.monitoring.smoother.sampled), against the
analysis of the sampled loop, the continuous loop's statics, and records of the sampled truth."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
import scipy.signal

from maglevsim.analysis.sampled import sampled_closed_loop
from maglevsim.loop import closed_loop
from maglevsim.monitoring.smoother import SmootherOptions, estimate_smoother
from maglevsim.monitoring.smoother.sampled import resampled, sampled_smoother_model
from maglevsim.parameters import Parameters
from maglevsim.records import Record

CHANNELS = tuple(f"{c}{k}" for c in "gia" for k in range(1, 5))
NOISE = np.array([2e-6] * 4 + [0.02] * 4 + [0.02] * 4)


@pytest.mark.parametrize("tau_s", [0.05e-3, 0.7e-3])          # within one period, and past it
def test_the_loop_part_has_the_poles_of_the_sampled_closed_loop(tau_s):
    """The model's transition, less the rails, disturbance and biases (their own poles), is the
    sampled closed loop of maglevsim.analysis (assembled independently from fidelity's parts)."""
    p = Parameters.paper().replace(tau_s=tau_s)
    m = sampled_smoother_model(p, CHANNELS, 20.0, 1820.0, NOISE)
    ref = np.sort_complex(np.linalg.eigvals(sampled_closed_loop(p, 1820.0).A))
    lam = np.linalg.eigvals(m.F)
    T = 1.0 / 1820.0
    own = []                                        # the processes': rails (a, b), disturbance, bias
    from maglevsim.monitoring.smoother.model import RAIL_SPECTRUM
    _, om_c, om_r = RAIL_SPECTRUM
    for rate, count in ((20.0 * om_r, 4), (20.0 * om_c, 4), (1 / 0.2, 3), (1 / 1000.0, 4)):
        own += [np.exp(-rate * T)] * count
    rest = list(lam)
    for z in own:                                   # take the processes' poles out
        rest.pop(int(np.argmin(np.abs(np.array(rest) - z))))
    rest = np.sort_complex(np.array(rest))
    assert rest.size == ref.size
    # both sorted; a pole at the origin of either (the delay line) is matched with a tolerance
    assert np.max(np.abs(rest - ref)) < 1e-6


def test_a_constant_rail_gives_the_continuous_loops_statics():
    """At DC the hold and the Tustin PD have the continuous ones' gain: a constant rail under each
    corner gives, at the sampling instants, the continuous closed loop's steady channels."""
    p = Parameters.paper()
    m = sampled_smoother_model(p, CHANNELS, 20.0, 1820.0, NOISE)
    n = m.n
    rails = list(m.rail_rows)
    moving = [j for j in range(n) if j not in rails and j not in [r + 1 for r in rails]]
    F_mm = m.F[np.ix_(moving, moving)]
    F_mr = m.F[np.ix_(moving, rails)]
    x = np.linalg.solve(np.eye(len(moving)) - F_mm, F_mr)        # per unit scaled rail
    dc = (m.H[:, moving] @ x + m.H[:, rails]) / m.rail_unit[None, :]   # per metre of rail
    L = closed_loop(p)
    rows = [L.outputs.index(c) for c in CHANNELS]
    ref = (L.D - L.C @ np.linalg.solve(L.A, L.B))[rows]
    gi = [j for j, c in enumerate(CHANNELS) if c[0] in "gi"]
    scale = np.max(np.abs(ref[gi]), axis=1, keepdims=True)
    assert np.max(np.abs(dc[gi] - ref[gi]) / scale) < 1e-5
    # the accelerations vanish at DC (to the rail's own drift over a step: 1e-5 m/s^2 per mm)
    acc = [j for j, c in enumerate(CHANNELS) if c[0] == "a"]
    assert np.max(np.abs(ref[acc])) < 1e-9 and np.max(np.abs(dc[acc])) < 1e-2


def _sampled_truth_record(kind: str):
    base = tomllib.loads((Path(__file__).resolve().parents[2] / "examples" / "bench_base.toml").read_text())
    base["model"] = {"kind": kind, "sample_rate": "1.82 kHz", "discretization": "tustin"}
    if kind == "sampled-nonlinear":
        base["model"].update(contact_gap="0 mm", on_contact="stop")
    base["run"].update(duration="4 s", sample_rate="10 kHz", speed="20 m/s")
    base["guideway"]["joints"] = {"spacing": "12 m", "height": {"uniform": ["0.1 mm", "1 mm"]}, "seed": 3}  # both rails
    base["noise"]["logger"] = {"anti_aliasing": "fir"}
    base["noise"].pop("acceleration_drift", None)
    base["noise"]["acceleration_bias"] = "0 m/s^2"
    from maglevsim.scenario.model import Scenario
    from maglevsim.scenario.run import run_scenario

    run = run_scenario(Scenario.from_dict(base, where="test"))
    ms = run.measured
    return Record(ms.t, {n[:-5]: ms[n] for n in ms.outputs if n.endswith("_meas") and n != "speed_meas"}, 20.0, 0.0,
                  kind)


def test_on_a_record_of_the_sampled_loop_the_innovations_are_the_models():
    """On a record of the linear sampled loop (fidelity's simulation, its noise known), the sampled
    model's innovations have about the covariance it predicts (reduced chi-square 1.7: the logger's
    FIR and the resampling colour the noise a little); the continuous loop misfits them 16 times."""
    rec = _sampled_truth_record("sampled")
    noise = {"gap": 2e-6, "current": 0.02, "acceleration": 0.02}
    exact = estimate_smoother(rec, options=SmootherOptions(controller_rate=1820.0, noise=noise), calibrate="off")
    approx = estimate_smoother(rec, options=SmootherOptions(noise=noise, joint_window=None), calibrate="off")
    assert exact.info["innovation_chi2"] < 2.5
    assert approx.info["innovation_chi2"] > 8 * exact.info["innovation_chi2"]


def test_resampled_is_scipys_resample_poly_to_the_last_bit():
    """The record at the controller's rate (:func:`resampled`) is ``scipy.signal.resample_poly`` along
    the samples, bit for bit: ratios down (2 kHz to 1.82 kHz), up, reducible and whole, records from
    one sample to longer than the filter, one channel to twelve."""
    rng = np.random.default_rng(9)
    for n, m in ((1, 2), (7, 1), (300, 3), (20011, 12)):
        y = rng.standard_normal((n, m))
        for up, down in ((91, 100), (1, 3), (3, 2), (8, 1), (182, 200), (2, 2)):
            expected = scipy.signal.resample_poly(y, up, down, axis=0)
            got = resampled(y, up, down)
            assert got.shape == expected.shape and np.array_equal(got, expected), (n, m, up, down)
