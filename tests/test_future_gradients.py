"""Derivatives through the two options of the paper's future work (the carrier's motion, the
canopy in the wake), both on, against central differences; jit, vmap and grad. float64."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import airlaunch_jax as aj
from airlaunch_jax.sim.metrics import NAMES

jax.config.update("jax_enable_x64", True)

BASE = aj.default_scenario()
ON = dataclasses.replace(BASE, chute=dataclasses.replace(BASE.chute, in_wake=True),
                         carrier_motion=aj.CarrierMotion())
# the carrier's gross mass (t), its autopilot's pitch gain (1/s^2), the riser's length (m)
P0 = jnp.array([ON.carrier.mass_kg / 1e3, ON.carrier_motion.autopilot_pitch_gain_ps2, ON.chute.riser_length_m])
# steps of 2e-5 of each value: truncation ~1e-9 relative, rounding (a 1200-step float64 run) ~1e-6
STEPS = 2e-5 * P0
RTOL = 5e-4          # as tests/test_gradients.py, where the same rounding was measured
KEEP = [n for n in NAMES if n != "ignition_pitch_rate_dps"]   # zero at the peak by construction


def scenario_at(p):
    return dataclasses.replace(
        ON, carrier=dataclasses.replace(ON.carrier, mass_kg=1e3 * p[0]),
        carrier_motion=dataclasses.replace(ON.carrier_motion, autopilot_pitch_gain_ps2=p[1]),
        chute=dataclasses.replace(ON.chute, riser_length_m=p[2]))


def metric_vector(p):
    m = aj.metrics(aj.simulate(scenario_at(p)))
    return jnp.stack([getattr(m, name) for name in KEEP])


metric_vector_jit = jax.jit(metric_vector)


@pytest.fixture(scope="module")
def jacobian():
    return np.asarray(jax.jit(jax.jacfwd(metric_vector))(P0))


@pytest.fixture(scope="module")
def central_differences():
    cols = []
    for i in range(3):
        e = jnp.zeros(3).at[i].set(STEPS[i])
        cols.append((metric_vector_jit(P0 + e) - metric_vector_jit(P0 - e)) / (2 * STEPS[i]))
    return np.stack([np.asarray(c) for c in cols], axis=1)


def test_forward_mode_matches_central_differences(jacobian, central_differences):
    assert np.all(np.isfinite(jacobian))
    scale = np.maximum(np.maximum(np.abs(jacobian), np.abs(central_differences)), 1e-3)
    bad = np.abs(jacobian - central_differences) > RTOL * scale + 1e-7
    assert not bad.any(), [(KEEP[i], j, jacobian[i, j], central_differences[i, j]) for i, j in zip(*np.where(bad))]
    # the options do act: the ignition pitch moves with each of the three
    i = KEEP.index("ignition_pitch_deg")
    assert np.all(np.abs(jacobian[i]) > 1e-3), jacobian[i]


@pytest.mark.slow
def test_reverse_mode_matches_forward_mode(jacobian):
    i = KEEP.index("ignition_pitch_deg")
    g = jax.jit(jax.grad(lambda p: metric_vector(p)[i]))(P0)
    np.testing.assert_allclose(np.asarray(g), jacobian[i], rtol=1e-7, atol=1e-9)


def test_vmap_over_riser_lengths_is_each_flight():
    ps = jnp.stack([P0, P0.at[2].set(15.0)])
    batched = np.asarray(jax.jit(jax.vmap(metric_vector))(ps))
    for k in range(2):
        np.testing.assert_allclose(batched[k], np.asarray(metric_vector_jit(ps[k])), rtol=1e-10, atol=1e-10)
