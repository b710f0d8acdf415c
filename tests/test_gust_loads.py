"""Gusts in the equations of motion: Galilean identities of the air loads, the simple
parachute's tension in closed form, calm air unchanged, and a response linear in the
intensity for small gusts."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import airlaunch_jax as aj
from airlaunch_jax.physics.atmosphere import air_data
from airlaunch_jax.physics import frames, vehicle_aero
from airlaunch_jax.physics.rotation import quat_from_yaw_pitch, quat_to_matrix
from airlaunch_jax.model.scenario import ChuteModel
from airlaunch_jax.sim import dynamics
from airlaunch_jax.sim.state import initial_state
from airlaunch_jax.sim.trajectory import gust_table

jax.config.update("jax_enable_x64", True)

BASE = aj.default_scenario()


def test_vehicle_air_loads_see_the_air_velocity_relative_to_the_body():
    """Unshielded, a gust g on a body moving at v gives the loads of calm air on a body at v - g."""
    s = dataclasses.replace(BASE, aero=dataclasses.replace(BASE.aero, hold_shield_factor=1.0))
    pos = jnp.array([-40.0, 1.0, -25.0])
    rot = quat_to_matrix(quat_from_yaw_pitch(0.1, 0.6))
    vel = jnp.array([-3.0, 0.5, -20.0])
    omega = jnp.array([0.0, 0.3, 0.05])
    air = air_data(frames.altitude(pos, s.carrier))
    g = jnp.array([4.0, -2.0, 3.0])
    f_g, m_g = vehicle_aero.air_loads(pos, rot, vel, omega, air, s, g)
    f_c, m_c = vehicle_aero.air_loads(pos, rot, vel - g, omega, air, s)
    np.testing.assert_allclose(f_g, f_c, rtol=1e-12, atol=1e-6)
    np.testing.assert_allclose(m_g, m_c, rtol=1e-12, atol=1e-6)
    assert float(jnp.linalg.norm(f_g - vehicle_aero.air_loads(pos, rot, vel, omega, air, s)[0])) > 1e3


def test_simple_parachute_tension_with_a_headwind_gust_in_closed_form():
    """At rest, tension = 1/2 rho CA(t) |u|^2 with u the free stream plus the gust."""
    s = dataclasses.replace(BASE, chute=dataclasses.replace(BASE.chute, model=ChuteModel.SIMPLE))
    state = initial_state(s)
    rot, omega_c = dynamics.vehicle_frame(state.vehicle)
    g_world = jnp.array([6.0, 0.0, 0.0])               # air moving forward: 6 m/s less airspeed
    g_c = frames.carrier_to_world(s.carrier).T @ g_world
    t = 2.0                                             # canopy full (fill time 0.4 s)
    _, _, _, tension = dynamics.chute_loads(state, rot, omega_c, t, s, g_c)
    p_n, _ = dynamics.nozzle_point(state.vehicle, rot, omega_c, s.vehicle)
    rho = air_data(frames.altitude(p_n, s.carrier)).density_kgpm3
    expected = 0.5 * rho * s.chute.drag_area_m2 * (s.carrier.speed_mps - 6.0) ** 2
    assert float(tension) == pytest.approx(float(expected), rel=1e-9)


def test_calm_air_gives_an_exactly_zero_table_and_the_golden_run():
    n = 50
    assert np.all(np.asarray(gust_table(BASE, jax.random.key(4), n)) == 0.0)
    a = aj.metrics(aj.simulate(BASE))
    b = aj.metrics(aj.simulate(BASE, key=jax.random.key(99)))   # the key is unused in calm air
    for name in ("ignition_pitch_deg", "exit_time_s", "min_ceiling_clearance_m"):
        assert float(getattr(a, name)) == float(getattr(b, name))


def test_the_table_is_the_realisation_in_carrier_axes():
    s = dataclasses.replace(BASE, turbulence=dataclasses.replace(BASE.turbulence, intensity_mps=2.0))
    from airlaunch_jax.physics.turbulence import dryden_gusts
    key = jax.random.key(5)
    world = dryden_gusts(key, 30, s.sim.dt_s, s.carrier.speed_mps, 2.0, s.turbulence.scale_length_m)
    table = gust_table(s, key, 30)
    back = table @ frames.carrier_to_world(s.carrier).T
    np.testing.assert_allclose(back, world, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(table, axis=1), np.linalg.norm(world, axis=1), rtol=1e-12)


def test_small_gusts_move_the_metrics_linearly_in_the_intensity():
    """The same realisation at intensity sigma and 2 sigma: the ignition pitch moves twice as far
    (to the second-order term), so the gusts act and the response is smooth."""
    short = dataclasses.replace(BASE, sim=dataclasses.replace(BASE.sim, duration_s=7.0))

    def pitch_at_end(sigma):
        s = dataclasses.replace(short, turbulence=dataclasses.replace(short.turbulence, intensity_mps=sigma))
        return aj.simulate(s, key=jax.random.key(8)).pitch_deg[-1]
    f = jax.jit(pitch_at_end)
    p0, p1, p2 = float(f(0.0)), float(f(0.01)), float(f(0.02))
    d1, d2 = p1 - p0, p2 - p0
    assert abs(d1) > 1e-5                      # a 1 cm/s gust is felt
    assert d2 / d1 == pytest.approx(2.0, rel=0.02)
