"""Hold contact in the simulator: static floor reaction, jit/vmap against single runs, lateral
motion and wall contact.

Two static configurations are compiled once each and shared through module fixtures:
- "restrained": no air loads, no parachute, restraint on for 5 s, 2.5 s simulated (sim internals);
- "extraction": the default model with a 7 s span (single runs, yawed and offset runs).
"""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import airlaunch_jax as al
from airlaunch_jax.physics.atmosphere import G0_MPS2
from airlaunch_jax.physics import contact, frames, vehicle_body
from airlaunch_jax.physics.rotation import quat_to_matrix
from airlaunch_jax.sim.integrate import integrate
from airlaunch_jax.sim.state import initial_state


def _with(scenario, part, **changes):
    return dataclasses.replace(scenario, **{part: dataclasses.replace(getattr(scenario, part), **changes)})


# ------------------------------------------------------------------------ static reaction

RESTRAINED = _with(_with(dataclasses.replace(al.default_scenario(), aero=None, chute=None),
                         "hold", release_delay_s=5.0), "sim", duration_s=1.0)


@jax.jit
def _settle(scenario):
    """Vehicle state after 2.5 s (250 RK4 steps of 10 ms) from the simulator's initial state."""
    state0 = initial_state(scenario)
    _, samples, _ = integrate(state0, scenario, 25, 10, scenario.sim.dt_s)
    return state0.vehicle, jax.tree_util.tree_map(lambda x: x[-1], samples[0].vehicle)


@pytest.fixture(scope="module", params=[3.0, 8.0], ids=["pitch3", "pitch8"])
def settled(request):
    scenario = _with(RESTRAINED, "carrier", pitch_deg=request.param)
    start, end = _settle(scenario)
    return scenario, start, end


def test_settled_floor_reaction_equals_normal_weight(settled):
    scenario, start, vs = settled
    v, hold = scenario.vehicle, scenario.hold
    rot = quat_to_matrix(vs.quaternion)
    omega_c = rot @ vs.angular_velocity_radps
    f, m = contact.hold_contact(vs.position_m, rot, vs.velocity_mps, omega_c, v, hold)
    weight_normal = v.mass_kg * G0_MPS2 * np.cos(np.deg2rad(scenario.carrier.pitch_deg))
    # the bounce on the cradle contacts (omega ~ 33 rad/s, ~0.28 critical) has decayed by
    # ~e^-23 after 2.5 s: the vehicle is at rest and the reaction is static
    assert float(jnp.linalg.norm(vs.velocity_mps)) < 1e-4
    assert float(jnp.linalg.norm(vs.angular_velocity_radps)) < 1e-5
    # friction lies in the floor plane and the restraint has no normal part, so the normal
    # component of the contact force carries m g cos(pitch) alone. Residual: < 1e-4.
    np.testing.assert_allclose(f[2], weight_normal, rtol=1e-4)
    # no side load in the symmetric case
    assert abs(float(f[1])) < 1e-6 * weight_normal
    # weight and restraint act at the CG, so the contact moment about the CG vanishes at rest:
    # compare with the weight times the vehicle length
    assert float(jnp.linalg.norm(m)) < 1e-5 * weight_normal * v.length_m
    # the restraint holds the CG: gravity along the floor only shifts it by m g sin / k
    shift = v.mass_kg * G0_MPS2 * np.sin(np.deg2rad(scenario.carrier.pitch_deg)) / hold.restraint_stiffness_npm
    np.testing.assert_allclose(start.position_m[0] - vs.position_m[0], shift, rtol=0.05)


def test_settled_total_force_balances(settled):
    scenario, start, vs = settled
    v, hold = scenario.vehicle, scenario.hold
    rot = quat_to_matrix(vs.quaternion)
    f, _ = contact.hold_contact(vs.position_m, rot, vs.velocity_mps, rot @ vs.angular_velocity_radps, v, hold)
    f_r = contact.restraint(vs.position_m, vs.velocity_mps, 1.0, start.position_m, hold)
    total = f + f_r + v.mass_kg * frames.gravity(scenario.carrier)
    # residual acceleration below 1e-5 g: the state is an equilibrium
    assert float(jnp.linalg.norm(total)) < 1e-5 * v.mass_kg * G0_MPS2


# ------------------------------------------------------------------- jit / vmap / single

EXTRACTION = _with(al.default_scenario(), "sim", duration_s=7.0)
PITCHES = (3.0, 5.0, 8.0)


def _run(scenario):
    traj = al.simulate(scenario)
    return al.metrics(traj), traj


@pytest.fixture(scope="module")
def single_runs():
    return [_run(_with(EXTRACTION, "carrier", pitch_deg=p)) for p in PITCHES]


def _metrics_at_pitch(pitch):
    traj = al.simulate(_with(EXTRACTION, "carrier", pitch_deg=pitch))
    return al.metrics(traj), traj.pitch_deg, traj.vehicle_position_m


def _compare(metric_a, metric_b, i=None):
    da, db = metric_a.as_dict(), metric_b.as_dict()
    for name in da:
        b = db[name] if i is None else db[name][i]
        # float64, the same operations in another batching/fusion: rounding only (NaN = NaN)
        np.testing.assert_allclose(np.asarray(da[name], float), np.asarray(b, float), rtol=1e-9,
                                   atol=1e-12, err_msg=name)


def test_single_runs_are_meaningful(single_runs):
    for m, traj in single_runs:
        assert bool(m.finite)
        # the cradle left the hold within the span, so exit time and pitch metrics are live
        assert 0.0 < float(m.exit_time_s) < EXTRACTION.sim.duration_s
        assert float(m.max_pitch_deg) > 10.0


def test_vmap_matches_single_runs(single_runs):
    batched, pitch_deg, position = jax.jit(jax.vmap(_metrics_at_pitch))(jnp.asarray(PITCHES))
    for i, (m, traj) in enumerate(single_runs):
        _compare(m, batched, i)
        np.testing.assert_allclose(pitch_deg[i], traj.pitch_deg, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(position[i], traj.vehicle_position_m, rtol=1e-9, atol=1e-9)
    # the batch really differs between pitches
    assert len({round(float(x), 6) for x in batched.exit_time_s}) == len(PITCHES)


def test_jit_wrapper_matches_single_run(single_runs):
    m, pitch_deg, _ = jax.jit(_metrics_at_pitch)(jnp.asarray(PITCHES[1]))
    _compare(single_runs[1][0], m)
    np.testing.assert_allclose(pitch_deg, single_runs[1][1].pitch_deg, rtol=1e-9, atol=1e-9)


# ------------------------------------------------------------------- lateral and walls

@pytest.fixture(scope="module")
def lateral_runs():
    cases = {"yaw+3": dict(yaw_deg=3.0), "yaw-3": dict(yaw_deg=-3.0),
             "offset+1.5": dict(lateral_offset_m=1.5), "offset-1.5": dict(lateral_offset_m=-1.5),
             "drift": dict(lateral_offset_m=1.64, yaw_deg=-4.0)}
    return {k: _run(_with(EXTRACTION, "vehicle", **c)) for k, c in cases.items()}


def test_symmetric_run_stays_on_centreline(single_runs):
    for _, traj in single_runs:
        assert float(jnp.max(jnp.abs(traj.vehicle_position_m[:, 1]))) < 1e-9


def test_yaw_gives_lateral_motion_mirrored(lateral_runs):
    _, plus = lateral_runs["yaw+3"]
    _, minus = lateral_runs["yaw-3"]
    y = np.asarray(plus.vehicle_position_m[:, 1])
    # the CG starts off the centreline (nozzle on it, body yawed) and then drifts sideways
    assert abs(y[0]) > 0.1
    assert float(np.max(np.abs(y - y[0]))) > 0.02
    # the hold, wake and vehicle are mirror symmetric in y: yaw -3 deg is the mirror image
    np.testing.assert_allclose(minus.vehicle_position_m[:, 1], -y, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(minus.pitch_deg, plus.pitch_deg, rtol=1e-9, atol=1e-9)


def _skin_side_excess(traj, scenario):
    """Largest |y| of the skin beyond the wall, over body stations still beside the walls."""
    v, hold = scenario.vehicle, scenario.hold
    x_st, _, r_st = vehicle_body.stations(v)
    rots = jax.vmap(quat_to_matrix)(traj.vehicle_quaternion)
    axis = rots[:, :, 0]
    centres = traj.vehicle_position_m[:, None, :] + x_st[None, :, None] * axis[:, None, :]
    # a circle of radius r normal to the axis reaches r sqrt(1 - a_y^2) sideways
    half = r_st[None, :] * jnp.sqrt(1.0 - axis[:, None, 1] ** 2)
    beside = (centres[..., 0] > 0.0) & (centres[..., 0] < hold.floor_length_m + hold.ramp_length_m)
    excess = jnp.abs(centres[..., 1]) + half - 0.5 * hold.width_m
    return float(jnp.max(jnp.where(beside, excess, -jnp.inf)))


def test_offset_run_stays_between_walls(lateral_runs):
    scenario = _with(EXTRACTION, "vehicle", lateral_offset_m=1.5)
    m, traj = lateral_runs["offset+1.5"]
    _, mirror = lateral_runs["offset-1.5"]
    assert bool(m.finite)
    # the skin starts 0.145 m from the left wall; it may press in by a contact deflection
    # (k = 6e6 N/m per probe, loads of the order of the weight: a few mm), never through
    assert _skin_side_excess(traj, scenario) < 5e-3
    np.testing.assert_allclose(mirror.vehicle_position_m[:, 1], -traj.vehicle_position_m[:, 1],
                               rtol=1e-9, atol=1e-9)


def test_yawed_vehicle_rolls_into_the_wall_and_is_held_off(lateral_runs):
    """Yawed nozzle-side toward the left wall, the cradle rolls along its own axis (wheels
    resist side slip), drifts into the wall, and the wall probes push it back."""
    scenario = _with(EXTRACTION, "vehicle", lateral_offset_m=1.64, yaw_deg=-4.0)
    m, traj = lateral_runs["drift"]
    assert bool(m.finite)
    y = np.asarray(traj.vehicle_position_m[:, 1])
    assert y[np.searchsorted(np.asarray(traj.t_s), 2.5)] - y[0] > 0.05     # drifts toward +y
    n = scenario.vehicle.body_stations

    def wall_push(pos, q):
        f, _ = contact.skin_forces(pos, quat_to_matrix(q), jnp.zeros(3), jnp.zeros(3),
                                   scenario.vehicle, scenario.hold)
        return -jnp.sum(f[n:2 * n, 1])          # the left wall pushes toward -y
    push = np.asarray(jax.vmap(wall_push)(traj.vehicle_position_m, traj.vehicle_quaternion))
    # the skin reaches the wall while still in the hold, and the wall pushes it (0 when clear)
    assert push.max() > 0.0
    first = int(np.argmax(push > 0.0))
    assert float(traj.t_s[first]) < float(m.exit_time_s)
    assert np.all(push >= 0.0)
    # the skin presses in by its contact deflection and never goes through: the last full-radius
    # station to leave over the sill carries the side load alone (k = 3e6 N/m: 8.5 mm measured),
    # far less than the 1.1 m radius a pass-through would show
    assert _skin_side_excess(traj, scenario) < 2e-2


@pytest.mark.parametrize("side", [1.0, -1.0], ids=["left", "right"])
def test_wall_probes_push_vehicle_off_the_wall(side):
    """Vehicle at rest pressed into a side wall by 20 smoothing lengths: each penetrating skin
    station pushes back with k * penetration, summed here from the cone-cylinder geometry."""
    s = al.default_scenario()
    v, hold = s.vehicle, s.hold
    depth = 20.0 * hold.contact_smoothing_m
    r, half_width = 0.5 * v.diameter_m, 0.5 * hold.width_m
    y_cg = side * (half_width - r + depth)
    z_cg = r + v.cradle_height_m
    pos = jnp.array([15.0, y_cg, z_cg])
    f, m = contact.hold_contact(pos, jnp.eye(3), jnp.zeros(3), jnp.zeros(3), v, hold)
    # stations: n strips of the length, radius r on the cylinder, tapering over the nose
    n = v.body_stations
    x = -v.cg_from_nozzle_fraction * v.length_m + (np.arange(n) + 0.5) * v.length_m / n
    nose_tip = (1.0 - v.cg_from_nozzle_fraction) * v.length_m
    r_x = r * np.clip((nose_tip - x) / v.nose_length_m, 0.0, 1.0)
    pen = abs(y_cg) + r_x - half_width
    # a station pressed in by pen > s pushes k (pen - s/2) (the C1 onset of the elastic term)
    # less half the no-pull blend, (0.1 k s + 1 N) / 2; one out of contact pushes exactly 0
    k, s = hold.contact_stiffness_npm, hold.contact_smoothing_m
    per_station = k * (pen - 0.5 * s) - 0.5 * (0.1 * k * s + 1.0)
    assert np.all(pen[pen > 0.0] > s)
    expected = -side * np.sum(per_station[pen > 0.0])
    assert np.sum(pen > 0.0) >= n // 2
    # the law above is exact but for the 1e-9 under the root that normalises each station's skin
    # normal: it pulls each skin point in by r 5e-10 m, k r 5e-10 = 1.7e-3 N a station, 1.4e-8 in all
    np.testing.assert_allclose(f[1], expected, rtol=5e-8)
    # the push acts at the skin's widest points, level with the CG: a yaw moment sum(x F_y)
    # about the CG and no roll
    x_pen = x[pen > 0.0]
    yaw_expected = np.sum(x_pen * (-side) * per_station[pen > 0.0])
    np.testing.assert_allclose(m[2], yaw_expected, rtol=5e-8)
    assert abs(float(m[0])) < 1e-6 * abs(expected) * r


def test_vehicle_clear_of_every_surface_feels_no_contact():
    """Hovering in the hold, 0.3 m above the floor and clear of walls and ceiling: no force."""
    s = al.default_scenario()
    v, hold = s.vehicle, s.hold
    pos = jnp.array([15.0, 0.0, 0.5 * v.diameter_m + v.cradle_height_m + 0.3])
    f, m = contact.hold_contact(pos, jnp.eye(3), jnp.array([-1.0, 0.0, 0.0]), jnp.zeros(3), v, hold)
    # every probe is >= 0.3 m = 300 smoothing lengths from its surface: gates ~e^-300
    weight = v.mass_kg * G0_MPS2
    assert float(jnp.linalg.norm(f)) < 1e-9 * weight
    assert float(jnp.linalg.norm(m)) < 1e-9 * weight * v.length_m
