"""The loops' carries start from an exact zero that depends on the inputs (sim/integrate.py,
`_exact_zero`): it must be +0 for any input, finite or not, carry the inputs' batching and
tangents, and change no value it is applied to, bit for bit."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from airlaunch_jax.sim.integrate import _exact_zero, _like_inputs

jax.config.update("jax_enable_x64", True)

# (no subnormals: XLA's CPU arithmetic flushes them to zero, in this as in any other operation)
AWKWARD = [-0.0, 0.0, -1.5, 2.0, np.inf, -np.inf, np.nan, 1e-30, -1e30]


def _bits(x):
    x = np.asarray(x)
    return x.view(np.uint64 if x.dtype == np.float64 else np.uint32)


@pytest.mark.parametrize("dtype", [jnp.float64, jnp.float32])
def test_the_zero_is_plus_zero_for_any_input(dtype):
    for values in ([-1.0, -0.0], [np.inf, -np.inf, np.nan], AWKWARD, [-3.0]):
        tree = {"a": jnp.asarray(values, dtype), "n": jnp.int32(4), "b": jnp.array(True)}
        z = _exact_zero(tree, dtype)
        assert z.dtype == dtype and float(z) == 0.0 and not np.signbit(np.asarray(z)), values


@pytest.mark.parametrize("dtype", [jnp.float64, jnp.float32])
def test_applied_to_a_tree_it_changes_no_bit(dtype):
    x = jnp.asarray(AWKWARD, dtype)
    zero = _exact_zero((-x, x), dtype)        # from leaves with -0 terms as well
    out_x, out_f, out_t, out_i = _like_inputs((x, jnp.array(False), jnp.array(True), jnp.int32(7)), zero)
    assert np.array_equal(_bits(out_x), _bits(x))
    assert out_x.dtype == x.dtype
    assert not bool(out_f) and bool(out_t) and int(out_i) == 7 and out_i.dtype == jnp.int32


def test_it_carries_batching_and_tangents():
    def f(v):
        return _exact_zero({"v": v, "n": jnp.int32(1)}, jnp.float64)

    def constant_zero(v):                     # what a carry started from jnp.zeros_like would see
        return jnp.zeros_like(v)
    # under vmap the zero is one per member (a carry started from it is batched from the first
    # round): it cannot leave vmap unmapped, where a constant zero can
    assert jax.vmap(constant_zero, out_axes=None)(jnp.arange(3.0)).shape == ()
    with pytest.raises(ValueError):
        jax.vmap(f, out_axes=None)(jnp.arange(3.0))
    assert np.array_equal(np.asarray(jax.vmap(f)(jnp.arange(3.0))), np.zeros(3))
    # under jvp its tangent is computed from the input's tangent (0 * dv), not JAX's symbolic zero
    for v in (-2.0, np.inf, np.nan):
        primal, tangent = jax.jvp(f, (jnp.array(v),), (jnp.array(1.0),))
        assert float(primal) == 0.0 and float(tangent) == 0.0, v
    jaxpr = jax.make_jaxpr(lambda v, dv: jax.jvp(f, (v,), (dv,)))(-2.0, 1.0).jaxpr
    dv = jaxpr.invars[1]
    assert any(dv in e.invars for e in jaxpr.eqns)
    const = jax.make_jaxpr(lambda v, dv: jax.jvp(constant_zero, (v,), (dv,)))(-2.0, 1.0).jaxpr
    assert not any(const.invars[1] in e.invars for e in const.eqns)
