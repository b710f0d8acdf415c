"""The bounded-memory statistics of a Monte Carlo report against NumPy on whole arrays."""
import numpy as np
import pytest

from airlaunch_jax.pictures.montecarlo import convergence_curve, convergence_points
from airlaunch_jax.montecarlo import streamed_quantiles
from airlaunch_jax.montecarlo.stats import _float_of_key, _sortable_keys

LEVELS = (0.0, 0.01, 0.05, 0.25, 0.5, 0.95, 0.99, 1.0)


def _blocks(x, size):
    return lambda: (x[a:a + size] for a in range(0, x.size, size))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_sortable_keys_order_like_the_floats(dtype):
    x = np.array([-np.inf, -3.5, -1e-30, -0.0, 0.0, 1e-30, 2.0, 7.25e10, np.inf], dtype)
    keys = _sortable_keys(x)
    assert np.all(np.diff(keys.astype(np.float64)) >= 0) and keys[3] < keys[4]
    assert np.array_equal(_float_of_key(keys, dtype), x)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("block", [1, 7, 1000, 5000])
def test_streamed_quantiles_equal_numpy_on_the_whole_column(dtype, block):
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.normal(80.0, 20.0, 3000), np.full(40, 81.5), rng.uniform(-1, 1, 200),
                        [np.nan] * 30, [np.inf, -np.inf], [-0.0, 0.0]]).astype(dtype)
    rng.shuffle(x)
    finite = x[np.isfinite(x)]
    got = streamed_quantiles(_blocks(x, block), finite.size, LEVELS, dtype)
    assert np.array_equal(got, np.quantile(finite.astype(float), LEVELS))


def test_streamed_quantiles_of_tiny_and_empty_columns():
    one = np.array([np.nan, 4.5, np.nan], np.float32)
    assert np.array_equal(streamed_quantiles(_blocks(one, 2), 1, LEVELS, np.float32), np.full(len(LEVELS), 4.5))
    none = np.array([np.nan, np.inf], np.float32)
    assert np.all(np.isnan(streamed_quantiles(_blocks(none, 2), 0, LEVELS, np.float32)))


def test_convergence_curve_is_the_cumulative_count_at_log_spaced_n():
    rng = np.random.default_rng(0)
    ok = rng.random(123_457) < 0.3
    n, k = convergence_curve(ok, points=50)
    assert n[0] == 1 and n[-1] == ok.size and np.all(np.diff(n) > 0) and n.size <= 51
    assert np.array_equal(k, np.cumsum(ok)[n - 1])
    assert np.array_equal(convergence_points(10, 4000), np.arange(10))
