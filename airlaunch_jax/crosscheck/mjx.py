"""The extraction stepped in MuJoCo MJX, with the simulator's air loads and parachute.

`mjx_simulate(scenario)` steps the scene of `to_mjcf(scenario, mjx=True)` in MJX (MuJoCo's
rigid-body and contact mechanics, written in JAX) and applies every step, through
`xfrc_applied` at the vehicle's CG, the loads MuJoCo does not have: the vehicle's air loads
in the carrier wake (`physics.vehicle_aero.air_loads`), the riser's pull on the nozzle
(`sim.dynamics.chute_loads`) and the cradle restraint before release
(`physics.contact.restraint`). It returns the same `Trajectory` and `Metrics` as `simulate`,
computed with the same observables and running reductions (`sim.observe`,
`sim.integrate.update_running`) at every MJX step, so the two engines differ only in the
vehicle's rigid-body integration and in the hold's contact mechanics.

The parachute: the canopy keeps the simulator's own 6-DOF Kirchhoff state (its added masses,
Munk moment, filling drag and tension-only elastic riser, paper Eq. (2)-(3)), advanced by
RK4 alongside each MJX step with the nozzle's motion interpolated over the step; the riser
force reaches the vehicle at the nozzle. Why not a MuJoCo body on a rope tendon: MuJoCo's
rigid body has one scalar mass, where the canopy's entrained air gives it different masses
along and across its axis (a11 = 2 a22) and a Munk moment; its tendons are either springs
that also push or soft-constraint ropes whose stiffness is a solver time constant, not the
riser's rated-strain law; and the comparison should change the mechanics, not the
parachute model. The canopy is still a (mocap) body of the scene, so renderers and
MuJoCo's viewer draw it and the riser (docs/mjx.md).

Time stepping: MJX's `implicitfast` integrator at `timestep_s` (default 0.5 ms, the C-engine
scene's step: ten steps per contact time constant; docs/mjx.md gives the step study); the
applied loads are held over each step (explicit coupling, first order in the step).

Optional: needs the `mujoco` and `mujoco-mjx` packages (`pip install airlaunch_jax[mjx]`);
this is the only module that imports MJX.
"""
import contextlib
import functools
import io

import jax
import jax.numpy as jnp
import mujoco

# MJX prints to stdout that its optional GPU back end (warp) is absent; we use its JAX one
with contextlib.redirect_stdout(io.StringIO()):
    from mujoco import mjx

from ..physics.atmosphere import air_data
from .mjcf import to_mjcf
from ..physics import contact, frames, vehicle_aero
from ..physics.rotation import quat_normalize
from ..model.scenario import ChuteModel
from ..sim import dynamics
from ..sim.integrate import start_running, update_running
from ..sim.metrics import metrics_of_running
from ..sim.observe import observe
from ..sim.state import BodyState, State, initial_state
from ..sim.programs import ProgramCache, value_key
from ..sim.trajectory import Trajectory, default_key, gust_table, trajectory_of
from ..sim.trajectory import _grid as sim_grid
from ..model.validation import validate

MJX_TIMESTEP_S = 5e-4   # converged: within 0.2 deg and 0.2 % of a 0.25 ms step (docs/mjx.md, section 4)
VEHICLE_BODY = 1        # the vehicle's body id in the scene: the first body after the world (checked)


def _has_canopy(scenario):
    return scenario.chute is not None and scenario.chute.model == ChuteModel.KIRCHHOFF


# ------------------------------------------------------------------------ the scene

# MuJoCo models of recent scenes, by their MJCF text, and the batched programs of recent
# scenarios, by value (`sim.programs`: a scenario with a fitted wake's arrays has a key too)
_SCENES = ProgramCache("MuJoCo scene", size=16)
_BATCHED = ProgramCache("MJX batch", size=8)


def _compiled(xml):
    def build():
        model = mujoco.MjModel.from_xml_string(xml)
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, model.key("on_floor").id)
        mujoco.mj_forward(model, data)
        return model, data
    return _SCENES.get(xml, build)


def scene(scenario, timestep_s=MJX_TIMESTEP_S):
    """The MJX model of the scenario's scene and its initial data (rails just on the floor,
    key "on_floor"), as (mjx.Model, mjx.Data, mujoco.MjModel). Built from concrete values."""
    model, data = _compiled(to_mjcf(scenario, timestep_s=timestep_s, mjx=True))
    assert model.body("vehicle").id == VEHICLE_BODY and model.jnt_qposadr[0] == 0
    mx = mjx.put_model(model)
    dx = mjx.put_data(model, data)
    # a step returns some integer fields at the default integer width: match them, so that
    # the data can be a scan's carry
    out = jax.eval_shape(mjx.step, mx, dx)
    dx = jax.tree_util.tree_map(lambda x, o: jnp.asarray(x).astype(o.dtype), dx, out)
    return mx, dx, model


def _with_traced_gravity(mx, scenario):
    """Gravity from the (possibly traced) carrier pitch, so that vmap and grad reach it."""
    g = frames.gravity(scenario.carrier).astype(mx.opt.gravity.dtype)
    return mx.replace(opt=mx.opt.replace(gravity=g))


# ------------------------------------------------------------------ one step's loads

def vehicle_state(dx):
    """The simulator's vehicle state from MJX data: a free joint's qpos is (CG position,
    quaternion w x y z), its qvel (velocity in world = carrier axes, angular velocity in body
    axes), the simulator's conventions (tests/test_mujoco_tipoff.py checks the latter)."""
    return BodyState(dx.qpos[0:3], quat_normalize(dx.qpos[3:7]), dx.qvel[0:3], dx.qvel[3:6])


def applied_loads(vs, cs, t, initial_pos, scenario, gust_c):
    """Force and moment about the CG (carrier axes) of everything but gravity and contact,
    and the riser tension: the simulator's `sim.dynamics.derivatives` without `hold_contact`."""
    rot, omega_c = dynamics.vehicle_frame(vs)
    force = contact.restraint(vs.position_m, vs.velocity_mps, t, initial_pos, scenario.hold)
    moment = jnp.zeros(3, dtype=force.dtype)
    if scenario.aero is not None:
        air = air_data(frames.altitude(vs.position_m, scenario.carrier))
        f, m = vehicle_aero.air_loads(vs.position_m, rot, vs.velocity_mps, omega_c, air, scenario, gust_c)
        force, moment = force + f, moment + m
    tension = jnp.zeros((), dtype=force.dtype)
    if scenario.chute is not None:
        f, m, _, tension = dynamics.chute_loads(State(vs, cs), rot, omega_c, t, scenario, gust_c)
        force, moment = force + f, moment + m
    return force, moment, tension


def _lerp_vehicle(v0, v1, frac):
    mix = lambda a, b: a + frac * (b - a)
    return BodyState(mix(v0.position_m, v1.position_m), quat_normalize(mix(v0.quaternion, v1.quaternion)),
                     mix(v0.velocity_mps, v1.velocity_mps), mix(v0.angular_velocity_radps, v1.angular_velocity_radps))


# classic RK4 tableau, as `sim.integrate`: stage i at t + C[i] dt from y + A[i] dt k_{i-1}
_RK4_A = (0.0, 0.5, 0.5, 1.0)
_RK4_B = (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0)


def canopy_step(cs, v0, v1, t, dt, scenario, g0, g1):
    """RK4 step of the Kirchhoff canopy over [t, t + dt], the nozzle moving with the vehicle
    interpolated linearly between its states at the step's ends (v0, v1). The four stages run
    as a loop over one traced evaluation (as `sim.integrate.rk4_step`), to compile once."""
    a = jnp.asarray(_RK4_A, dtype=g0.dtype)
    b = jnp.asarray(_RK4_B, dtype=g0.dtype)

    def stage(i, carry):
        acc, k_prev = carry
        y = jax.tree_util.tree_map(lambda s_, k_: s_ + a[i] * dt * k_, cs, k_prev)
        frac = a[i]                       # the stage's time fraction equals its A here
        vs = _lerp_vehicle(v0, v1, frac)
        rot, omega_c = dynamics.vehicle_frame(vs)
        k = dynamics.chute_loads(State(vs, y), rot, omega_c, t + frac * dt, scenario, g0 + frac * (g1 - g0))[2]
        return jax.tree_util.tree_map(lambda s_, k_: s_ + b[i] * k_, acc, k), k
    zeros = jax.tree_util.tree_map(jnp.zeros_like, cs)
    incr, _ = jax.lax.fori_loop(0, 4, stage, (zeros, zeros))
    new = jax.tree_util.tree_map(lambda s_, d: s_ + dt * d, cs, incr)
    return BodyState(new.position_m, quat_normalize(new.quaternion), new.velocity_mps, new.angular_velocity_radps)


# ------------------------------------------------------------------------ the rollout

def _grid(scenario, timestep_s):
    sim = scenario.sim
    k = max(1, int(round(sim.output_interval_s / timestep_s)))
    n = max(1, int(round(sim.duration_s / (k * timestep_s))))
    return n, k


def _gusts_at(table, t, table_dt):
    """Gust at time t from the simulator's table (one row per simulator step), linearly
    interpolated, so both engines meet the same realisation."""
    x = t / table_dt
    i = jnp.clip(jnp.floor(x).astype(jnp.int32), 0, table.shape[0] - 2)
    frac = jnp.clip(x - i, 0.0, 1.0)
    return table[i] + frac * (table[i + 1] - table[i])


def rollout(mx, dx0, scenario, key, n_samples, steps_per_sample, save=True):
    """n_samples x steps_per_sample MJX steps from dx0; returns (Running, samples or None,
    first sample). Pure in (mx, dx0, scenario, key): jit and vmap at the caller."""
    dt = mx.opt.timestep
    mx = _with_traced_gravity(mx, scenario)
    dtype = dx0.qpos.dtype
    v0 = vehicle_state(dx0)
    initial_pos = v0.position_m
    canopy = _has_canopy(scenario)
    cs0 = initial_state(scenario).chute if canopy else None
    if cs0 is not None:
        cs0 = jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype=dtype), cs0)
    state0 = State(v0, cs0)
    n_sim, k_sim = sim_grid(scenario.sim)
    table = gust_table(scenario, key, n_sim * k_sim).astype(dtype)     # the very table `simulate` draws
    obs0 = observe(state0, initial_pos, scenario)
    run0 = start_running(obs0)

    def loads(vs, cs, t):
        """xfrc_applied for the step from t, and the riser tension at t."""
        f, m, tension = applied_loads(vs, cs, t, initial_pos, scenario, _gusts_at(table, t, scenario.sim.dt_s))
        xfrc = jnp.zeros((mx.nbody, 6), dtype=dtype).at[VEHICLE_BODY].set(jnp.concatenate([f, m]).astype(dtype))
        return xfrc, tension

    # the loads at a state are evaluated once, after the step that reached it, and carried
    # to the next step (and to the saved sample): one traced copy of the load model
    def one_step(carry, _):
        dx, cs, run, obs, xfrc, tension, i = carry
        t = i * dt
        vs = vehicle_state(dx)
        dx = mjx.step(mx, dx.replace(xfrc_applied=xfrc))
        vs1 = vehicle_state(dx)
        if canopy:
            g0, g1 = _gusts_at(table, t, scenario.sim.dt_s), _gusts_at(table, t + dt, scenario.sim.dt_s)
            cs = canopy_step(cs, vs, vs1, t, dt, scenario, g0, g1)
        state = State(vs1, cs)
        obs = observe(state, initial_pos, scenario)
        run = update_running(run, obs, t + dt, state)
        xfrc, tension = loads(vs1, cs, t + dt)
        return (dx, cs, run, obs, xfrc, tension, i + 1), None

    def one_sample(carry, _):
        carry, _ = jax.lax.scan(one_step, carry, None, length=steps_per_sample)
        dx, cs, run, obs, xfrc, tension, i = carry
        if not save:
            return carry, None
        return carry, (State(vehicle_state(dx), cs), obs, run.pitch_rad, tension)

    xfrc0, tension0 = loads(v0, cs0, jnp.zeros((), dtype=dtype))
    carry0 = (dx0, cs0, run0, obs0, xfrc0, tension0, jnp.zeros((), dtype=jnp.int32))
    (_, _, run, _, _, _, _), samples = jax.lax.scan(one_sample, carry0, None, length=n_samples)
    return run, samples, (state0, obs0, run0.pitch_rad, tension0)


@functools.partial(jax.jit, static_argnums=(4, 5))
def _trajectory(mx, dx0, scenario, key, n, k):
    run, samples, first = rollout(mx, dx0, scenario, key, n, k)
    return trajectory_of(run, samples, first, scenario, k * mx.opt.timestep)


def _check_grid(scenario, timestep_s):
    sim = scenario.sim
    k = sim.output_interval_s / timestep_s
    if abs(k - round(k)) > 1e-6 * k or round(k) < 1:
        raise ValueError(f"scenario.sim.output_interval_s = {sim.output_interval_s!r} must be a whole number "
                         f"of MJX steps of {timestep_s!r} s")


def _refuse_options(scenario):
    """The options of the paper's future work that the MJX scene cannot hold, refused by name."""
    if scenario.carrier_motion is not None:
        raise ValueError("scenario.carrier_motion: mjx_simulate cannot take it (MJX steps the vehicle in a fixed "
                         "world, and the hold would have to move under it); set it to None, or use simulate")
    if scenario.slosh is not None:
        raise ValueError("scenario.slosh: mjx_simulate cannot take it (the slosh masses are not in the MJCF scene); "
                         "set it to None, or use simulate")
    if scenario.chute is not None and scenario.chute.riser_segments != 1:
        raise ValueError(f"scenario.chute.riser_segments = {scenario.chute.riser_segments!r}: mjx_simulate takes the "
                         "massless riser only (1); use simulate for the riser with mass")


def mjx_simulate(scenario, key=None, *, timestep_s=MJX_TIMESTEP_S, model_hook=None) -> Trajectory:
    """Simulate one extraction with MJX's rigid-body and contact mechanics and the
    simulator's loads; the same `Trajectory` as `simulate` (samples every
    `scenario.sim.output_interval_s` over `scenario.sim.duration_s`).

    `key` draws the turbulence realisation, as in `simulate` (the same gusts, interpolated to
    the MJX step). timestep_s: MJX's step (s). Precision follows JAX's (float64 with x64).
    `model_hook`, if given, maps the `mjx.Model` to the one stepped (tests plant errors with it)."""
    validate(scenario)
    _refuse_options(scenario)
    _check_grid(scenario, timestep_s)
    mx, dx0, _ = scene(scenario, timestep_s)
    if model_hook is not None:
        mx = model_hook(mx)
    n, k = _grid(scenario, timestep_s)
    return _trajectory(mx, dx0, scenario, default_key() if key is None else key, n, k)


def mjx_metrics_fn(scenario, *, timestep_s=MJX_TIMESTEP_S):
    """A pure function `f(scenario, key) -> Metrics` of one MJX rollout (no saved samples),
    for `jax.vmap` over batches: the benchmark's MuJoCo row.

    The MJX scene (hold and vehicle geometry, masses, friction) is built once from the
    concrete `scenario` given here; the scenarios passed to `f` may differ from it in any
    field that enters the loads (air loads, parachute, restraint, turbulence) and in the
    carrier's pitch, whose gravity is set in the MJX model from the traced value. Example:

        f = jax.jit(jax.vmap(mjx_metrics_fn(s)), in_axes=(0, None))
    """
    validate(scenario)
    _refuse_options(scenario)
    _check_grid(scenario, timestep_s)
    mx, dx0, _ = scene(scenario, timestep_s)
    n, k = _grid(scenario, timestep_s)
    total = n * k

    def f(s, key=None):
        key = default_key() if key is None else key
        run, _, _ = rollout(mx, dx0, s, key, 1, total, save=False)
        return metrics_of_running(run)
    return f


def _batched(scenario, timestep_s):
    """The compiled batch function of one concrete scenario (kept, so repeated calls reuse it)."""
    import dataclasses

    def build():
        f = mjx_metrics_fn(scenario, timestep_s=timestep_s)

        def one(p, ca):
            s = dataclasses.replace(scenario, carrier=dataclasses.replace(scenario.carrier, pitch_deg=p),
                                    chute=dataclasses.replace(scenario.chute, drag_area_m2=ca))
            return f(s)
        return jax.jit(jax.vmap(one))
    return _BATCHED.get((value_key(scenario), float(timestep_s)), build)


def batched_mjx_metrics(scenario, pitch_deg, drag_area_m2, *, timestep_s=MJX_TIMESTEP_S):
    """Metrics of a batch of MJX rollouts (`jax.vmap`) of `scenario` at the given carrier
    pitches (deg) and parachute drag areas (m^2), arrays of one shape (n,): the batch the
    speed benchmark times for `simulate` (benchmarks.bench_simulate.metrics_of)."""
    if scenario.chute is None:
        raise ValueError("batched_mjx_metrics varies the parachute's drag area: the scenario needs a parachute")
    return _batched(scenario, timestep_s)(jnp.asarray(pitch_deg), jnp.asarray(drag_area_m2))


def mjx_versions():
    """Versions of the engines, for tables: {'mujoco': ..., 'mujoco-mjx': ...}."""
    from importlib import metadata
    out = {"mujoco": mujoco.__version__}
    try:
        out["mujoco-mjx"] = metadata.version("mujoco-mjx")
    except metadata.PackageNotFoundError:
        out["mujoco-mjx"] = "unknown"
    return out


__all__ = ["mjx_simulate", "mjx_metrics_fn", "batched_mjx_metrics", "scene", "MJX_TIMESTEP_S", "mjx_versions"]
