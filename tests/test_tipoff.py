"""The tip-off as a whole: roll-out against Coulomb's closed form, no force once clear of the
sill, smoothing knobs that do not change the physics, and the baseline pinned to its results.

float64 (tests/conftest.py)."""
import csv
import dataclasses
import math
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import airlaunch_jax as aj
from airlaunch_jax.physics.atmosphere import G0_MPS2
from airlaunch_jax.physics import contact
from airlaunch_jax.physics.rotation import quat_to_matrix
from airlaunch_jax.sim.metrics import NAMES
from airlaunch_jax.studies.paper import BASELINE_CASE, BASELINE_STUDY, perturbed

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _with(scenario, part, **changes):
    return dataclasses.replace(scenario, **{part: dataclasses.replace(getattr(scenario, part), **changes)})


GRAVITY_ONLY = dataclasses.replace(aj.default_scenario(), aero=None, chute=None)


# ------------------------------------------------------------------ roll-out: closed form

def test_rollout_speed_matches_coulomb_closed_form():
    """On the floor, before the cradle reaches the sill, the vehicle is a block on an incline:
    v = g (sin p - mu cos p) t. The regularised rolling law is Coulomb's above its creep speed
    (0.01 m/s); from rest the vehicle creeps through it in a few hundredths of a second, so after
    3 s (about 2 m/s) the speed is within 0.2 % of the closed form. A creep speed of 0.1 m/s,
    the old default, would leave it 1.5 % fast, and the test would fail."""
    s = _with(GRAVITY_ONLY, "sim", duration_s=3.0)
    traj = aj.simulate(s)
    d = np.asarray(traj.pallet_distance_m)
    dt_out = s.sim.output_interval_s
    v_end = (3.0 * d[-1] - 4.0 * d[-2] + d[-3]) / (2.0 * dt_out)     # one-sided, second order
    th, mu = math.radians(s.carrier.pitch_deg), s.hold.friction_coefficient
    v_coulomb = G0_MPS2 * (math.sin(th) - mu * math.cos(th)) * 3.0
    assert v_end == pytest.approx(v_coulomb, rel=2e-3)
    assert v_end > v_coulomb            # regularisation only ever lets it creep ahead
    # the whole rail is still forward of the sill: nothing else acted
    assert float(traj.vehicle_position_m[-1, 0]) - 8.0 > 0.0


def test_regularised_rolling_law_is_coulomb_well_above_creep_speed():
    hold = aj.default_scenario().hold
    axis = jnp.array([1.0, 0.0, 0.0])
    fn = jnp.array([1.0e5])
    for ratio in (10.0, 30.0, 100.0):
        v = ratio * hold.rolling_slip_mps
        f = contact.rolling_friction(jnp.array([[-v, 0.0, 0.0]]), fn, axis, hold)[0]
        exact = hold.friction_coefficient * float(fn[0])
        # mu N v / sqrt(v^2 + c^2) = mu N (1 - c^2 / 2v^2 + ...): 0.5 % at ten creep speeds
        assert float(f[0]) == pytest.approx(exact, rel=0.5 / ratio ** 2 * 1.01)
        assert abs(float(f[1])) + abs(float(f[2])) == 0.0


# --------------------------------------------------------- no force once clear of the sill

@pytest.fixture(scope="module")
def gravity_run():
    s = _with(GRAVITY_ONLY, "sim", duration_s=9.5, output_interval_s=GRAVITY_ONLY.sim.dt_s)
    return s, aj.simulate(s)


def test_no_contact_force_once_clear_of_the_sill(gravity_run):
    s, traj = gravity_run
    v, hold = s.vehicle, s.hold
    t_exit = float(aj.metrics(traj).exit_time_s)

    def force_and_gap(pos, q):
        rot = quat_to_matrix(q)
        f, m = contact.hold_contact(pos, rot, jnp.zeros(3), jnp.zeros(3), v, hold)
        return jnp.sum(jnp.abs(f)) + jnp.sum(jnp.abs(m)), contact.sill_gap(pos, rot, v, hold)

    load, gap = (np.asarray(x) for x in jax.vmap(force_and_gap)(traj.vehicle_position_m,
                                                                 traj.vehicle_quaternion))
    t = np.asarray(traj.t_s)
    after = t > t_exit
    clear = after & (gap > hold.contact_smoothing_m)
    # the rails' skid tips roll off the sill within 0.1-0.2 s of exit (about 0.4 m of tip at
    # 4-7 m/s, while the vehicle falls away), and from then on nothing touches it: exactly zero
    assert clear.sum() > 100
    assert float(t[clear][0]) - t_exit < 0.2
    assert np.all(load[clear] == 0.0)
    # while the rail still rests on the sill the sill carries the vehicle (not zero)
    pivot = (t > t_exit - 1.0) & (t < t_exit)
    assert np.all(load[pivot] > 0.1 * v.mass_kg * G0_MPS2)


# ------------------------------------------------------- smoothing knobs and the metrics' noise

KNOBS = (("hold", "contact_smoothing_m"), ("hold", "rolling_slip_mps"), ("hold", "friction_slip_mps"))


@pytest.fixture(scope="module")
def knob_and_noise_runs():
    """The baseline with each regularisation knob halved and doubled, and with each input of
    studies.NOISE_FIELDS moved by +-1 %: one batch, one compilation."""
    base = aj.default_scenario()
    knobbed = []
    for part, name in KNOBS:
        for factor in (0.5, 2.0):
            obj = getattr(base, part)
            knobbed.append(_with(base, part, **{name: factor * getattr(obj, name)}))
    cases = [base] + knobbed + perturbed(base)
    for c in cases:
        aj.validate(c)
    batch = jax.tree_util.tree_map(lambda *xs: jnp.stack([jnp.asarray(x) for x in xs]), *cases)
    m = jax.jit(jax.vmap(lambda sc: aj.metrics(aj.simulate(sc, axis_name="b")), axis_name="b"))(batch)
    values = {n: np.asarray(getattr(m, n), float) for n in NAMES}
    k = len(knobbed)
    return ({n: x[0] for n, x in values.items()}, {n: x[1:1 + k] for n, x in values.items()},
            {n: x[1 + k:] for n, x in values.items()})


@pytest.mark.parametrize("name", [n for n in NAMES if n != "ignition_pitch_rate_dps"])
def test_regularisation_knobs_move_metrics_less_than_their_noise(knob_and_noise_runs, name):
    """Halving or doubling the contact smoothing or a friction creep speed must not change the
    physics: each metric moves less than it does when a physical input moves by 1 %.
    (The ignition pitch rate is zero at a peak by construction and is left out.)"""
    nominal, knobs, noise = knob_and_noise_runs
    spread = np.max(np.append(noise[name], nominal[name])) - np.min(np.append(noise[name], nominal[name]))
    assert spread > 0.0
    assert np.max(np.abs(knobs[name] - nominal[name])) < spread, (name, knobs[name] - nominal[name], spread)


# ------------------------------------------------------------ golden: the baseline's results

def _baseline_row():
    with open(os.path.join(ROOT, "results", "study_metrics.csv"), newline="") as f:
        for row in csv.DictReader(f):
            if row["study"] == BASELINE_STUDY and row["case"] == BASELINE_CASE:
                return row
    raise AssertionError("results/study_metrics.csv has no baseline row: run `airlaunch study`")


# tolerances a real change breaks: a tenth of what the sill stiffness halved or the smoothing
# knobs move (ms, hundredths of a degree, millimetres); the stored values are full precision
GOLDEN = {"exit_time_s": 1e-3, "ignition_time_s": 2e-3, "ignition_pitch_deg": 1e-2,
          "max_pitch_rate_dps": 5e-3, "min_ceiling_clearance_m": 5e-4, "ignition_altitude_m": 0.05}


def test_baseline_matches_its_stored_results(knob_and_noise_runs):
    """The committed results/ were made by this code: the baseline's metrics reproduce them."""
    nominal, _, _ = knob_and_noise_runs
    row = _baseline_row()
    assert row["ignition_found"] == "True" and row["finite"] == "True"
    for name, tol in GOLDEN.items():
        assert abs(nominal[name] - float(row[name])) <= tol, (name, nominal[name], row[name])
