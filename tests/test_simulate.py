"""The public API: shapes, options, transforms, and non-finite runs reported as such."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import airlaunch_jax as aj
from airlaunch_jax.physics.atmosphere import density
from airlaunch_jax.sim.metrics import NAMES

jax.config.update("jax_enable_x64", True)

SHORT = dataclasses.replace(aj.default_scenario(),
                            sim=dataclasses.replace(aj.default_scenario().sim, duration_s=6.0))


@pytest.fixture(scope="module")
def short_run():
    return aj.simulate(SHORT)


def test_trajectory_shapes_and_time_grid(short_run):
    tr = short_run
    n = len(tr.t_s)
    expected = int(round(SHORT.sim.duration_s / SHORT.sim.output_interval_s)) + 1
    assert n == expected
    for name in ("pitch_deg", "pitch_rate_dps", "pallet_distance_m", "separation_m",
                 "ceiling_clearance_m", "altitude_m"):
        assert getattr(tr, name).shape == (n,), name
    np.testing.assert_allclose(np.diff(np.asarray(tr.t_s)), SHORT.sim.output_interval_s, rtol=1e-12)
    # the grid itself: sample i at i output intervals, from exactly 0 to the end of the span
    np.testing.assert_allclose(np.asarray(tr.t_s), np.arange(n) * SHORT.sim.output_interval_s,
                               rtol=1e-12, atol=0.0)
    assert float(tr.t_s[0]) == 0.0
    assert float(tr.t_s[-1]) == pytest.approx(SHORT.sim.duration_s, rel=1e-12)
    # the running reductions saw the same clock: their last step is the last sample
    assert float(tr.running.t_s) == pytest.approx(float(tr.t_s[-1]), rel=1e-12)
    assert tr.vehicle_position_m.shape == (n, 3) and tr.vehicle_quaternion.shape == (n, 4)
    assert tr.chute_position_m.shape == (n, 3) and tr.riser_tension_n.shape == (n,)
    assert bool(tr.finite)
    for name in ("pitch_deg", "pitch_rate_dps", "pallet_distance_m", "separation_m",
                 "ceiling_clearance_m", "altitude_m", "riser_tension_n", "vehicle_position_m",
                 "vehicle_quaternion", "chute_position_m"):
        assert np.all(np.isfinite(np.asarray(getattr(tr, name)))), name


def test_initial_state_matches_scenario(short_run):
    tr = short_run
    # the vehicle starts level on the floor (`initial_state`: zero pitch relative to it, the
    # scenario's yaw, 0 here), so its pitch above the horizon is the carrier's pitch
    assert SHORT.vehicle.yaw_deg == 0.0
    assert float(tr.pitch_deg[0]) == pytest.approx(SHORT.carrier.pitch_deg, abs=1e-9)
    assert float(tr.pallet_distance_m[0]) == 0.0
    # the sill flies at the carrier altitude; the CG starts above the floor plane
    assert float(tr.altitude_m[0]) > SHORT.carrier.altitude_m
    # the first sample is the initial state, vehicle and canopy
    s0 = aj.initial_state(SHORT)
    np.testing.assert_allclose(np.asarray(tr.vehicle_position_m[0]), np.asarray(s0.vehicle.position_m),
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.asarray(tr.vehicle_quaternion[0]), np.asarray(s0.vehicle.quaternion),
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.asarray(tr.chute_position_m[0]), np.asarray(s0.chute.position_m),
                               rtol=1e-12, atol=1e-12)
    x0, _, z0 = np.asarray(s0.vehicle.position_m)
    assert float(tr.separation_m[0]) == pytest.approx(np.hypot(x0, z0), rel=1e-12)
    # and it has moved by the next sample: the restraint lets go at t = 0
    assert SHORT.hold.release_delay_s == 0.0
    assert not np.allclose(np.asarray(tr.vehicle_position_m[1]), np.asarray(s0.vehicle.position_m),
                           rtol=0.0, atol=1e-6)


def test_metrics_agree_with_the_saved_samples(short_run):
    """The running reductions see every step, the samples every other one: a maximum over the
    steps is at least the maximum over the samples and exceeds it by at most what the signal
    moves in one output interval; a minimum likewise."""
    tr, m = short_run, aj.metrics(short_run)
    dt_out = SHORT.sim.output_interval_s
    pitch, rate = np.asarray(tr.pitch_deg), np.asarray(tr.pitch_rate_dps)
    clearance = np.asarray(tr.ceiling_clearance_m)
    eps = 1e-9
    assert float(m.max_pitch_deg) >= pitch.max() - eps
    assert float(m.max_pitch_deg) <= pitch.max() + np.abs(rate).max() * dt_out
    assert float(m.max_pitch_rate_dps) >= rate.max() - eps
    assert float(m.max_pitch_rate_dps) <= rate.max() + np.abs(np.diff(rate)).max() + eps
    assert float(m.min_ceiling_clearance_m) <= clearance.min() + eps
    assert float(m.min_ceiling_clearance_m) >= clearance.min() - np.abs(np.diff(clearance)).max() - eps
    # exit inside the span; the pitch still rising at its end (the peak comes near 11.8 s),
    # so no ignition point: the ignition values are those of the last sample
    t_exit = float(m.exit_time_s)
    assert 0.0 < t_exit < SHORT.sim.duration_s
    assert np.all(rate[np.asarray(tr.t_s) > t_exit] > 0.0)
    assert not bool(m.ignition_found)
    assert float(m.ignition_time_s) == pytest.approx(float(tr.t_s[-1]), rel=1e-12)
    assert float(m.ignition_pitch_deg) == pytest.approx(float(pitch[-1]), rel=1e-12)
    assert float(m.ignition_pitch_rate_dps) == pytest.approx(float(rate[-1]), rel=1e-12)
    assert float(m.ignition_altitude_m) == pytest.approx(float(tr.altitude_m[-1]), rel=1e-12)
    assert float(m.ignition_separation_m) == pytest.approx(float(tr.separation_m[-1]), rel=1e-12)


def test_riser_tension_is_a_pull(short_run):
    """A riser pulls or is slack, never pushes; once the canopy has filled it pulls."""
    tension = np.asarray(short_run.riser_tension_n)
    assert np.all(tension >= 0.0)
    t = np.asarray(short_run.t_s)
    assert np.all(tension[t >= 2.0] > 0.0)


def test_vehicle_rolls_aft_and_pallet_distance_grows(short_run):
    d = np.asarray(short_run.pallet_distance_m)
    assert d[-1] > 10.0
    assert np.all(np.diff(d) > -1e-6)     # rolls aft monotonically (restraint released at t = 0)
    # and strictly, from the first sample on, while the cradle is on the floor (before exit)
    on_floor = np.asarray(short_run.t_s) <= float(aj.metrics(short_run).exit_time_s)
    assert on_floor.sum() > 10
    assert np.all(np.diff(d[on_floor]) > 0.0)


def test_no_parachute_and_no_aero_options_run():
    """Both options run, and each leaves out what it says: without the parachute the roll-out
    is gravity against rolling friction (the shielded hold flow adds little: 2 % of the drive);
    without air loads on the vehicle the parachute still pulls (tension q CA once filled)."""
    no_chute = aj.simulate(dataclasses.replace(SHORT, chute=None))
    no_aero = aj.simulate(dataclasses.replace(SHORT, aero=None))
    assert bool(no_chute.finite) and bool(no_aero.finite)
    assert np.all(np.isnan(np.asarray(no_chute.chute_position_m)))
    assert np.all(np.asarray(no_chute.riser_tension_n) == 0.0)
    th, mu = np.deg2rad(SHORT.carrier.pitch_deg), SHORT.hold.friction_coefficient
    i = int(np.searchsorted(np.asarray(no_chute.t_s), 3.0))
    rollout = 0.5 * 9.80665 * (np.sin(th) - mu * np.cos(th)) * 3.0 ** 2
    assert float(no_chute.pallet_distance_m[i]) == pytest.approx(rollout, rel=0.02)
    q_ca = 0.5 * float(density(SHORT.carrier.altitude_m)) * SHORT.carrier.speed_mps ** 2 * SHORT.chute.drag_area_m2
    j = int(np.searchsorted(np.asarray(no_aero.t_s), 2.0))
    assert float(no_aero.riser_tension_n[j]) == pytest.approx(q_ca, rel=0.05)
    # the parachute's pull makes the roll-out faster than gravity alone
    assert float(no_aero.pallet_distance_m[i]) > 1.5 * rollout


def test_simple_parachute_model_pulls_like_kirchhoff_in_steady_tow():
    """Paper ref. [9] (tension q CA along the nozzle's air velocity) against the 6-DOF canopy
    on its riser: once the canopy has filled, both pull with about q CA."""
    simple = dataclasses.replace(SHORT, chute=dataclasses.replace(SHORT.chute, model=aj.ChuteModel.SIMPLE))
    t_k = aj.simulate(SHORT)
    t_s = aj.simulate(simple)
    i = int(np.searchsorted(np.asarray(t_k.t_s), 2.0))
    # the nozzle's air speed: free stream V along the horizon, vehicle rolling aft along the floor
    d = np.asarray(t_s.pallet_distance_m)
    v_aft = (d[i + 1] - d[i - 1]) / (2 * SHORT.sim.output_interval_s)
    th = np.deg2rad(SHORT.carrier.pitch_deg)
    v = SHORT.carrier.speed_mps
    airspeed2 = (v * np.cos(th) - v_aft) ** 2 + (v * np.sin(th)) ** 2
    rho = float(density(SHORT.carrier.altitude_m))
    q_ca = 0.5 * rho * airspeed2 * SHORT.chute.drag_area_m2
    assert float(t_s.riser_tension_n[i]) == pytest.approx(q_ca, rel=0.005)
    # the 6-DOF canopy pulls q CA at its own air speed, within the riser's residual bounce
    assert float(t_k.riser_tension_n[i]) == pytest.approx(q_ca, rel=0.03)


def test_jit_of_simulate_equals_eager_call(short_run):
    tr = jax.jit(aj.simulate)(SHORT)
    np.testing.assert_allclose(np.asarray(tr.pitch_deg), np.asarray(short_run.pitch_deg), rtol=1e-12)


def test_non_finite_run_is_reported_not_returned_as_numbers():
    """A NaN that reaches the physics under tracing (validation cannot see it) is flagged."""
    def run(pitch):
        s = dataclasses.replace(SHORT, carrier=dataclasses.replace(SHORT.carrier, pitch_deg=pitch))
        return aj.simulate(s)
    tr = jax.jit(run)(jnp.nan)
    m = aj.metrics(tr)
    assert not bool(tr.finite) and not bool(m.finite)
    assert np.all(np.isnan(np.asarray(tr.pitch_deg)))
    assert all(np.isnan(float(getattr(m, n))) for n in NAMES)
