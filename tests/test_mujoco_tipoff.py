"""Cross-validation of the roll-out and tip-off against MuJoCo's C engine (gravity only).

The same scenario (no air loads, no parachute) runs in the simulator and in MuJoCo with the
model of `airlaunch_jax.crosscheck.mjcf` (rigid, stiff contacts, Coulomb friction, sharp-ended rails on
a rounded sill). The MuJoCo side is first checked on its own: against the closed form of
the roll-out before tipping, and against figures of an independent MuJoCo model of this
geometry. Then the two simulations are compared, and a deliberately wrong MuJoCo model
must fail the comparison (the tolerances can fail).

Cost: the simulator compiles once (the three carrier pitches are one `jax.vmap`), about
10-20 s; each MuJoCo run takes 0.3-1.5 s.
"""
import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

import airlaunch_jax as aj  # noqa: E402
from airlaunch_jax.physics.atmosphere import G0_MPS2  # noqa: E402
from airlaunch_jax.crosscheck.mjcf import to_mjcf  # noqa: E402
from airlaunch_jax.crosscheck.tipoff import mujoco_tipoff  # noqa: E402
from airlaunch_jax.crosscheck.tolerances import within  # noqa: E402

jax.config.update("jax_enable_x64", True)

PITCHES = (3.0, 5.0, 8.0)
DURATION_S = {3.0: 13.0, 5.0: 10.0, 8.0: 8.0}    # MuJoCo: exit (11.4 / 8.0 / 6.0 s) + 1.5 s or more
PROJECT_DURATION_S = 13.0                         # one static grid for the vmapped pitches


def _with(scenario, part, **changes):
    return dataclasses.replace(scenario, **{part: dataclasses.replace(getattr(scenario, part), **changes)})


BASE = dataclasses.replace(aj.default_scenario(), aero=None, chute=None)


def _at_pitch(pitch_deg, scenario=BASE):
    return _with(scenario, "carrier", pitch_deg=pitch_deg)


# ------------------------------------------------------------------------------ runs, once

@pytest.fixture(scope="module")
def mujoco_runs():
    return {p: mujoco_tipoff(_at_pitch(p), DURATION_S[p]) for p in PITCHES}


@pytest.fixture(scope="module")
def project_runs():
    """The simulator at the three pitches in one compiled, vmapped run."""
    s = _with(BASE, "sim", duration_s=PROJECT_DURATION_S, output_interval_s=BASE.sim.dt_s)

    def run(pitch):
        traj = aj.simulate(_at_pitch(pitch, s))
        m = aj.metrics(traj)
        return (traj.t_s, traj.pitch_deg, traj.pitch_rate_dps, traj.pallet_distance_m,
                m.exit_time_s, m.min_ceiling_clearance_m)

    out = jax.vmap(run)(jnp.array(PITCHES))
    runs = {}
    for i, p in enumerate(PITCHES):
        t, pitch, rate, pallet, t_exit, clearance = (np.asarray(x[i]) for x in out)
        t_exit = float(t_exit)
        r = dict(exit_time_s=t_exit, min_ceiling_clearance_m=float(clearance))
        for suffix, when in (("at_exit", t_exit), ("exit_plus_1s", t_exit + 1.0)):
            for name, values in (("pitch_deg", pitch), ("pitch_rate_dps", rate), ("pallet_distance_m", pallet)):
                r[f"{name}_{suffix}"] = float(np.interp(when, t, values)) if when <= t[-1] else math.nan
        runs[p] = r
    return runs


# ------------------------------------------------------------------ the MuJoCo side alone

def test_free_joint_angular_velocity_is_in_body_axes():
    """MuJoCo's free joint: qvel[3:6] is the angular velocity in body axes, i.e.
    dq/dt = q * (0, omega) / 2 (scalar first), the simulator's convention."""
    model = mujoco.MjModel.from_xml_string(to_mjcf(BASE))
    model.opt.gravity[:] = 0.0
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    model.opt.timestep = 1e-7
    data = mujoco.MjData(model)
    q = np.array([0.8, 0.3, -0.4, 0.33])
    q /= np.linalg.norm(q)
    omega = np.array([0.3, -0.2, 0.5])
    data.qpos[3:7], data.qvel[3:6] = q, omega
    mujoco.mj_step(model, data)
    dq = (data.qpos[3:7] - q) / model.opt.timestep
    w, x, y, z = q
    body = 0.5 * np.array([-x * omega[0] - y * omega[1] - z * omega[2],
                           w * omega[0] + y * omega[2] - z * omega[1],
                           w * omega[1] - x * omega[2] + z * omega[0],
                           w * omega[2] + x * omega[1] - y * omega[0]])   # q * (0, omega) / 2
    np.testing.assert_allclose(dq, body, atol=1e-6)


@pytest.mark.parametrize("pitch", PITCHES)
def test_rollout_before_tipping_matches_closed_form(mujoco_runs, pitch):
    """Before the CG reaches the sill the vehicle slides as a block: s = a t^2 / 2 with
    a = g (sin p - mu cos p), so the CG is over the sill at t = sqrt(2 s0 / a)."""
    r = mujoco_runs[pitch]
    th, mu = math.radians(pitch), BASE.hold.friction_coefficient
    accel = G0_MPS2 * (math.sin(th) - mu * math.cos(th))
    s0 = r["position_m"][0, 0]                      # CG to the sill line at t = 0
    t_over = math.sqrt(2.0 * s0 / accel)
    t_mj = float(np.interp(s0, r["pallet_distance_m"], r["t_s"]))
    assert t_mj == pytest.approx(t_over, rel=5e-4)
    before = r["t_s"] < 0.9 * t_over
    np.testing.assert_allclose(r["pallet_distance_m"][before], 0.5 * accel * r["t_s"][before] ** 2,
                               atol=5e-3)
    # flat on the floor meanwhile: no pitching, no lift-off (contacts stiff to < 1 mm)
    assert np.max(np.abs(r["pitch_deg"][before] - pitch)) < 0.02
    assert np.max(np.abs(r["position_m"][before, 2] - r["position_m"][0, 2])) < 1e-3
    assert r["max_penetration_m"] < 1e-3


# An independent MuJoCo model of the same geometry with a sharp sill (Coulomb friction 0.02,
# stiff contact, gravity only) gave these, with the CG at 45 % of the length from the nozzle:
# carrier pitch -> (exit time s, pitch rate 1 s after exit deg/s)
REFERENCE = {3.0: (11.43, 33.8), 5.0: (8.01, 27.4), 8.0: (6.02, 21.3)}


def _reference_scenario(pitch):
    """The reference's configuration, pinned (independent of later changes to the defaults)."""
    s = _with(BASE, "vehicle", length_m=20.1, mass_kg=32_700.0, diameter_m=2.2, cg_from_nozzle_fraction=0.45,
              nose_length_m=4.0, cradle_height_m=0.4, cradle_aft_m=0.5, cradle_fwd_m=15.0,
              cradle_half_width_m=0.8, nozzle_to_sill_m=6.1, lateral_offset_m=0.0, yaw_deg=0.0,
              rail_tip_radius_m=0.1,      # square rail ends, as the reference had: a 6 cm tip
              roll_gyration_m=0.0, pitch_gyration_m=0.0)    # the reference's solid cylinder
    s = _with(s, "hold", floor_length_m=20.7, ramp_length_m=6.1, width_m=5.49, ceiling_height_m=4.11,
              friction_coefficient=0.02, sill_radius_m=0.005)
    return _at_pitch(pitch, s)


@pytest.mark.parametrize("pitch", PITCHES)
def test_sharp_sill_reproduces_the_independent_model(pitch):
    r = mujoco_tipoff(_reference_scenario(pitch), REFERENCE[pitch][0] + 1.3)
    exit_ref, rate_ref = REFERENCE[pitch]
    # the reference figures are rounded to 0.01 s and 0.1 deg/s; the two models differ in
    # contact details (rail ends, solver settings): 0.5 % and 2 %
    assert r["exit_time_s"] == pytest.approx(exit_ref, rel=5e-3)
    assert r["pitch_rate_dps_exit_plus_1s"] == pytest.approx(rate_ref, rel=2e-2)


# ------------------------------------------------------------ simulator against MuJoCo

# name -> (kind, tolerance). Justification:
# - exit time, 2 %: the acceptance bound; the roll-out is a closed form that both reproduce,
#   so what is left is the sill contact (compliance, rounding) near the exit.
# - pitch rate 1 s after exit, 5 %: the acceptance bound. After exit the vehicle turns freely,
#   so this is the angular momentum gained about the sill, sensitive to the sill contact
#   law and to where the rail's end leaves it; MuJoCo's own step and contact choices move
#   it by ~1 %. At the exit itself the rate rises steeply (the lever arm grows as the
#   cradle end nears the sill), so a 10 ms timing difference moves it by ~1 %: 5 % too.
# - pitch at exit, 1 deg: 3-10 % of the pitch gained while pivoting (10-30 deg above the
#   carrier's). 1 s later the pitch adds the rate's integral (23-34 deg; 5 % of it, the rate's
#   tolerance, is 1.1-1.7 deg): 2 deg.
# - pallet distance, 1 % at exit, 1.5 % 1 s later: at exit it is set by geometry (cradle end
#   on the sill: the CG ~6.5 m aft of it) and the roll-out; afterwards the fall adds the
#   exit speed times 1 s, where a 2 % exit-time difference gives ~1 %.
# - smallest ceiling clearance, 5 cm: the same skin geometry and gap function on both sides.
#   It is reached 0.1-0.25 s before exit, when the rising nose cone passes closest to the
#   ceiling, so it follows the pitch history at about 6-7 cm per degree. The simulator's sill
#   is a 4e7 N/m structure (about 4 mm under the pivot load) where MuJoCo's is rigid: this
#   tips the simulator 0.3-0.7 deg further by exit (halving the sill stiffness adds 0.3 deg,
#   doubling it takes 0.17 deg off), i.e. 2-4 cm of clearance; 5 cm is the 0.75 deg that
#   leaves room for it. A 25 % error in the pitch inertia moves the clearance by 5-20 cm
#   and the pitch by 2-5 deg.
TOLERANCES = {
    "exit_time_s": ("rel", 0.02),
    "pitch_deg_at_exit": ("abs", 1.0),
    "pitch_rate_dps_at_exit": ("rel", 0.05),
    "pallet_distance_m_at_exit": ("rel", 0.01),
    "pitch_deg_exit_plus_1s": ("abs", 2.0),
    "pitch_rate_dps_exit_plus_1s": ("rel", 0.05),
    "pallet_distance_m_exit_plus_1s": ("rel", 0.015),
    "min_ceiling_clearance_m": ("abs", 0.05),
}


def _misfits(project, mj):
    """The compared quantities outside their tolerance: name -> (simulator, MuJoCo, tolerance)."""
    bad = {}
    for name, (kind, tol) in TOLERANCES.items():
        a, b = project[name], mj[name]
        if not within(kind, tol, a, b):        # "rel": relative to the simulator, as in the MJX check
            bad[name] = (a, b, f"{kind} {tol:g}")
    return bad


def _table(project, mj):
    return "\n".join(f"  {n:<32} simulator {project[n]:10.4f}   MuJoCo {mj[n]:10.4f}" for n in TOLERANCES)


@pytest.mark.parametrize("pitch", PITCHES)
def test_simulator_agrees_with_mujoco(project_runs, mujoco_runs, pitch):
    project, mj = project_runs[pitch], mujoco_runs[pitch]
    bad = _misfits(project, mj)
    assert not bad, f"carrier pitch {pitch} deg: outside tolerance {bad}\n{_table(project, mj)}"


def test_observables_are_the_simulators(mujoco_runs):
    """The MuJoCo run's pitch, pitch rate, cradle front and clearance, recomputed by the
    simulator's own `observe` on MuJoCo states, are the same numbers."""
    from airlaunch_jax.sim.observe import observe
    from airlaunch_jax.sim.state import BodyState, State

    pitch = 5.0
    r, s = mujoco_runs[pitch], _at_pitch(pitch)
    idx = np.linspace(0, len(r["t_s"]) - 1, 25).astype(int)
    x0 = jnp.asarray(r["position_m"][0])

    def obs(p, q, w):
        return observe(State(BodyState(p, q, jnp.zeros(3), w), None), x0, s)

    o = jax.vmap(obs)(*(jnp.asarray(r[k][idx]) for k in ("position_m", "quaternion", "angular_velocity_radps")))
    wrapped = lambda deg: np.rad2deg(np.arctan2(np.sin(np.deg2rad(deg)), np.cos(np.deg2rad(deg))))
    np.testing.assert_allclose(np.rad2deg(np.asarray(o.pitch_raw_rad)), wrapped(r["pitch_deg"][idx]), atol=1e-9)
    np.testing.assert_allclose(np.rad2deg(np.asarray(o.pitch_rate_radps)), r["pitch_rate_dps"][idx], atol=1e-9)
    np.testing.assert_allclose(np.asarray(o.cradle_front_x_m), r["cradle_front_x_m"][idx], atol=1e-9)
    np.testing.assert_allclose(np.asarray(o.pallet_distance_m), r["pallet_distance_m"][idx], atol=1e-9)
    np.testing.assert_allclose(np.asarray(o.ceiling_clearance_m), r["ceiling_clearance_m"][idx], atol=1e-9)


def _scale_transverse_inertia(model):
    vehicle = model.body("vehicle").id
    model.body_inertia[vehicle, 1:] *= 1.25


def test_a_planted_error_fails_the_comparison(project_runs):
    """A MuJoCo model with 25 % more pitch/yaw inertia than the scenario's must fall outside
    the tolerances at every pitch: the comparison can fail."""
    for pitch in PITCHES:
        wrong = mujoco_tipoff(_at_pitch(pitch), DURATION_S[pitch], model_hook=_scale_transverse_inertia)
        bad = _misfits(project_runs[pitch], wrong)
        assert bad, f"carrier pitch {pitch} deg: the planted error went unnoticed\n{_table(project_runs[pitch], wrong)}"
