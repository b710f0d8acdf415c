"""Newton-Euler rigid body: torque-free invariants, a closed-form precession, spin-up under a
constant moment, and free fall under the carrier-frame gravity.

Each case integrates the package's rate functions (`newton_euler`, `quat_derivative`) with a
small classic RK4 written here, so that the checks do not depend on the simulator's scan.
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from airlaunch_jax.physics.atmosphere import G0_MPS2
from airlaunch_jax.physics import frames, rigid_body, vehicle_body
from airlaunch_jax.physics.rotation import (quat_derivative, quat_from_axis_angle, quat_multiply,
                                    quat_normalize, quat_to_matrix)
from airlaunch_jax.model.scenario import Carrier, Vehicle
from _rk4 import rk4_run


def _attitude_rates(inertia, moment_body=None):
    """(q, w) rates of a body with a diagonal inertia; moment given in body axes, passed
    to newton_euler in parent axes as the simulator does."""
    def rate(y, t):
        q, w = y
        rot = quat_to_matrix(q)
        m_b = jnp.zeros(3) if moment_body is None else moment_body
        _, w_dot = rigid_body.newton_euler(1.0, inertia, jnp.zeros(3), rot @ m_b, rot, w)
        return quat_derivative(q, w), w_dot
    return rate


VEHICLE_INERTIA = np.asarray(vehicle_body.inertia_diag(Vehicle()))
# Same body with its two transverse moments split, so all three Euler couplings act.
TRIAXIAL_INERTIA = VEHICLE_INERTIA * np.array([1.0, 1.0, 1.6])
OMEGA0 = jnp.array([0.35, -0.22, 0.18])          # rad/s, all three components nonzero
Q0 = quat_from_axis_angle(jnp.array([1.0, 2.0, -2.0]) / 3.0, 0.7)
DT, STEPS = 2.0e-3, 2000                          # 4 s


@pytest.fixture(scope="module", params=["vehicle", "triaxial"])
def torque_free(request):
    inertia = jnp.asarray(VEHICLE_INERTIA if request.param == "vehicle" else TRIAXIAL_INERTIA)
    qs, ws = rk4_run(_attitude_rates(inertia), DT, STEPS)((Q0, OMEGA0))
    return inertia, qs, ws


def test_vehicle_inertia_is_solid_cylinder():
    v = Vehicle(roll_gyration_m=0.0, pitch_gyration_m=0.0)
    r, m, length = 0.5 * v.diameter_m, v.mass_kg, v.length_m
    expected = [0.5 * m * r**2, m * (3 * r**2 + length**2) / 12, m * (3 * r**2 + length**2) / 12]
    np.testing.assert_allclose(np.asarray(vehicle_body.inertia_diag(v)), expected, rtol=1e-14)


def test_torque_free_energy_and_momentum_conserved(torque_free):
    inertia, qs, ws = torque_free
    energy = 0.5 * jnp.sum(inertia * ws**2, axis=-1)
    momentum = jax.vmap(lambda q, w: quat_to_matrix(q) @ (inertia * w))(qs, ws)
    e0 = 0.5 * jnp.sum(inertia * OMEGA0**2)
    h0 = quat_to_matrix(Q0) @ (inertia * OMEGA0)
    # the body really tumbles: the body-axis rates change by a good fraction of themselves
    assert float(jnp.max(jnp.abs(ws - OMEGA0))) > 0.1 * float(jnp.linalg.norm(OMEGA0))
    # RK4 error ~ (|w| dt)^4 per step ~ 1e-14: 1e-8 leaves room for rounding over 2000 steps
    assert float(jnp.max(jnp.abs(energy / e0 - 1.0))) < 1e-8
    assert float(jnp.max(jnp.linalg.norm(momentum - h0, axis=-1))) < 1e-8 * float(jnp.linalg.norm(h0))
    # the package's own helpers agree with the sums above
    np.testing.assert_allclose(rigid_body.kinetic_energy(0.0, inertia, jnp.zeros(3), ws[-1]),
                               energy[-1], rtol=1e-13)
    np.testing.assert_allclose(rigid_body.angular_momentum(inertia, quat_to_matrix(qs[-1]), ws[-1]),
                               momentum[-1], rtol=1e-12, atol=1e-9 * float(jnp.linalg.norm(h0)))


def test_torque_free_quaternion_stays_unit(torque_free):
    _, qs, _ = torque_free
    # no renormalisation here: dq/dt = q (0, w)/2 is tangent to the unit sphere, so only the
    # RK4 truncation (~(|w| dt)^5 per step) moves |q|
    assert float(jnp.max(jnp.abs(jnp.linalg.norm(qs, axis=-1) - 1.0))) < 1e-10


def test_axisymmetric_precession_closed_form():
    """I_y = I_z: w_x stays constant and (w_y, w_z) turns at lam = (I_t - I_a) w_x / I_t."""
    ia, it = VEHICLE_INERTIA[0], VEHICLE_INERTIA[1]
    assert VEHICLE_INERTIA[1] == VEHICLE_INERTIA[2]
    _, ws = rk4_run(_attitude_rates(jnp.asarray(VEHICLE_INERTIA)), DT, STEPS)((Q0, OMEGA0))
    t = DT * np.arange(1, STEPS + 1)
    lam = (it - ia) * float(OMEGA0[0]) / it
    transverse = (float(OMEGA0[1]) + 1j * float(OMEGA0[2])) * np.exp(-1j * lam * t)
    # RK4 global phase error ~ lam^5 dt^4 t ~ 1e-12 rad/s
    np.testing.assert_allclose(ws[:, 0], float(OMEGA0[0]), rtol=1e-12)
    np.testing.assert_allclose(ws[:, 1], transverse.real, atol=1e-10)
    np.testing.assert_allclose(ws[:, 2], transverse.imag, atol=1e-10)


def test_spin_up_under_constant_axial_moment():
    """A moment M along the body x axis with w along x: w_x = M t / I_x and the attitude is
    q0 * rotation about body x by M t^2 / (2 I_x); the moment is passed in parent axes."""
    inertia = jnp.asarray(TRIAXIAL_INERTIA)
    moment = 500.0                                   # N m
    w0 = jnp.array([0.1, 0.0, 0.0])
    n = 1500
    qs, ws = rk4_run(_attitude_rates(inertia, jnp.array([moment, 0.0, 0.0])), DT, n)((Q0, w0))
    t = DT * n
    wx = 0.1 + moment * t / TRIAXIAL_INERTIA[0]
    phi = 0.1 * t + 0.5 * moment * t**2 / TRIAXIAL_INERTIA[0]
    q_expected = quat_multiply(Q0, quat_from_axis_angle(jnp.array([1.0, 0.0, 0.0]), phi))
    # w_x is linear in t (RK4 exact to rounding); the quaternion has RK4 error
    # ~ w^5 dt^4 t with w < 0.2 rad/s: far below 1e-10
    np.testing.assert_allclose(ws[-1], [wx, 0.0, 0.0], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(quat_normalize(qs[-1]), q_expected, atol=1e-10)


@pytest.mark.parametrize("pitch_deg", [0.0, 5.0, 12.0])
def test_gravity_is_world_vertical_in_carrier_axes(pitch_deg):
    g = frames.gravity(Carrier(pitch_deg=pitch_deg))
    th = np.deg2rad(pitch_deg)
    # carrier x is pitched nose-up by th, so world "down" has an aft component along the floor
    np.testing.assert_allclose(g, [-G0_MPS2 * np.sin(th), 0.0, -G0_MPS2 * np.cos(th)],
                               rtol=1e-14, atol=1e-14)
    rot = frames.carrier_to_world(Carrier(pitch_deg=pitch_deg))
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(np.linalg.det(rot), 1.0, rtol=1e-14)


def test_free_fall_follows_parabola():
    """Gravity only, tumbling: the CG follows x0 + v0 t + g t^2 / 2 whatever the rotation."""
    carrier = Carrier(pitch_deg=6.0)
    vehicle = Vehicle()
    mass, inertia = vehicle.mass_kg, vehicle_body.inertia_diag(vehicle)
    g = frames.gravity(carrier)

    def rate(y, t):
        x, v, q, w = y
        rot = quat_to_matrix(q)
        accel, w_dot = rigid_body.newton_euler(mass, inertia, mass * g, jnp.zeros(3), rot, w)
        return v, accel, quat_derivative(q, w), w_dot

    x0, v0 = jnp.array([10.0, -0.5, 1.6]), jnp.array([-3.0, 0.4, 2.0])
    n = 1000
    xs, vs, _, _ = rk4_run(rate, DT, n)((x0, v0, Q0, OMEGA0))
    t = DT * np.arange(1, n + 1)[:, None]
    # the solution is a quadratic in t, which RK4 integrates exactly: rounding only
    np.testing.assert_allclose(xs, x0 + v0 * t + 0.5 * g * t**2, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(vs, v0 + g * t, rtol=1e-12, atol=1e-10)
