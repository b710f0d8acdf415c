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
    assert bool(tr.finite)


def test_initial_state_matches_scenario(short_run):
    tr = short_run
    assert float(tr.pitch_deg[0]) == pytest.approx(SHORT.carrier.pitch_deg, abs=1e-9)
    assert float(tr.pallet_distance_m[0]) == 0.0
    # the sill flies at the carrier altitude; the CG starts above the floor plane
    assert float(tr.altitude_m[0]) > SHORT.carrier.altitude_m


def test_vehicle_rolls_aft_and_pallet_distance_grows(short_run):
    d = np.asarray(short_run.pallet_distance_m)
    assert d[-1] > 10.0
    assert np.all(np.diff(d) > -1e-6)     # rolls aft monotonically (restraint released at t = 0)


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
