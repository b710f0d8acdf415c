"""The riser with mass (`physics.riser_line`): statics, waves, its massless limit, convergence in
N, derivatives, and what it refuses. float64."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import airlaunch_jax as aj
from airlaunch_jax.model.validation import stable_dt
from airlaunch_jax.physics import riser_line
from airlaunch_jax.physics.atmosphere import G0_MPS2
from airlaunch_jax.sim.metrics import NAMES

jax.config.update("jax_enable_x64", True)

BASE = aj.default_scenario()
G = jnp.array([0.0, 0.0, -G0_MPS2])


def chute(**kw):
    return dataclasses.replace(BASE.chute, **kw)


def _hang(c, end_mass):
    """Static shape of a line hanging from the origin with end_mass at its foot: Newton's
    method on the balance of every free point (the interior nodes and the foot)."""
    n, l_s = c.riser_segments, float(riser_line.segment_length(c))
    m_node = riser_line.node_mass(c)
    z0 = -l_s * jnp.arange(1, n + 1, dtype=jnp.float64)
    top = jnp.zeros(3)
    zero_air = jnp.zeros((n, 3))

    def residual(z):
        pts = jnp.stack([0.0 * z, 0.0 * z, z], axis=1)
        nodes = jnp.concatenate([pts[:-1], jnp.zeros((n - 1, 3))], axis=1)
        _, on_foot, on_nodes, _ = riser_line.chain_forces(top, jnp.zeros(3), nodes, pts[-1], jnp.zeros(3),
                                                          zero_air, c, 0.0)
        return jnp.concatenate([(on_nodes + m_node * G)[:, 2], (on_foot + end_mass * G)[2:]])
    z = z0
    for _ in range(30):
        z = z - jnp.linalg.solve(jax.jacfwd(residual)(z), residual(z))
    assert float(jnp.max(jnp.abs(residual(z)))) < 1e-6
    return -float(z[-1]) - c.riser_length_m


@pytest.mark.parametrize("end_mass", [200.0, 500.0])
def test_a_hanging_line_stretches_as_the_closed_form(end_mass):
    """A line hanging under its own weight and a foot mass M stretches by
    (M g L + mu g L^2 / 2) / EA (the elastic bar under gravity, e.g. Timoshenko and Goodier,
    Theory of Elasticity, section 97). The lumped line leaves the half segment at the foot on
    the foot, so it stretches by mu g L^2 (1 - 1/N) / (2 EA) + M g L / EA: within 1/N of the
    closed form, and exactly its discrete value. The foot mass keeps every segment's stretch
    far past the tension law's smooth onset (1e-3 of a segment), where the law is linear."""
    c0 = chute(riser_line_density_kgpm=2.0, riser_rated_load_n=20_000.0)     # a heavy, soft line: a 0.3 m stretch
    ea, mu, length = float(riser_line.axial_stiffness(c0)), c0.riser_line_density_kgpm, c0.riser_length_m
    closed = (end_mass * G0_MPS2 * length + 0.5 * mu * G0_MPS2 * length ** 2) / ea
    errors = []
    for n in (8, 16, 32):
        c = dataclasses.replace(c0, riser_segments=n)
        got = _hang(c, end_mass)
        discrete = (end_mass * G0_MPS2 * length + 0.5 * mu * G0_MPS2 * length ** 2 * (1 - 1 / n)) / ea
        np.testing.assert_allclose(got, discrete, rtol=1e-6)
        errors.append(abs(got - closed) / closed)
        assert errors[-1] <= 1.0 / n
    assert errors[0] > errors[1] > errors[2]


def test_a_tension_wave_runs_at_sqrt_ea_over_mu():
    """A taut line fixed at its far end; its near end starts pulling back at 0.5 m/s. The
    tension step reaches the far end after L / c, c = sqrt(EA / mu) (the one-dimensional wave
    equation; the lumped line's front spreads over a few segments' transit)."""
    n = 60
    c = chute(riser_segments=n, riser_damping_ratio=0.0, riser_drag_coefficient=0.0)
    ea, length = float(riser_line.axial_stiffness(c)), c.riser_length_m
    speed = float(riser_line.wave_speed(c))
    strain = 0.02
    x = jnp.linspace(0.0, -length * (1 + strain), n + 1)
    far = jnp.array([x[-1], 0.0, 0.0])
    pull = jnp.array([0.5, 0.0, 0.0])                 # the near end moves away from the far one
    zero_air = jnp.zeros((n, 3))

    def rates(state, t):
        p_near = pull * t
        nodes = state
        _, on_far, on_nodes, _ = riser_line.chain_forces(p_near, pull, nodes, far, jnp.zeros(3), zero_air, c, 0.0)
        return jnp.concatenate([nodes[:, 3:], on_nodes / riser_line.node_mass(c)], axis=1), on_far[0]

    dt = 0.2 / float(riser_line.highest_rate(c))
    steps = int(2.0 * length / speed / dt)
    nodes0 = jnp.concatenate([jnp.stack([x[1:-1], 0 * x[1:-1], 0 * x[1:-1]], axis=1), jnp.zeros((n - 1, 3))], axis=1)

    def one(carry, i):
        y, t = carry, i * dt
        k1, f = rates(y, t)
        k2, _ = rates(y + 0.5 * dt * k1, t + 0.5 * dt)
        k3, _ = rates(y + 0.5 * dt * k2, t + 0.5 * dt)
        k4, _ = rates(y + dt * k3, t + dt)
        return y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), f
    _, far_tension = jax.lax.scan(one, nodes0, jnp.arange(steps))
    far_tension = np.asarray(far_tension)
    t = dt * np.arange(steps)
    t0, jump = far_tension[0], ea * 0.5 / speed            # the step's tension, EA v / c
    assert abs(t0 - ea * strain) < 1e-6 * ea * strain
    # at a fixed end the step doubles: it arrives when the tension has risen by one step
    arrive = t[np.argmax(far_tension > t0 + jump)]
    assert abs(arrive / (length / speed) - 1.0) < 0.05, (arrive, length / speed)
    assert far_tension.max() > t0 + 1.8 * jump


def _metrics(n, mu=0.1, dt=None):
    sc = dataclasses.replace(BASE, chute=chute(riser_segments=n, riser_line_density_kgpm=mu))
    if dt is None:
        k = int(np.ceil(BASE.sim.output_interval_s / stable_dt(sc)))
        dt = BASE.sim.output_interval_s / k
    sc = dataclasses.replace(sc, sim=dataclasses.replace(sc.sim, dt_s=dt))
    m = aj.metrics(aj.simulate(sc))
    return np.array([float(getattr(m, k)) for k in NAMES])


@pytest.fixture(scope="module")
def massless():
    return _metrics(1, dt=1e-3)


def test_a_nearly_massless_line_flies_the_massless_riser(massless):
    """Two segments with a tenth of the line's mass (0.3 kg on the middle node): the flight of
    the massless riser, within 0.005 deg of ignition pitch and 2 ms of exit. Measured 0.002 deg
    and 0.6 ms; the segments' damping is referred to their own mode (the module's docstring),
    not to the canopy's bounce, which is what is left."""
    light = _metrics(2, mu=0.01)
    i, e = NAMES.index("ignition_pitch_deg"), NAMES.index("exit_time_s")
    assert abs(light[i] - massless[i]) < 0.005
    assert abs(light[e] - massless[e]) < 0.002


def test_the_line_converges_in_its_segment_count(massless):
    """N = 2, 4, 8 at each one's stable step: the ignition pitch's distance from the massless
    riser's grows toward a limit, the increments halving (first order in 1 / N)."""
    i = NAMES.index("ignition_pitch_deg")
    d = [(_metrics(n) - massless)[i] for n in (2, 4, 8)]
    assert d[0] > 0 and d[1] > d[0] and d[2] > d[1]
    ratio = (d[1] - d[0]) / (d[2] - d[1])
    assert 1.6 < ratio < 2.6, (d, ratio)


def test_forward_mode_matches_central_differences():
    """d(exit time, ignition pitch)/d(line density, riser length) at N = 3."""
    def f(p):
        sc = dataclasses.replace(BASE, chute=chute(riser_segments=3, riser_line_density_kgpm=p[0], riser_length_m=p[1]),
                                 sim=dataclasses.replace(BASE.sim, dt_s=1e-3))
        m = aj.metrics(aj.simulate(sc))
        return jnp.stack([m.exit_time_s, m.ignition_pitch_deg])
    p0 = jnp.array([0.3, 30.0])
    jac = np.asarray(jax.jit(jax.jacfwd(f))(p0))
    fj = jax.jit(f)
    for k, h in enumerate((1e-5, 1e-3)):
        e = jnp.zeros(2).at[k].set(h)
        fd = np.asarray((fj(p0 + e) - fj(p0 - e)) / (2 * h))
        np.testing.assert_allclose(jac[:, k], fd, rtol=5e-4, atol=1e-7)
    assert abs(jac[1, 0]) > 1e-3          # the line's mass does move the ignition pitch


def test_the_step_must_resolve_the_line():
    sc = dataclasses.replace(BASE, chute=chute(riser_segments=8))
    with pytest.raises(aj.ScenarioError, match="chute.riser_segments and riser_line_density_kgpm"):
        aj.validate(sc)


@pytest.mark.parametrize("change,match", [
    (dict(riser_segments=2.0), "scenario.chute.riser_segments = 2.0: expected a whole number"),
    (dict(riser_segments=0), "scenario.chute.riser_segments = 0"),
    (dict(riser_segments=2, model=aj.ChuteModel.SIMPLE), "riser_segments = 2 needs scenario.chute.model"),
])
def test_bad_segment_counts_are_refused_by_name(change, match):
    sc = dataclasses.replace(BASE, chute=chute(**change), sim=dataclasses.replace(BASE.sim, dt_s=1e-3))
    with pytest.raises(aj.ScenarioError, match=match):
        aj.validate(sc)


def test_mjx_refuses_the_line_by_name():
    from airlaunch_jax.crosscheck.mjx import mjx_simulate
    sc = dataclasses.replace(BASE, chute=chute(riser_segments=2), sim=dataclasses.replace(BASE.sim, dt_s=2e-3))
    with pytest.raises(ValueError, match="scenario.chute.riser_segments = 2"):
        mjx_simulate(sc)


def test_a_slack_node_falls_freely_in_the_world_while_the_carrier_moves():
    """With the moving carrier (§1a), an interior node of a slack, dragless line is a free
    particle: its world acceleration is g. The world acceleration is rebuilt from the hold's
    kinematics alone, the time derivative (forward mode) of the node's world velocity along the
    state's rates: the carrier's own rates and the node's hold-relative velocity and
    acceleration. The vehicle rests on the floor, so the floor's reaction and the trim moment
    drive the carrier; a frame that left them out (the carrier alone, unloaded) is off by
    about 1 m/s^2."""
    from airlaunch_jax.physics import carrier_motion as cm
    from airlaunch_jax.sim import dynamics
    from airlaunch_jax.physics import parachute
    from airlaunch_jax.sim.state import initial_state
    sc = dataclasses.replace(BASE, carrier_motion=aj.CarrierMotion(),
                             chute=chute(riser_segments=2, riser_drag_coefficient=0.0))
    s0 = initial_state(sc)
    length = sc.chute.riser_length_m
    aft = (s0.chute.position_m - s0.riser[0, :3]) / jnp.linalg.norm(s0.chute.position_m - s0.riser[0, :3])
    nozzle = s0.riser[0, :3] - 0.5 * length * aft          # the one node starts midway along the line
    # the node 2 m aft of the nozzle and the confluence point 4 m: both 15 m segments slack
    p_node = nozzle + 2.0 * aft
    p_canopy = nozzle + (4.0 + float(parachute.line_length(sc.chute))) * aft
    cs = dataclasses.replace(s0.chute, position_m=p_canopy)
    v_node = jnp.array([-2.0, 0.5, 1.0])
    x0 = jnp.array([1.0, 0.02, 0.03, 0.02, 0.0, 0.0])
    state = dataclasses.replace(s0, chute=cs, carrier=x0, riser=jnp.concatenate([p_node, v_node])[None, :])
    rates, _ = dynamics.derivatives(state, 0.0, s0.vehicle.position_m, sc)
    a_rel = rates.riser[0, 3:]
    mo, ca = sc.carrier_motion, sc.carrier
    _, a_world = jax.jvp(lambda x, p, v: cm.point_velocity_world(x, p, v, mo, ca),
                         (x0, p_node, v_node), (rates.carrier, v_node, a_rel))
    np.testing.assert_allclose(np.asarray(a_world), np.asarray(G), rtol=0, atol=1e-9)
    # and the carrier was driven: its pitch acceleration differs from the unloaded carrier's
    unloaded = cm.rates(x0, jnp.zeros(3), jnp.zeros(3), mo, ca, sc.vehicle, jnp.zeros(3))
    assert abs(float(rates.carrier[3] - unloaded[2])) > 1e-3
    assert float(jnp.linalg.norm(rates.carrier[:2] - unloaded[0][:2])) > 1e-3
