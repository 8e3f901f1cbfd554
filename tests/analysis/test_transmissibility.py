"""Transmissibility: kinematics (a = w^2 c), limits, pattern isolation, python-control evaluation."""

import numpy as np
import pytest

from maglevsim.analysis import JUMP_PATTERNS, transmissibility

F = np.array([0.01, 1.0, 10.0, 22.0, 47.0, 200.0, 3000.0, 1e5])


@pytest.mark.parametrize("pattern", list(JUMP_PATTERNS))
def test_acceleration_is_w2_times_clearance(loop, pattern):
    """a = W q'' and c = -W q = g - h, so a_v = w^2 (g_v - 1) per unit jump."""
    t = transmissibility(loop, F, pattern)
    w = 2 * np.pi * F
    assert np.allclose(t["acceleration"], w**2 * (t["gap"] - 1), rtol=1e-8, atol=1e-9)
    # the body follows slowly, stands still fast
    assert abs(t["gap"][0]) < 1e-5 and abs(t["gap"][-1] - 1) < 1e-4


@pytest.mark.parametrize("pattern", list(JUMP_PATTERNS))
def test_pattern_drives_only_its_mode(loop, pattern):
    """Evaluated by python-control: the corner gaps are the pattern times the projected response."""
    v = np.array(JUMP_PATTERNS[pattern], dtype=float)
    s = 2j * np.pi * F
    H = np.asarray(loop.to_control()(s))              # (p, m, n_f)
    gi = [loop.outputs.index(f"g{k}") for k in range(1, 5)]
    g = np.einsum("pmf,m->fp", H[gi], v)
    t = transmissibility(loop, F, pattern)
    assert np.allclose(g, t["gap"][:, None] * v[None, :], rtol=1e-9, atol=1e-12)


def test_bad_pattern(loop):
    from maglevsim import InputError

    with pytest.raises(InputError, match="pattern"):
        transmissibility(loop, F, "yaw-like")
