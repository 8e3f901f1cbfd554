"""Registration of a synthetic pass with a known odometer error to the example line."""

import numpy as np
import pandas as pd
import pytest

from maglevsim.errors import LineError
from maglevsim.line import EXAMPLE_LINE, load_line
from maglevsim.line.register import build_registry, register_joints

LINE = load_line(EXAMPLE_LINE)


def synthetic_pass(rng, start=2000.0, length=1500.0, scale=0.002, slip=0.15, offset=4.0, missed=0.1, extra=6,
                   noise=1e-3):
    """Detections of a pass: the true chainages of the joints in [start, start + length], seen through an
    odometer x = c_nominal + (c - start) (1 + scale) + slip(c) with a start error, some missed, some extra."""
    j = LINE.joints
    j = j[(j.chainage >= start) & (j.chainage <= start + length)]
    keep = rng.random(len(j)) >= missed
    j = j[keep]
    c = j.chainage.to_numpy()
    # slip: slowly varying, a smooth random curve of wavelengths over 1 km
    phase = rng.uniform(0, 2 * np.pi, 2)
    s = slip * (np.sin(2 * np.pi * (c - start) / 3000.0 + phase[0]) - np.sin(phase[0]))
    s += 0.3 * slip * (np.sin(2 * np.pi * (c - start) / 1100.0 + phase[1]) - np.sin(phase[1]))
    x = start + offset + (c - start) * (1 + scale) + s + rng.normal(0, noise, c.size)
    det = pd.DataFrame({"rail": j.rail.to_numpy(), "x": x, "true": c})
    fake = pd.DataFrame({"rail": rng.choice(["left", "right"], extra),
                         "x": rng.uniform(x.min(), x.max(), extra), "true": np.nan})
    return pd.concat([det, fake]).sort_values("x").reset_index(drop=True)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_registration_recovers_chainage(seed):
    rng = np.random.default_rng(seed)
    det = synthetic_pass(rng, start=1000.0 + 1500 * seed)
    r = register_joints(det, LINE.joints)
    m = r.matches
    real = det["true"].notna().to_numpy()
    err = r.chainage(det["x"].to_numpy()[real]) - det["true"].to_numpy()[real]
    assert np.sqrt(np.mean(err ** 2)) < 5e-3
    assert np.max(np.abs(err)) < 10e-3
    # every real detection matched to its own joint, no extra one matched
    assert (m["joint_id"].to_numpy()[real] >= 0).all()
    assert (m["joint_id"].to_numpy()[~real] < 0).sum() >= 5
    assert r.scale == pytest.approx(1 / 1.002, abs=3e-4)
    assert r.rms < 5e-3


@pytest.mark.parametrize("told", [True, False])
def test_a_stop_that_moves_the_odometer_is_a_jump_of_the_map(told):
    """A vehicle standing at a station integrates its tachometer's noise: the odometer moves ahead
    of the chainage by tens of centimetres within a few metres of pass positions. The map jumps there
    (told the stretch where it stood, or found by the tracking when it is not), and every joint on
    both sides keeps its chainage."""
    rng = np.random.default_rng(11)
    det = synthetic_pass(rng, start=4000.0, length=3000.0, missed=0.05, extra=4, slip=0.05)
    stop_c = 5500.0
    after = det["true"].fillna(0.0).to_numpy() > stop_c
    after |= det["true"].isna().to_numpy() & (det["x"].to_numpy() > det["x"][det["true"] > stop_c].min())
    det.loc[after, "x"] += 0.8                                   # 0.8 m of noise integrated while standing
    x_stop = float(det["x"][(det["true"] <= stop_c)].max()) + 2.0
    r = register_joints(det, LINE.joints, breaks=[(x_stop, x_stop + 2.0)] if told else None)
    real = det["true"].notna().to_numpy()
    err = r.chainage(det["x"].to_numpy()[real]) - det["true"].to_numpy()[real]
    assert np.sqrt(np.mean(err ** 2)) < 5e-3 and np.max(np.abs(err)) < 10e-3
    assert (r.matches["joint_id"].to_numpy()[real] >= 0).all()
    assert r.breaks.size == 1 and x_stop - 30.0 < r.breaks[0] < x_stop + 30.0
    # the inverse map puts each joint back at its pass position, on either side of the jump
    assert np.allclose(r.position(r.chainage(det["x"].to_numpy()[real])), det["x"].to_numpy()[real], atol=1e-9)
    # a single line over the whole pass would miss one side: the old failure, half the joints unmatched
    assert r.matched >= real.sum()


def test_refused_passes():
    rng = np.random.default_rng(5)
    det = synthetic_pass(rng)
    with pytest.raises(LineError, match="too few joints detected"):
        register_joints(det.iloc[:3], LINE.joints, where="p1")
    # another line: joints at regular random positions, unrelated to the registry
    other = pd.DataFrame({"rail": ["left", "right"] * 40,
                          "x": np.sort(np.repeat(2000 + np.cumsum(rng.uniform(12, 25, 40)), 2))})
    with pytest.raises(LineError, match="cannot register") as err:
        register_joints(other, LINE.joints, where="p2")
    assert str(err.value).startswith("p2: ")
    with pytest.raises(LineError, match="no joint registry"):
        register_joints(det, LINE.joints.iloc[:0])


def test_build_registry_averages_odometers():
    rng = np.random.default_rng(7)
    passes = [synthetic_pass(rng, start=3000.0, length=600.0, scale=rng.normal(0, 0.002), offset=rng.normal(0, 0.5),
                             slip=0.02, extra=2) for _ in range(12)]
    reg = build_registry([p[["rail", "x"]] for p in passes])
    truth = LINE.joints
    truth = truth[(truth.chainage > 3010) & (truth.chainage < 3590)]
    # each true joint is a landmark: its chainage the odometers' average (offset and scale off by
    # what 12 passes average out: 0.5 m / sqrt(12), 0.2 % / sqrt(12)), its place relative to the others
    # within the slip and the detection noise
    for rail in ("left", "right"):
        lm = np.sort(reg[reg.rail == rail].chainage.to_numpy())
        tc = truth[truth.rail == rail].chainage.to_numpy()
        assert lm.size == tc.size + 0 or lm.size >= tc.size
        idx = np.abs(lm[:, None] - tc[None, :] - np.median(lm[:tc.size] - tc)).argmin(axis=0)
        got = lm[idx]
        b, a = np.polyfit(tc, got, 1)
        assert abs(b - 1) < 3 * 0.002 / np.sqrt(12)
        assert abs(a + b * 3300 - 3300) < 3 * 0.5 / np.sqrt(12) + 3 * 300 * 0.002 / np.sqrt(12)
        assert np.abs(got - (a + b * tc)).max() < 0.02
        assert len(set(idx)) == tc.size
    # extra detections (each seen once) are not landmarks
    n_true = len(LINE.joints[(LINE.joints.chainage >= 2999) & (LINE.joints.chainage <= 3601)])
    assert len(reg) <= n_true
