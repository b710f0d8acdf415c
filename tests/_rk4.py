"""A plain classic RK4 for the tests' own small systems (rigid body, canopy alone)."""
import jax
import jax.numpy as jnp


def rk4_run(rate, dt, n_steps):
    """Jitted classic RK4 over a pytree state; returns the state after every step.
    Built afresh for each use so that a patched model is traced anew."""
    def add(y, k, h):
        return jax.tree_util.tree_map(lambda a, b: a + h * b, y, k)

    def step(carry, _):
        y, t = carry
        k1 = rate(y, t)
        k2 = rate(add(y, k1, 0.5 * dt), t + 0.5 * dt)
        k3 = rate(add(y, k2, 0.5 * dt), t + 0.5 * dt)
        k4 = rate(add(y, k3, dt), t + dt)
        y = jax.tree_util.tree_map(lambda a, b, c, d, e: a + dt / 6.0 * (b + 2 * c + 2 * d + e),
                                   y, k1, k2, k3, k4)
        return (y, t + dt), y

    @jax.jit
    def run(y0):
        _, ys = jax.lax.scan(step, (y0, jnp.zeros(())), None, length=n_steps)
        return ys
    return run
