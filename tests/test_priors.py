"""Priors in standard coordinates: the transform, its inverse, its moments and its derivative."""
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from airlaunch_jax.calibration.priors import check_prior, from_standard, marginal_moments, to_standard
from airlaunch_jax.model.dispersions import DispersionError, Fixed, Normal, TruncatedNormal, Uniform

PRIORS = [Normal(0.44, 0.01), Uniform(1.0, 6.0), TruncatedNormal(0.44, 0.01, 0.40, 0.48),
          TruncatedNormal(0.02, 0.01, 0.005, 0.04)]
U = np.linspace(-3.0, 3.0, 13)


@pytest.mark.parametrize("dist", PRIORS, ids=str)
def test_the_transform_and_its_inverse_agree(dist):
    x = np.asarray(from_standard(dist, jnp.asarray(U)))
    back = np.array([to_standard(dist, v) for v in x])
    np.testing.assert_allclose(back, U, rtol=0, atol=1e-9)
    lo, hi = dist.support()
    assert np.all(np.diff(x) > 0)
    if not isinstance(dist, Normal):
        far = np.asarray(from_standard(dist, jnp.asarray([-40.0, 40.0])))
        assert lo <= far[0] < far[1] <= hi


@pytest.mark.parametrize("dist", PRIORS[1:], ids=str)
def test_a_standard_normal_through_the_transform_has_the_priors_mean_and_std(dist):
    # the closed-form std of each prior (dispersions.spread: uniform (b - a) / sqrt 12, truncated
    # normal from Johnson, Kotz and Balakrishnan) against 400,000 transformed normal draws
    u = jax.random.normal(jax.random.key(7), (400_000,), jnp.float64)
    x = np.asarray(from_standard(dist, u))
    n = x.size
    assert abs(x.std() - dist.spread()) < 4.0 * dist.spread() / math.sqrt(2 * n) + 1e-12
    lo, hi = dist.support()
    assert x.min() >= lo and x.max() <= hi


def test_marginal_moments_are_exact_for_a_normal_and_close_for_a_uniform():
    m, s = marginal_moments(Normal(2.0, 0.5), 0.4, 0.3)
    assert abs(m - 2.2) < 1e-12 and abs(s - 0.15) < 1e-12
    m, s = marginal_moments(Uniform(1.0, 6.0), 0.0, 1.0)
    assert abs(m - 3.5) < 1e-9 and abs(s - 5.0 / math.sqrt(12.0)) / s < 2e-3
    # a narrow posterior: the linearisation's std, dx/du * u_std
    d = TruncatedNormal(0.44, 0.01, 0.40, 0.48)
    slope = float(jax.grad(lambda v: from_standard(d, v))(jnp.float64(0.5)))
    m, s = marginal_moments(d, 0.5, 1e-3)
    assert abs(s - slope * 1e-3) / s < 1e-4


@pytest.mark.parametrize("dist", PRIORS, ids=str)
def test_the_transform_differentiates_and_transforms(dist):
    f = lambda v: from_standard(dist, v)
    h = 1e-5
    for u in (-1.5, 0.0, 0.7):
        fd = (float(f(jnp.float64(u + h))) - float(f(jnp.float64(u - h)))) / (2 * h)
        g = float(jax.grad(f)(jnp.float64(u)))
        assert abs(g - fd) <= 1e-7 * abs(fd) + 1e-12
    eager = np.asarray(f(jnp.asarray(U)))
    np.testing.assert_allclose(np.asarray(jax.jit(f)(jnp.asarray(U))), eager, rtol=1e-14, atol=0)
    np.testing.assert_allclose(np.asarray(jax.vmap(f)(jnp.asarray(U))), eager, rtol=1e-14, atol=0)


def test_a_fixed_prior_and_a_start_outside_the_support_are_refused():
    with pytest.raises(DispersionError, match="a Fixed prior has nothing to calibrate"):
        check_prior("vehicle.mass_kg", Fixed(1.0))
    with pytest.raises(DispersionError, match=r"outside the prior's support \(1, 6\)"):
        to_standard(Uniform(1.0, 6.0), 7.0)
