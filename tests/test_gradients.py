"""Gradients of every metric through the whole simulation, against central differences.

float64 throughout. The metrics are piecewise smooth in the parameters (crossings are
located by interpolation inside a step, maxima are taken over steps), so central
differences with a small step agree with forward- and reverse-mode derivatives wherever
the parameter does not move a maximum from one step to another; the steps below are far
too small for that at the baseline.
"""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import airlaunch_jax as aj
from airlaunch_jax.sim.metrics import NAMES

jax.config.update("jax_enable_x64", True)

BASE = aj.default_scenario()


def with_params(pitch_deg, drag_area_m2):
    return dataclasses.replace(
        BASE,
        carrier=dataclasses.replace(BASE.carrier, pitch_deg=pitch_deg),
        chute=dataclasses.replace(BASE.chute, drag_area_m2=drag_area_m2))


def metric_vector(params):
    m = aj.metrics(aj.simulate(with_params(params[0], params[1])))
    return jnp.stack([getattr(m, name) for name in NAMES])


metric_vector_jit = jax.jit(metric_vector)
P0 = jnp.array([BASE.carrier.pitch_deg, BASE.chute.drag_area_m2], dtype=jnp.float64)
# Central-difference steps, deg and m^2: 2e-5 and 3e-5 of the parameters' values (5 deg, 3 m^2).
# Truncation error is O((h / scale)^2), ~1e-9 relative. Rounding (the 1200-step run's float64
# error over 2h) is measured by a smaller step: at h = 5e-5 deg and 3e-5 m^2 the differences
# move by at most 3e-5 relative (ignition altitude and separation w.r.t. pitch), under 1e-6 for
# the rest. Larger steps reach the pieces (maxima over steps, the contact smoothing): at
# h = 1e-4 * scale the separation and the max pitch already move by 1e-3 relative.
STEPS = (1e-4, 1e-4)
# Relative tolerance of forward and reverse mode against the central differences. Measured at
# the baseline (CPU): 2e-4 for the ignition separation and 1e-4 for the ignition altitude
# w.r.t. carrier pitch (a difference that does not shrink with h: 7.7e-5 and 6.5e-5 of the
# separation's 0.378 m/deg at 1e-4 and 5e-5 deg), at most 1.3e-5 for the others. A dropped or
# mis-scaled term in a derivative (a stop_gradient, a wrong custom rule) moves it by far more.
RTOL = 5e-4


@pytest.fixture(scope="module")
def jacobian():
    return np.asarray(jax.jit(jax.jacfwd(metric_vector))(P0))


@pytest.fixture(scope="module")
def central_differences():
    assert metric_vector_jit(P0).dtype == jnp.float64     # the differences need float64
    cols = []
    for i, h in enumerate(STEPS):
        e = jnp.zeros(2).at[i].set(h)
        cols.append((metric_vector_jit(P0 + e) - metric_vector_jit(P0 - e)) / (2 * h))
    return np.stack([np.asarray(c) for c in cols], axis=1)


def test_baseline_metrics_are_finite_and_ignition_found():
    """The differentiated program, at the baseline's parameters, is the plain baseline run: the
    same metrics as `simulate` on the default scenario, ignition at a pitch peak (rate zero)."""
    m = aj.metrics(aj.simulate(BASE))
    assert bool(m.finite) and bool(m.ignition_found)
    plain = np.array([float(getattr(m, name)) for name in NAMES])
    np.testing.assert_allclose(np.asarray(metric_vector_jit(P0)), plain, rtol=1e-12, atol=1e-12)
    # interpolated where the rate falls through zero: zero up to rounding
    assert abs(float(m.ignition_pitch_rate_dps)) < 1e-9
    assert 0.0 < float(m.exit_time_s) < float(m.ignition_time_s) < BASE.sim.duration_s


@pytest.mark.parametrize("param", [0, 1], ids=["carrier_pitch", "drag_area"])
@pytest.mark.parametrize("name", NAMES)
def test_forward_mode_matches_central_differences(jacobian, central_differences, name, param):
    i = NAMES.index(name)
    exact, fd = jacobian[i, param], central_differences[i, param]
    assert np.isfinite(exact), (name, exact)
    # ignition pitch rate is zero at a peak by construction: compare absolutely there
    scale = max(abs(fd), abs(exact), 1e-6 if name == "ignition_pitch_rate_dps" else 1e-3)
    assert abs(exact - fd) <= RTOL * scale + 1e-7, (name, exact, fd)


@pytest.mark.slow
def test_reverse_mode_matches_forward_mode(jacobian, central_differences):
    """jax.grad (reverse mode through the scan) gives the same row as jacfwd, and both the
    central differences."""
    i = NAMES.index("ignition_pitch_deg")
    g = jax.jit(jax.grad(lambda p: metric_vector(p)[i]))(P0)
    np.testing.assert_allclose(np.asarray(g), jacobian[i], rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(np.asarray(g), central_differences[i], rtol=RTOL, atol=0.0)


SMOOTH_STEPS = (0.05, 0.05)   # deg, m^2: the scale an optimiser steps over


@pytest.mark.parametrize("param", [0, 1], ids=["carrier_pitch", "drag_area"])
def test_metrics_are_smooth_at_the_scale_an_optimiser_steps(jacobian, param):
    """The derivative holds over a 0.05-wide central difference, not only in the limit: the
    contact transitions are resolved by the time step, so the metrics do not wiggle.
    The ceiling clearance is a hard minimum over body stations and steps (its arg-min jumps
    between stations), so it is only differentiable almost everywhere and is left out here."""
    h = SMOOTH_STEPS[param]
    e = jnp.zeros(2).at[param].set(h)
    wide = np.asarray((metric_vector_jit(P0 + e) - metric_vector_jit(P0 - e)) / (2 * h))
    for i, name in enumerate(NAMES):
        if name in ("min_ceiling_clearance_m", "ignition_pitch_rate_dps"):
            continue
        exact = jacobian[i, param]
        # curvature over +-h adds O(h^2) to the secant: 2 % covers it at the baseline
        assert abs(exact - wide[i]) <= 0.02 * max(abs(exact), abs(wide[i])) + 1e-6, (name, exact, wide[i])
