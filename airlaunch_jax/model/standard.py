"""Standard coordinates: each distribution maps a standard normal u to its field's value.

x = F^-1(Phi(u)), the probability integral transform (e.g. Gelman et al., Bayesian Data
Analysis, 3rd ed., 2013, sec. 1.9 on changes of variables): a calibration's priors and an
epistemic distribution's marginals (`model.epistemic`) both work in u, where every marginal
is N(0, 1). A uniform or truncated normal's bounds are never crossed: the transform maps the
whole real line inside them.

    normal(m, s):                 x = m + s u
    uniform[a, b]:                x = a + (b - a) Phi(u)
    truncated normal(m, s, a, b): x = m + s Phi^-1(Phi(alpha) + (Phi(beta) - Phi(alpha)) Phi(u)),
                                  alpha = (a - m) / s, beta = (b - m) / s
"""
import math

import jax.numpy as jnp
import numpy as np
from jax.scipy.special import ndtr, ndtri

from .dispersions import DispersionError, Normal, Uniform


def from_standard(dist, u):
    """The field's value at standard coordinate u (traceable)."""
    if isinstance(dist, Normal):
        return dist.mean + dist.std * u
    if isinstance(dist, Uniform):
        return dist.lo + (dist.hi - dist.lo) * ndtr(u)
    a, b = (dist.lo - dist.mean) / dist.std, (dist.hi - dist.mean) / dist.std
    pa, pb = _phi(a), _phi(b)
    p = pa + (pb - pa) * ndtr(u)
    # keep p off 0 and 1, where ndtri is infinite (u beyond about +-8)
    p = jnp.clip(p, pa + 1e-15 * (pb - pa), pb - 1e-15 * (pb - pa))
    return dist.mean + dist.std * ndtri(p)


def to_standard(dist, x):
    """The standard coordinate of a value inside the prior's support (host floats)."""
    x = float(x)
    if isinstance(dist, Normal):
        return (x - dist.mean) / dist.std
    lo, hi = dist.support()
    if not lo < x < hi:
        raise DispersionError(f"{x!r} lies outside the prior's support ({lo:g}, {hi:g})")
    if isinstance(dist, Uniform):
        p = (x - dist.lo) / (dist.hi - dist.lo)
    else:
        a, b = (dist.lo - dist.mean) / dist.std, (dist.hi - dist.mean) / dist.std
        p = (_phi((x - dist.mean) / dist.std) - _phi(a)) / (_phi(b) - _phi(a))
    return float(ndtri(np.float64(p)))


def _phi(z):
    return 0.5 * (1.0 + math.erf(z / math.sqrt(2.0)))
