"""Guide parachute: Kirchhoff invariants, Munk moment, terminal descent, filling law, riser.

Reference results are closed forms (Kirchhoff's first integrals of a body in ideal fluid,
the terminal speed and tanh transient of quadratic drag, Knacke's filling law, the riser's
Hooke law); the trajectories are integrated here with a small classic RK4.
"""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from airlaunch_jax.physics.atmosphere import G0_MPS2, density
from airlaunch_jax.physics import parachute, riser
from airlaunch_jax.physics.rotation import quat_derivative, quat_from_axis_angle, quat_to_matrix
from airlaunch_jax.model.scenario import Chute
from _rk4 import rk4_run

RHO = float(density(10_000.0))
CHUTE = Chute()


def _free_kirchhoff(chute, rho):
    """(q, V, w) with no external force or moment: Kirchhoff's equations plus the attitude."""
    def rate(y, t):
        q, v, w = y
        v_dot, w_dot = parachute.kirchhoff_rates(chute, v, w, jnp.zeros(3), jnp.zeros(3), rho)
        return quat_derivative(q, w), v_dot, w_dot
    return rate


def _invariants(chute, rho, vs, ws):
    a_lin, a_rot = parachute.added_masses(chute, rho)
    p = (chute.mass_kg + a_lin) * vs
    h = (parachute.inertia_diag(chute) + a_rot) * ws
    energy = jax.vmap(lambda v, w: parachute.kirchhoff_energy(chute, v, w, rho))(vs, ws)
    return energy, jnp.linalg.norm(p, axis=-1), jnp.sum(p * h, axis=-1), p, h


Q0 = quat_from_axis_angle(jnp.array([0.0, 0.6, 0.8]), 0.4)
V0 = jnp.array([8.0, 1.0, -1.5])       # m/s relative to the air, body axes
W0 = jnp.array([0.5, 0.8, -0.4])       # rad/s
DT, STEPS = 1.0e-3, 5000               # 5 s


def _anisotropic_added_masses(chute, rho):
    """A strongly anisotropic set of the opposite sense to the model's (a11 < a22 = a33, as for
    an elongated body; a44 > 0, a55 = a66), so that every Kirchhoff coupling is large."""
    del chute, rho
    return jnp.array([1.0, 4.0, 4.0]), jnp.array([0.5, 3.0, 3.0])


@pytest.mark.parametrize("added", ["model", "anisotropic"])
def test_kirchhoff_invariants_without_loads(added, monkeypatch):
    if added == "anisotropic":
        monkeypatch.setattr(parachute, "added_masses", _anisotropic_added_masses)
    qs, vs, ws = rk4_run(_free_kirchhoff(CHUTE, RHO), DT, STEPS)((Q0, V0, W0))
    energy, p_mag, p_dot_h, p, h = _invariants(CHUTE, RHO, vs, ws)
    e0, pm0, ph0, p0, h0 = _invariants(CHUTE, RHO, V0[None], W0[None])
    # T is the quadratic form of the docstring: (V.P + w.H) / 2
    np.testing.assert_allclose(energy, 0.5 * (jnp.sum(vs * p, -1) + jnp.sum(ws * h, -1)), rtol=1e-13)
    # the motion is not trivial: the body-axis impulse turns by a large angle
    assert float(jnp.min(jnp.sum(p * p0, -1) / (p_mag * pm0))) < 0.9
    # RK4 with |w| dt ~ 1e-3 and Munk rates of a few rad/s^2: drift of order 1e-12 over
    # 5000 steps; 1e-9 separates that from any wrong sign or missing term (errors of O(1))
    assert float(jnp.max(jnp.abs(energy / e0 - 1.0))) < 1e-9
    assert float(jnp.max(jnp.abs(p_mag / pm0 - 1.0))) < 1e-9
    assert float(jnp.max(jnp.abs(p_dot_h - ph0))) < 1e-9 * float(pm0[0] * jnp.linalg.norm(h0))
    assert float(jnp.max(jnp.abs(jnp.linalg.norm(qs, axis=-1) - 1.0))) < 1e-9


def _isotropic_added_masses(chute, rho):
    """The model's a11 on all three translations (a11 = a22 = a33), its rotary terms kept."""
    a_lin, a_rot = MODEL_ADDED_MASSES(chute, rho)
    return jnp.full(3, a_lin[0]), a_rot


MODEL_ADDED_MASSES = parachute.added_masses


def test_added_masses_axisymmetric_hemisphere():
    a_lin, a_rot = parachute.added_masses(CHUTE, RHO)
    r = 0.5 * float(parachute.nominal_diameter(CHUTE))
    # coefficient k on rho times the hemisphere volume 2/3 pi R^3, axial term
    np.testing.assert_allclose(a_lin[0], CHUTE.added_mass_coefficient * RHO * 2.0 / 3.0 * np.pi * r**3,
                               rtol=1e-14)
    # the paper's axisymmetric canopy: a22 = a33, a55 = a66
    assert float(a_lin[1]) == float(a_lin[2]) and float(a_rot[1]) == float(a_rot[2])


def test_equal_added_masses_give_no_munk_moment(monkeypatch):
    """With a11 = a22 = a33, P is parallel to V and V x P = 0: the rotation is Euler's
    torque-free motion whatever V, and V is fixed in the inertial (air) frame."""
    monkeypatch.setattr(parachute, "added_masses", _isotropic_added_masses)
    _, w_dot = parachute.kirchhoff_rates(CHUTE, V0, W0, jnp.zeros(3), jnp.zeros(3), RHO)
    _, w_dot_still = parachute.kirchhoff_rates(CHUTE, jnp.zeros(3), W0, jnp.zeros(3), jnp.zeros(3), RHO)
    np.testing.assert_allclose(w_dot, w_dot_still, rtol=1e-14, atol=1e-15)
    qs, vs, _ = rk4_run(_free_kirchhoff(CHUTE, RHO), DT, STEPS)((Q0, V0, W0))
    v_air = jax.vmap(lambda q, v: quat_to_matrix(q) @ v)(qs, vs)
    # body components really turn, the parent-frame vector does not (RK4 drift << 1e-9)
    assert float(jnp.max(jnp.linalg.norm(vs - V0, axis=-1))) > 1.0
    np.testing.assert_allclose(v_air, jnp.broadcast_to(quat_to_matrix(Q0) @ V0, v_air.shape),
                               atol=1e-9 * float(jnp.linalg.norm(V0)))


@pytest.mark.parametrize("added", ["model", "anisotropic"])
def test_munk_moment_closed_form(added, monkeypatch):
    """Not rotating, no loads: dw/dt = -(V x M_A V) / I, i.e. (a33 - a11) V_x V_z / I_y about y
    and (a11 - a22) V_x V_y / I_z about z (Kirchhoff's second equation with w = 0)."""
    if added == "anisotropic":
        monkeypatch.setattr(parachute, "added_masses", _anisotropic_added_masses)
    a_lin, a_rot = parachute.added_masses(CHUTE, RHO)
    a11, a22, a33 = (float(x) for x in a_lin)
    assert a11 != a22                 # the moment under test is not zero
    i_rot = parachute.inertia_diag(CHUTE) + a_rot
    v_dot, w_dot = parachute.kirchhoff_rates(CHUTE, V0, jnp.zeros(3), jnp.zeros(3), jnp.zeros(3), RHO)
    vx, vy, vz = (float(c) for c in V0)
    expected = [0.0, (a33 - a11) * vx * vz / i_rot[1], (a11 - a22) * vx * vy / i_rot[2]]
    np.testing.assert_allclose(w_dot, expected, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(v_dot, 0.0, atol=1e-15)


def _descent(chute, rho, q0, v0, dt, n):
    """Canopy alone in still air under weight and full drag (t >> t_f), body-axis Kirchhoff."""
    g_world = jnp.array([0.0, 0.0, -G0_MPS2])
    t_full = 1.0e3 * float(parachute.fill_time(chute, 210.0))

    def rate(y, t):
        q, v, w = y
        rot = quat_to_matrix(q)
        f_aero, m_aero = parachute.aero_loads(chute, v, w, rho, t_full, 210.0)
        force = f_aero + rot.T @ (chute.mass_kg * g_world)
        v_dot, w_dot = parachute.kirchhoff_rates(chute, v, w, force, m_aero, rho)
        return quat_derivative(q, w), v_dot, w_dot
    return rk4_run(rate, dt, n)((q0, v0, jnp.zeros(3)))


def test_vertical_descent_tanh_to_terminal_speed():
    """From rest, body x (toward the riser) pointing down: (m + a11) dv/dt = m g - rho CA v^2/2,
    so v = v_t tanh(t / tau), v_t = sqrt(2 m g / (rho CA)), tau = (m + a11) v_t / (m g)."""
    m = CHUTE.mass_kg
    a11 = float(parachute.added_masses(CHUTE, RHO)[0][0])
    v_t = np.sqrt(2.0 * m * G0_MPS2 / (RHO * CHUTE.drag_area_m2))
    tau = (m + a11) * v_t / (m * G0_MPS2)
    q_down = quat_from_axis_angle(jnp.array([0.0, 1.0, 0.0]), 0.5 * jnp.pi)
    dt, n = 5.0e-3, 4000                                    # 20 s, about 14 tau
    qs, vs, ws = _descent(CHUTE, RHO, q_down, jnp.zeros(3), dt, n)
    t = dt * np.arange(1, n + 1)
    # RK4 error ~ (dt/tau)^4 ~ 1e-10 relative, the safe-norm floor (1e-6 m^2/s^2) shifts the
    # drag by < 1e-8: 1e-7 of v_t covers both
    np.testing.assert_allclose(vs[:, 0], v_t * np.tanh(t / tau), atol=1e-7 * v_t)
    np.testing.assert_allclose(vs[:, 1:], 0.0, atol=1e-12)
    np.testing.assert_allclose(ws, 0.0, atol=1e-12)
    np.testing.assert_allclose(vs[-1, 0], v_t, rtol=1e-7)


def test_descent_from_horizontal_flight_turns_vertical():
    """Released at 40 m/s horizontally, the air-relative velocity turns to (0, 0, -v_t)."""
    v_t = np.sqrt(2.0 * CHUTE.mass_kg * G0_MPS2 / (RHO * CHUTE.drag_area_m2))
    dt, n = 5.0e-3, 6000                                    # 30 s, about 20 tau
    qs, vs, _ = _descent(CHUTE, RHO, jnp.array([1.0, 0.0, 0.0, 0.0]), jnp.array([40.0, 0.0, 0.0]), dt, n)
    v_world = quat_to_matrix(qs[-1]) @ vs[-1]
    # the horizontal part decays at least as exp(-t/tau) after the dive: < 1e-6 of v_t
    np.testing.assert_allclose(v_world, [0.0, 0.0, -v_t], atol=1e-6 * v_t)


@pytest.mark.parametrize("exponent", [1.0, 2.0])
def test_drag_area_filling_law(exponent):
    chute = dataclasses.replace(CHUTE, fill_exponent=exponent)
    speed = 210.0
    d0 = np.sqrt(4.0 * chute.drag_area_m2 / (np.pi * chute.drag_coefficient))
    t_f = chute.fill_constant * d0 / speed
    np.testing.assert_allclose(parachute.fill_time(chute, speed), t_f, rtol=1e-14)
    frac = np.array([0.05, 0.25, 0.5, 0.8, 0.99])
    got = jax.vmap(lambda t: parachute.drag_area(chute, t, speed))(frac * t_f)
    np.testing.assert_allclose(got, chute.drag_area_m2 * frac**exponent, rtol=1e-12)
    after = jax.vmap(lambda t: parachute.drag_area(chute, t, speed))(np.array([1.0, 1.5, 10.0]) * t_f)
    np.testing.assert_allclose(after, chute.drag_area_m2, rtol=1e-14)


@pytest.mark.parametrize("area, cd", [(2.0, 0.6), (3.0, 0.56), (4.0, 0.8)])
def test_nominal_diameter(area, cd):
    chute = dataclasses.replace(CHUTE, drag_area_m2=area, drag_coefficient=cd)
    d0 = float(parachute.nominal_diameter(chute))
    np.testing.assert_allclose(cd * np.pi * d0**2 / 4.0, area, rtol=1e-14)
    # Knacke: CA 2-4 m^2 at Cd 0.6 is a canopy of 2.1-2.9 m
    if cd == 0.6:
        assert 2.0 < d0 < 3.0


RISERS = [Chute(), Chute(riser_length_m=10.0, riser_rated_load_n=40_000.0, riser_rated_strain=0.05)]


@pytest.mark.parametrize("chute", RISERS)
def test_riser_stiffness_and_taut_tension(chute):
    k = chute.riser_rated_load_n / (chute.riser_rated_strain * chute.riser_length_m)
    np.testing.assert_allclose(riser.stiffness(chute), k, rtol=1e-14)
    width = 1e-3 * chute.riser_length_m            # the ramps' smoothing width
    stretch = np.array([20.0, 50.0, 200.0]) * width
    got = jax.vmap(lambda s: riser.tension(s, 0.0, chute))(stretch)
    # taut by >= 20 smoothing widths: the softplus error is width*log(1 + e^-20) ~ 2e-9 width
    np.testing.assert_allclose(got, k * stretch, rtol=1e-6)
    # stretching at a rate adds the linear damping c = 2 zeta sqrt(k m)
    c = 2.0 * chute.riser_damping_ratio * np.sqrt(k * chute.mass_kg)
    np.testing.assert_allclose(riser.tension(stretch[1], 0.3, chute), k * stretch[1] + 0.3 * c, rtol=1e-6)


@pytest.mark.parametrize("chute", RISERS)
def test_riser_slack_tension_is_zero(chute):
    width = 1e-3 * chute.riser_length_m
    k = float(riser.stiffness(chute))
    c = 2.0 * chute.riser_damping_ratio * np.sqrt(k * chute.mass_kg)
    stretch = -np.array([20.0, 100.0, 500.0]) * width          # slack by >= 20 widths
    rate = np.array([0.0, 3.0, -3.0])
    slack = np.asarray(jax.vmap(lambda s, r: riser.tension(s, r, chute))(stretch, rate))
    # The result is gated by the slack indicator sigmoid(stretch, width) < exp(stretch/width)
    # on a smoothed force of at most k width log 2 + c |rate|. 1e-6 relative: the sigmoid is
    # (1 + tanh(x/2))/2, whose cancellation near -1 costs eps / e^-20 ~ 1e-7 in float64.
    bound = np.exp(stretch / width) * (k * width * np.log(2.0) + c * np.abs(rate))
    assert np.all(slack >= 0.0)
    assert np.all(slack <= bound * (1.0 + 1e-6))
    # i.e. zero on the scale of the canopy's weight (~100 N): micro-newtons at most
    assert np.all(slack < 1e-8 * chute.riser_rated_load_n)


@pytest.mark.parametrize("chute", RISERS)
def test_riser_tension_never_negative(chute):
    stretch = np.linspace(-0.1, 0.1, 81) * chute.riser_length_m
    rate = np.linspace(-60.0, 60.0, 41)
    s, r = np.meshgrid(stretch, rate)
    t = jax.vmap(lambda a, b: riser.tension(a, b, chute))(s.ravel(), r.ravel())
    assert np.all(np.isfinite(np.asarray(t)))
    assert float(jnp.min(t)) >= 0.0


def test_riser_force_acts_along_the_riser():
    chute = CHUTE
    u = jnp.array([-0.8, 0.36, 0.48])                # unit vector, nozzle to confluence point
    stretch = 0.4
    p_n = jnp.array([6.0, 0.2, 1.5])
    p_c = p_n + (chute.riser_length_m + stretch) * u
    force, t = riser.riser_force(p_n, jnp.zeros(3), p_c, jnp.zeros(3), chute)
    # 0.4 m is >= 13 smoothing widths (0.03 m): softplus error < 1e-6 relative
    np.testing.assert_allclose(t, float(riser.stiffness(chute)) * stretch, rtol=1e-5)
    np.testing.assert_allclose(force, t * u, rtol=1e-12)
