"""cosine_steps against the direct sum of its steps (maglevsim.inputs)."""

import numpy as np

from maglevsim.inputs import cosine_step, cosine_steps


def test_cosine_steps_is_the_sum_of_its_steps():
    """Overlapping transitions, steps before and after the grid, steps on grid points and negative
    heights: the same as adding every cosine_step over the whole grid, to rounding."""
    rng = np.random.default_rng(7)
    x = np.arange(-1.0, 20.0, 0.0125)
    positions = np.concatenate([rng.uniform(-3.0, 22.0, 40), [0.0, 0.0125 * 400, 19.99, -5.0, 25.0]])
    heights = rng.uniform(-1e-3, 1e-3, positions.size)
    direct = sum(cosine_step(x - p, h, 0.3) for p, h in zip(positions, heights))
    np.testing.assert_allclose(cosine_steps(x, positions, heights, 0.3), direct, rtol=0, atol=1e-15)
    assert np.all(cosine_steps(x, [], [], 0.3) == 0.0)
