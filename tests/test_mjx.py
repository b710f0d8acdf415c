"""The extraction in MJX against the simulator: the full 12 s baseline, its metrics within the
tolerances of `airlaunch_jax.crosscheck.tolerances` (reasons there and in docs/mjx.md); a planted error
that must fail them; the MJX side's applied loads are exactly the simulator's non-contact
loads.

Cost: one MJX compilation (20-90 s on 2 shared CPU cores, most of it MJX's collision and
solver code) and two 12 s rollouts of 24,000 steps of 0.5 ms (10-20 s each); the simulator's
baseline run is usually compiled already by other tests. The paper's other studies are compared by
docs/mjx_tables.py, whose table docs/mjx.md holds.
"""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

mjx = pytest.importorskip("mujoco.mjx", reason="MuJoCo MJX is not installed (pip install airlaunch_jax[mjx])")

import airlaunch_jax as aj  # noqa: E402
from airlaunch_jax.crosscheck import tolerances as crosscheck  # noqa: E402
from airlaunch_jax.crosscheck.mjx import applied_loads, mjx_simulate  # noqa: E402
from airlaunch_jax.physics import contact, frames, rigid_body, vehicle_body  # noqa: E402
from airlaunch_jax.sim import dynamics  # noqa: E402
from airlaunch_jax.sim.state import BodyState, State, initial_state  # noqa: E402

jax.config.update("jax_enable_x64", True)

BASE = aj.default_scenario()


@pytest.fixture(scope="module")
def simulator():
    traj = aj.simulate(BASE)
    return traj, aj.metrics(traj)


@pytest.fixture(scope="module")
def mjx_run():
    traj = mjx_simulate(BASE)
    return traj, aj.metrics(traj)


def test_baseline_metrics_agree_within_tolerances(simulator, mjx_run):
    (_, sim), (_, mj) = simulator, mjx_run
    assert bool(mj.finite) and bool(mj.ignition_found)
    bad = crosscheck.misfits(sim, mj)
    assert not bad, f"outside tolerance: {bad}\n{crosscheck.table(sim, mj)}"


def test_same_samples_and_pitch_history(simulator, mjx_run):
    """Same output grid as `simulate`, and the pitch histories within the pitch tolerance at
    every sample; the riser pulls (positive tension) once the canopy has filled."""
    (ts, _), (tm, _) = simulator, mjx_run
    np.testing.assert_allclose(np.asarray(tm.t_s), np.asarray(ts.t_s), atol=1e-9)
    for name in ("pitch_deg", "pallet_distance_m", "riser_tension_n", "chute_position_m"):
        assert np.asarray(getattr(tm, name)).shape == np.asarray(getattr(ts, name)).shape
    tol = crosscheck.TOLERANCES["max_pitch_deg"][1]
    assert np.max(np.abs(np.asarray(tm.pitch_deg) - np.asarray(ts.pitch_deg))) <= tol
    filled = np.asarray(tm.t_s) > 1.0
    assert np.all(np.asarray(tm.riser_tension_n)[filled] > 0.0)


def _heavier_in_pitch(mx):
    """25 % more pitch/yaw inertia for the vehicle (body 1) than the scenario's."""
    return mx.replace(body_inertia=mx.body_inertia.at[1, 1:].multiply(1.25))


def test_a_planted_error_fails_the_comparison(simulator):
    _, sim = simulator
    wrong = aj.metrics(mjx_simulate(BASE, model_hook=_heavier_in_pitch))
    assert crosscheck.misfits(sim, wrong), f"the planted error went unnoticed\n{crosscheck.table(sim, wrong)}"


def _load_balance(s):
    """(simulator's vehicle rates, the same rebuilt from gravity + contact + MJX's applied
    loads, riser tension, applied moment) at a state in flight with a taut riser."""
    st0 = initial_state(s)
    q = jnp.array([0.96, 0.02, -0.27, 0.03])
    vs = BodyState(jnp.array([-3.0, 0.1, -2.0]), q / jnp.linalg.norm(q), jnp.array([-8.0, 0.2, -5.0]),
                   jnp.array([0.05, -0.35, 0.02]))
    rot, omega_c = dynamics.vehicle_frame(vs)
    v, x0, t = s.vehicle, st0.vehicle.position_m, 2.0
    nozzle = vs.position_m + rot[:, 0] * vehicle_body.nozzle_x(v)
    nozzle0 = x0 + vehicle_body.nozzle_x(v) * jnp.array([1.0, 0.0, 0.0])
    stretched = nozzle + 1.05 * (st0.chute.position_m - nozzle0)        # riser 5 % past its length
    cs = BodyState(stretched, st0.chute.quaternion, st0.chute.velocity_mps, jnp.array([0.1, 0.2, -0.1]))
    rates, _ = dynamics.derivatives(State(vs, cs), t, x0, s)
    f_hold, m_hold = dynamics.hold_loads(vs, rot, omega_c, t, x0, s)     # contact + restraint
    f_restraint = contact.restraint(vs.position_m, vs.velocity_mps, t, x0, s.hold)
    f_a, m_a, tension = applied_loads(vs, cs, t, x0, s, jnp.zeros(3))
    force = v.mass_kg * frames.gravity(s.carrier) + (f_hold - f_restraint) + f_a
    accel, omega_dot = rigid_body.newton_euler(v.mass_kg, vehicle_body.inertia_diag(v), force, m_hold + m_a,
                                               rot, vs.angular_velocity_radps)
    return (rates.vehicle.velocity_mps, rates.vehicle.angular_velocity_radps), (accel, omega_dot), tension, m_a


def test_applied_loads_are_the_simulators_loads_without_contact():
    """Gravity + the hold's contact + what MJX gets through xfrc_applied is the simulator's
    total force and moment (from its state derivative): no load is lost or counted twice,
    whatever `sim.dynamics` adds later."""
    ref, rebuilt, tension, m_a = jax.jit(_load_balance)(BASE)
    for a, b in zip(ref, rebuilt):
        np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-12, atol=1e-12)
    assert float(tension) > 1e3 and float(jnp.linalg.norm(m_a)) > 1e3


def test_mjx_refuses_an_output_interval_off_its_step():
    s = dataclasses.replace(BASE, sim=dataclasses.replace(BASE.sim, output_interval_s=0.01525))   # 30.5 steps of 0.5 ms
    with pytest.raises(ValueError, match="whole number of MJX steps"):
        mjx_simulate(s)


def test_the_batched_mjx_program_is_cached_by_value_with_a_fitted_wake():
    """A scenario holding a fitted wake (arrays) has a cache key: the same wake by value
    reuses the batched program, another wake builds its own (built, not compiled: cheap)."""
    from airlaunch_jax.crosscheck import mjx as amjx
    from airlaunch_jax.wake.fit import shipped_wake
    wake = shipped_wake()
    fitted = dataclasses.replace(BASE, aero=dataclasses.replace(BASE.aero, wake=wake))
    same = dataclasses.replace(BASE, aero=dataclasses.replace(BASE.aero, wake=jax.tree_util.tree_map(
        lambda a: np.array(a, copy=True), wake)))
    other = dataclasses.replace(BASE, aero=dataclasses.replace(BASE.aero, wake=jax.tree_util.tree_map(
        lambda a: np.asarray(a) * 1.01 if np.issubdtype(np.asarray(a).dtype, np.floating) else a, wake)))
    fn = amjx._batched(fitted, amjx.MJX_TIMESTEP_S)
    assert amjx._batched(same, amjx.MJX_TIMESTEP_S) is fn
    assert amjx._batched(other, amjx.MJX_TIMESTEP_S) is not fn
    assert amjx._batched(BASE, amjx.MJX_TIMESTEP_S) is not fn
