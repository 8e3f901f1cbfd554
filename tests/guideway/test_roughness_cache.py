"""The random profile's grid cache: a profile read through blocks summed for earlier queries (of
other scenarios on the same guideway) equals the one summed afresh, bit for bit, and the cache
stays within its bound."""

import numpy as np

from maglevsim.guideway import roughness
from maglevsim.guideway.roughness import RandomIrregularity, _GridCache
from maglevsim.spectra import spectrum_preset


def _profile(x, seed=1):
    return RandomIrregularity(spectrum_preset("german-low"), (1.0, 80.0), seed, 0.5).profile(x)


def test_a_profile_from_cached_blocks_equals_one_summed_afresh():
    rng = np.random.default_rng(7)
    queries = [np.sort(rng.uniform(lo, lo + length, 3000)) for lo, length in
               ((-40.0, 300.0), (100.0, 60.0), (-600.0, 2000.0), (5000.0, 900.0))]
    roughness._GRID.clear()
    fresh = []
    for x in queries:                     # each one summed with nothing cached
        roughness._GRID.clear()
        fresh.append(_profile(x))
    for x, ref in zip(queries[::-1], fresh[::-1]):      # overlapping queries, later ones from the cache
        np.testing.assert_array_equal(_profile(x), ref)
    other = _profile(queries[0], seed=2)                 # another guideway is not read from this one's blocks
    assert not np.array_equal(other, fresh[0])
    roughness._GRID.clear()


def test_the_cache_drops_the_least_recently_used_block():
    cache = _GridCache(limit=3)
    for b in range(3):
        cache.put(("k",), b, np.full(2, float(b)))
    assert cache.get(("k",), 0) is not None               # 0 used: 1 is now the oldest
    cache.put(("k",), 3, np.zeros(2))
    assert cache.get(("k",), 1) is None and len(cache.blocks) == 3
    assert [cache.get(("k",), b)[0] for b in (0, 2)] == [0.0, 2.0]
    assert not cache.get(("k",), 0).flags.writeable        # shared values cannot be changed in place


def test_a_profile_is_the_same_whatever_the_blas_threads():
    """The campaign's workers run one BLAS thread, ``run_scenario`` in a user's session as many as
    the library likes: their profiles (and so their datasets) are the same, bit for bit."""
    import threadpoolctl

    x = np.linspace(-50.0, 2500.0, 40_000)
    roughness._GRID.clear()
    with threadpoolctl.threadpool_limits(limits=1, user_api="blas"):
        one = _profile(x)
    roughness._GRID.clear()
    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        two = _profile(x)
    roughness._GRID.clear()
    np.testing.assert_array_equal(one, two)
