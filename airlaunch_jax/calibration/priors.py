"""Priors in standard coordinates: each prior maps a standard normal u to its field's value.

The calibration works in u (`model.standard`), where every prior is N(0, 1): x = F^-1(Phi(u)), the probability
integral transform (e.g. Gelman et al., Bayesian Data Analysis, 3rd ed., 2013, sec. 1.9 on
changes of variables). The negative log prior is then |u|^2 / 2 and the posterior's mode is a
least-squares problem in which the prior enters as the residuals u. A uniform or truncated
normal prior's bounds are never crossed: the transform maps the whole real line inside them.

    normal(m, s):                 x = m + s u
    uniform[a, b]:                x = a + (b - a) Phi(u)
    truncated normal(m, s, a, b): x = m + s Phi^-1(Phi(alpha) + (Phi(beta) - Phi(alpha)) Phi(u)),
                                  alpha = (a - m) / s, beta = (b - m) / s
"""
import math

import jax.numpy as jnp
import numpy as np

from ..model.dispersions import DispersionError, Fixed, Normal, TruncatedNormal, Uniform
from ..model.standard import from_standard, to_standard

__all__ = ["check_prior", "from_standard", "to_standard", "marginal_moments"]

# Gauss-Hermite (probabilists') nodes and weights for a marginal's moments through the
# transform: exact for polynomials of degree 2 * 20 - 1 in u
_GH_X, _GH_W = np.polynomial.hermite_e.hermegauss(20)
_GH_W = _GH_W / _GH_W.sum()


def check_prior(path, dist):
    if isinstance(dist, Fixed):
        raise DispersionError(f"{path}: a Fixed prior has nothing to calibrate; leave the path out "
                              "or give it a spread")
    if not isinstance(dist, (Normal, TruncatedNormal, Uniform)):
        raise DispersionError(f"{path}: expected a Normal, TruncatedNormal or Uniform prior; got "
                              f"{type(dist).__name__}")


def marginal_moments(dist, u_mean, u_std):
    """Mean and std of x(u) for u ~ N(u_mean, u_std^2), by Gauss-Hermite quadrature: the
    posterior's marginal seen through the prior's transform (not its linearisation, which
    overstates the spread of a parameter pressed against a bound)."""
    xs = np.asarray(from_standard(dist, jnp.asarray(u_mean + u_std * _GH_X, dtype=jnp.float64)))
    mean = float(np.sum(_GH_W * xs))
    return mean, float(math.sqrt(max(np.sum(_GH_W * (xs - mean) ** 2), 0.0)))
