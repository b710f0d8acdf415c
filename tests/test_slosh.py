"""Propellant slosh (`physics.slosh`): the mode against the closed form, a frozen liquid, energy
with the damping off, the rod's regularisation, derivatives, and what is refused. float64."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import airlaunch_jax as aj
from airlaunch_jax.physics import slosh as S
from airlaunch_jax.physics import vehicle_body
from airlaunch_jax.physics.atmosphere import G0_MPS2
from airlaunch_jax.sim.integrate import integrate
from airlaunch_jax.sim.metrics import NAMES
from airlaunch_jax.sim.state import BodyState, State, initial_state
from _rk4 import rk4_run

jax.config.update("jax_enable_x64", True)

BASE = aj.default_scenario()
SLOSH = aj.Slosh()
G = jnp.array([0.0, 0.0, -G0_MPS2])


@pytest.mark.parametrize("fill,diameter", [(0.1, 2.0), (0.5, 2.0), (0.9, 2.0), (0.5, 1.0)])
def test_the_pendulum_swings_at_the_cylinders_first_mode(fill, diameter):
    """A tank held still in 1 g: the slosh mass, pushed aside, swings at
    omega^2 = (g xi / R) tanh(xi h / R), xi = 1.841 (Abramson, SP-106, ch. 6). The rod, stiffened
    here to 400 rad/s, lengthens the pendulum by g / omega_rod^2 (0.06 mm): under 0.05 %."""
    sl = dataclasses.replace(SLOSH, fill_fraction=fill, tank_diameter_m=diameter, liquid_viscosity_m2ps=0.0,
                             rod_frequency_radps=400.0)
    l1 = float(S.pendulum_length(sl))
    hinge = jnp.zeros((1, 3))
    bob0 = jnp.array([[0.02 * l1, 0.0, -l1]])
    y0 = jnp.concatenate([bob0, jnp.zeros((1, 3))], axis=1)
    m1 = S.slosh_mass(sl)

    def rate(y, _t):
        return jnp.concatenate([y[:, 3:], S.bob_forces(sl, y, hinge, jnp.zeros((1, 3))) / m1 + G[None, :]], axis=1)
    dt, n = 5e-4, 12000
    x = np.asarray(rk4_run(rate, dt, n)(y0))[:, 0, 0]
    t = dt * np.arange(1, n + 1)
    up = np.where((x[:-1] < 0) & (x[1:] >= 0))[0]
    cross = t[up] - dt * x[1:][up] / (x[1:][up] - x[:-1][up])
    omega = 2 * np.pi / np.mean(np.diff(cross))
    closed = float(S.frequency(sl))
    assert len(cross) >= 3
    assert abs(omega / closed - 1.0) < 0.003, (omega, closed)


def _metrics(scenario):
    m = aj.metrics(aj.simulate(scenario))
    return np.array([float(getattr(m, k)) for k in NAMES])


def _with(sl=SLOSH, dt=None, **vehicle):
    sc = dataclasses.replace(BASE, slosh=sl, vehicle=dataclasses.replace(BASE.vehicle, **vehicle))
    if dt is not None:
        sc = dataclasses.replace(sc, sim=dataclasses.replace(sc.sim, dt_s=dt))
    return sc


def test_a_frozen_liquid_flies_todays_flight():
    """Each slosh mass held to its hinge by a stiff spring: the rigid part and the held masses
    are the vehicle as given, so the flight tends to the rigid vehicle's, the difference falling
    as one over the spring's stiffness (it holds the mass a distance g / omega^2 off the hinge)."""
    dt = 1e-3
    ref = _metrics(dataclasses.replace(BASE, sim=dataclasses.replace(BASE.sim, dt_s=dt)))
    i = NAMES.index("ignition_pitch_deg")
    d = [abs(_metrics(_with(dataclasses.replace(SLOSH, lock_frequency_radps=w), dt=dt))[i] - ref[i])
         for w in (150.0, 300.0)]
    assert d[1] < 0.01, d
    assert 2.5 < d[0] / d[1] < 6.0, d          # 1 / omega^2: 4


def test_energy_is_conserved_with_the_damping_off():
    """Clear of the hold, no air loads or parachute, no slosh damping (inviscid, no baffles, no
    rod damping): the kinetic energy of the rigid part and the slosh masses, their weight's
    potential and the rods' strain energy stay constant while the liquid swings, to 1e-7 of the
    vehicle's kinetic energy over 2 s (at steps of 2 ms RK4 itself loses 8e-6, at 1 ms 2.5e-7)."""
    sl = dataclasses.replace(SLOSH, liquid_viscosity_m2ps=0.0, rod_damping_ratio=0.0)
    sc = dataclasses.replace(BASE, aero=None, chute=None, slosh=sl)
    st = initial_state(sc)
    vs = BodyState(jnp.array([-60.0, 0.0, -25.0]), st.vehicle.quaternion, jnp.array([-3.0, 0.5, 1.0]),
                   jnp.array([0.05, 0.4, -0.1]))
    from airlaunch_jax.physics import frames
    from airlaunch_jax.physics.rotation import quat_to_matrix
    bobs = S.initial_bobs(sl, sc.vehicle, vs.position_m, quat_to_matrix(vs.quaternion), frames.gravity(sc.carrier))
    st = State(vs, None, None, None, bobs.at[:, 3:].set(jnp.array([[0.3, 0.1, 0.0], [-0.2, 0.0, 0.1]])))
    _, samples, _ = integrate(st, sc, 100, 40, 0.0005)     # RK4's own loss falls as dt^5: 8e-9 here
    states = samples[0]
    v = sc.vehicle
    m_r, d_r, i_r = S.rigid_part(sl, v, vehicle_body.inertia_diag(v))
    m1, l1, w_r = S.slosh_mass(sl), S.pendulum_length(sl), sl.rod_frequency_radps

    def energy(s):
        from airlaunch_jax.physics.rotation import quat_to_matrix
        rot = quat_to_matrix(s.vehicle.quaternion)
        w_b = s.vehicle.angular_velocity_radps
        arm = rot[:, 0] * d_r
        v_rcg = s.vehicle.velocity_mps + jnp.cross(rot @ w_b, arm)
        p_rcg = s.vehicle.position_m + arm
        p_h, _ = S.hinge_points(sl, v, s.vehicle.position_m, rot, s.vehicle.velocity_mps, rot @ w_b)
        stretch = jnp.linalg.norm(s.slosh[:, :3] - p_h, axis=1) - l1
        world_z = lambda p: (jnp.array([jnp.sin(jnp.deg2rad(5.0)), 0.0, jnp.cos(jnp.deg2rad(5.0))]) @ p.T)
        return (0.5 * m_r * jnp.sum(v_rcg ** 2) + 0.5 * jnp.sum(i_r * w_b ** 2)
                + 0.5 * m1 * jnp.sum(s.slosh[:, 3:] ** 2) + G0_MPS2 * (m_r * world_z(p_rcg) + m1 * jnp.sum(world_z(s.slosh[:, :3])))
                + 0.5 * m1 * w_r ** 2 * jnp.sum(stretch ** 2))
    e = np.asarray(jax.vmap(energy)(states))
    def rod_in_body(s):                      # each rod's direction in the vehicle's own axes
        from airlaunch_jax.physics.rotation import quat_to_matrix
        rot = quat_to_matrix(s.vehicle.quaternion)
        p_h, _ = S.hinge_points(sl, v, s.vehicle.position_m, rot, s.vehicle.velocity_mps,
                                rot @ s.vehicle.angular_velocity_radps)
        d = (s.slosh[:, :3] - p_h) @ rot
        return d / jnp.linalg.norm(d, axis=1, keepdims=True)
    rods = np.asarray(jax.vmap(rod_in_body)(states))
    turn = np.degrees(np.arccos(np.clip(np.sum(rods * rods[:1], axis=-1), -1.0, 1.0))).max()
    assert turn > 10.0           # the rods turned in the tank (178 deg here), not only fell with it
    kinetic = 0.5 * v.mass_kg * 3.0 ** 2
    assert np.abs(e - e[0]).max() < 1e-7 * kinetic, np.abs(e - e[0]).max() / kinetic


def test_the_rods_stiffness_halved_and_doubled_moves_metrics_less_than_their_noise():
    """The rod is a regularisation: at half and twice its stiffness the metrics move less than a
    1 % change of the vehicle's mass moves them."""
    base = _metrics(_with())
    noise = np.abs(_metrics(_with(mass_kg=1.01 * BASE.vehicle.mass_kg)) - base)
    for w in (40.0, 160.0):
        moved = np.abs(_metrics(_with(dataclasses.replace(SLOSH, rod_frequency_radps=w), dt=0.005)) - base)
        for name in ("exit_time_s", "ignition_pitch_deg", "max_pitch_rate_dps", "ignition_time_s"):
            j = NAMES.index(name)
            assert moved[j] < noise[j], (w, name, moved[j], noise[j])


def test_forward_mode_matches_central_differences():
    def f(p):
        m = aj.metrics(aj.simulate(_with(dataclasses.replace(SLOSH, fill_fraction=p[0]))))
        return jnp.stack([m.exit_time_s, m.ignition_pitch_deg])
    p0 = jnp.array([0.5])
    jac = np.asarray(jax.jit(jax.jacfwd(f))(p0))[:, 0]
    h = 1e-4
    fj = jax.jit(f)
    fd = np.asarray((fj(p0 + h) - fj(p0 - h)) / (2 * h))
    np.testing.assert_allclose(jac, fd, rtol=5e-4, atol=1e-7)
    assert abs(jac[1]) > 1e-3


@pytest.mark.parametrize("change,match", [
    (dict(fill_fraction=1.0, tank_length_m=10.0), "scenario.slosh.fill_fraction = 1.0 holds"),
    (dict(tanks=3, tank_spacing_fraction=0.5), "scenario.slosh.tank_spacing_fraction = 0.5"),
    (dict(tanks=2.0), "scenario.slosh.tanks = 2.0: expected a whole number"),
    (dict(fill_fraction=0.0), "scenario.slosh.fill_fraction = 0.0 is outside"),
])
def test_bad_tanks_are_refused_by_name(change, match):
    with pytest.raises(aj.ScenarioError, match=match):
        aj.validate(_with(dataclasses.replace(SLOSH, **change)))


def test_slosh_and_the_moving_carrier_are_refused_together():
    sc = dataclasses.replace(_with(), carrier_motion=aj.CarrierMotion())
    with pytest.raises(aj.ScenarioError, match="scenario.slosh with scenario.carrier_motion"):
        aj.validate(sc)


def test_mjx_refuses_slosh_by_name():
    from airlaunch_jax.crosscheck.mjx import mjx_simulate
    with pytest.raises(ValueError, match="scenario.slosh"):
        mjx_simulate(_with())
