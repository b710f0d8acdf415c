"""Gradient-safe smooth helpers shared by every model (contact, friction, phases, metrics).

Each replaces a kink or a branch by a function that is smooth in its argument and in its
width parameter, so that gradients pass through contact, friction and phase changes.
"""
import jax.numpy as jnp


def safe_norm(x, eps=1e-12, axis=-1):
    """Euclidean norm with a finite gradient at the origin."""
    return jnp.sqrt(jnp.sum(x * x, axis=axis) + eps)


def soft_relu(x, width):
    """Smooth max(x, 0): softplus scaled so that the error is at most width*log(2)."""
    return width * jnp.logaddexp(0.0, x / width)


def sigmoid(x, width):
    """Smooth Heaviside step of given width (0 for x << -width, 1 for x >> width)."""
    return 0.5 * (1.0 + jnp.tanh(0.5 * x / width))


def smoothstep(s):
    """C1 cubic step: 0 for s <= 0, 1 for s >= 1 (Hermite 3s^2 - 2s^3)."""
    s = jnp.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def window(x, lo, hi, width):
    """Smooth indicator of the interval [lo, hi]."""
    return sigmoid(x - lo, width) * sigmoid(hi - x, width)


def ramp(x, width):
    """C1 max(x, 0) that is exactly 0 for x <= -width and exactly x for x >= width
    (a quadratic blend (x + width)^2 / (4 width) in between)."""
    inner = (x + width) ** 2 / (4.0 * width)
    return jnp.where(x >= width, x, jnp.where(x <= -width, 0.0, inner))


def step(x, width):
    """C1 step, exactly 0 for x <= -width and exactly 1 for x >= 0."""
    return smoothstep((x + width) / width)


def compact_window(x, lo, hi, width):
    """C1 indicator of [lo, hi]: exactly 1 inside, exactly 0 beyond `width` outside."""
    return step(x - lo, width) * step(hi - x, width)


def smooth_max(a, b, width):
    """C1 max(a, b), exact where |a - b| >= width."""
    return b + ramp(a - b, width)


def smooth_min(a, b, width):
    """C1 min(a, b), exact where |a - b| >= width."""
    return b - ramp(b - a, width)


def onset(x, width):
    """C1 max(x, 0) that is exactly 0 for x <= 0 and x - width/2 for x >= width (x^2 / 2 width
    between): a no-pull limit that leaves nothing where there is nothing to limit."""
    return jnp.where(x >= width, x - 0.5 * width, jnp.where(x <= 0.0, 0.0, x * x / (2.0 * width)))
