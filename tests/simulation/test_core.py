"""Simulation against scipy.signal.lsim, the jump of eq. 19, results and files."""

import numpy as np
import pandas as pd
import pytest
import scipy.signal

from maglevsim import InputError, jump, simulate


def test_jump_shape_and_values():
    t = np.linspace(0, 1, 1001)
    h = jump(t, 2, 1e-3, 0.5, 0.2, 0.02)
    assert h.shape == (1001, 4)
    assert np.all(h[:, [0, 2, 3]] == 0)
    assert np.all(h[t <= 0.5, 1] == 0) and np.allclose(h[t >= 0.6, 1], 1e-3)
    # half height at half the transition (v t = lambda / 2)
    assert h[np.argmin(np.abs(t - 0.55)), 1] == pytest.approx(0.5e-3)
    with pytest.raises(InputError, match="corner"):
        jump(t, 5, 1e-3, 0.5, 0.2)
    with pytest.raises(InputError, match="speed"):
        jump(t, 1, 1e-3, 0.5, 0.0)


@pytest.mark.parametrize("hold", ["zoh", "foh"])
def test_matches_lsim(loop, hold):
    t = np.arange(0, 0.3, 1e-4)
    h = jump(t, 2, 1e-3, 0.05, 0.2) + jump(t, 3, -0.4e-3, 0.1, 1.0)
    x0 = np.random.default_rng(3).normal(size=loop.n_states) * 1e-4
    res = simulate(loop, t, h, hold=hold, x0=x0)
    _, y_ref, _ = scipy.signal.lsim((loop.A, loop.B, loop.C, loop.D), h, t, X0=x0, interp=(hold == "foh"))
    err = np.max(np.abs(res.y - y_ref), axis=0) / np.max(np.abs(y_ref), axis=0)
    assert np.max(err) < 1e-9


def test_paper_run_settles_to_statics(loop, params):
    t = np.linspace(0, 5, 5001)
    res = simulate(loop, t, jump(t, 2, 1e-3, 2.5, 0.2))
    assert res["c2"][-1] == pytest.approx(-0.75e-3, rel=1e-6)
    assert res["g3"][-1] == pytest.approx(0.25e-3, rel=1e-6)
    assert res["i2"][-1] == pytest.approx(params.K_amp * params.K_p * params.K_sense * 0.25e-3, rel=1e-6)
    assert res.units["i2"] == "A"
    assert res.channel("a1")[1] == "m/s^2"


def test_result_files(loop, tmp_path):
    t = np.linspace(0, 0.05, 51)
    res = simulate(loop, t, jump(t, 1, 1e-3, 0.01, 1.0))
    f = tmp_path / "r.csv"
    res.to_csv(f)
    first = f.read_text().splitlines()[0]
    assert first == ",".join(("t",) + loop.outputs)
    back = pd.read_csv(f)
    assert np.allclose(back["c1"].to_numpy(), res["c1"], rtol=1e-8, atol=1e-15)
    df = res.to_dataframe()
    assert list(df.columns) == ["t", *loop.outputs]
    assert list(tmp_path.iterdir()) == [f]         # nothing left beside it


def test_output_selection(loop):
    t = np.linspace(0, 0.05, 101)
    h = jump(t, 1, 1e-3, 0.01, 1.0)
    full = simulate(loop, t, h)
    part = simulate(loop, t, h, outputs=["i3", "c1"])
    assert part.outputs == ("i3", "c1")
    assert np.allclose(part["i3"], full["i3"]) and np.allclose(part["c1"], full["c1"])
    with pytest.raises(InputError, match="not an output"):
        simulate(loop, t, h, outputs=["q9"])


def test_continuation_from_x_final(loop):
    t = np.linspace(0, 0.1, 1001)
    h = jump(t, 4, 1e-3, 0.02, 0.5)
    whole = simulate(loop, t, h)
    first = simulate(loop, t[:500], h[:500])
    second = simulate(loop, t[499:], h[499:], x0=first.x_final)
    joined = np.vstack([first.y, second.y[1:]])
    assert np.max(np.abs(joined - whole.y)) < 1e-10 * np.max(np.abs(whole.y))


def test_bad_inputs(loop):
    t = np.linspace(0, 1, 11)
    h = np.zeros((11, 4))
    with pytest.raises(InputError, match="evenly spaced"):
        simulate(loop, np.r_[t[:5], t[5:] + 0.01], h)
    with pytest.raises(InputError, match=r"expected shape \(N, 4\)"):
        simulate(loop, t, np.zeros((10, 4)))
    with pytest.raises(InputError, match=r"expected shape"):
        simulate(loop, t, np.zeros((11, 3)))
    with pytest.raises(InputError, match=r"expected shape"):
        simulate(loop, t, np.zeros(11))
    bad = h.copy(); bad[3, 1] = np.nan
    with pytest.raises(InputError, match="finite"):
        simulate(loop, t, bad)
    with pytest.raises(InputError, match="hold"):
        simulate(loop, t, h, hold="cubic")
    with pytest.raises(InputError, match="x0"):
        simulate(loop, t, h, x0=np.zeros(3))


def test_outputs_have_the_usual_permissions(loop, tmp_path):
    import os
    import stat

    t = np.linspace(0, 0.01, 11)
    simulate(loop, t, np.zeros((11, 4))).to_csv(tmp_path / "r.csv")
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE((tmp_path / "r.csv").stat().st_mode) == 0o666 & ~mask
