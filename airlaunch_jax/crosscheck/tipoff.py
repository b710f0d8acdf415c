"""Roll-out and tip-off in MuJoCo's C engine, for cross-validation of the simulator.

`mujoco_tipoff(scenario, duration_s)` loads `to_mjcf(scenario)` (hold, vehicle and cradle;
gravity only: no air loads, no parachute), steps it and returns the samples and the same
observables the simulator reports, computed with the simulator's definitions
(`sim.observe`, `sim.integrate`): pitch of the nose above the horizon and its rate, the
exit time (cradle's forward end passing the sill, located by linear interpolation
between samples), the pallet distance and the smallest ceiling clearance (the
simulator's own geometry function).

Optional: needs the `mujoco` package (`pip install airlaunch_jax[mujoco]`).
"""
import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from .mjcf import jax_float64, to_mjcf
from ..physics import contact, vehicle_body
from ..physics.rotation import quat_to_matrix


def _carrier_to_world(pitch_deg):
    """Same matrix as `physics.frames.carrier_to_world`, in numpy."""
    th = math.radians(pitch_deg)
    c, s = math.cos(th), math.sin(th)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def _rotations(quaternions):
    """Body-to-carrier rotation matrices of scalar-first unit quaternions, shape (n, 3, 3)."""
    w, x, y, z = (quaternions[:, i] for i in range(4))
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], axis=-2)


def pitch_and_rate(quaternions, angular_velocity_body, pitch_deg):
    """Pitch (rad, unwrapped) and pitch rate (rad/s) as `sim.observe` defines them: the nose
    direction in world (horizon) axes, pitch = atan2(up, fwd), and the rate of that angle."""
    rot = _rotations(quaternions)
    to_world = _carrier_to_world(pitch_deg)
    nose_c = rot[:, :, 0]
    omega_c = np.einsum("nij,nj->ni", rot, angular_velocity_body)
    nose_w = nose_c @ to_world.T
    nose_dot_w = np.cross(omega_c, nose_c) @ to_world.T
    fwd, up = nose_w[:, 0], nose_w[:, 2]
    pitch = np.unwrap(np.arctan2(up, fwd))
    rate = (fwd * nose_dot_w[:, 2] - up * nose_dot_w[:, 0]) / (fwd * fwd + up * up + 1e-12)
    return pitch, rate


def cradle_front_x(positions, quaternions, vehicle):
    """Carrier x of the cradle's forward end, body point (x_fwd, 0, z_rail)."""
    _, x_fwd, _, z_rail = (float(a) for a in vehicle_body.rail_ends(vehicle))
    rot = _rotations(quaternions)
    return positions[:, 0] + rot[:, 0, 0] * x_fwd + rot[:, 0, 2] * z_rail


def first_crossing(t, signal):
    """First time `signal` goes from > 0 to <= 0, by linear interpolation (NaN: never)."""
    hit = np.nonzero((signal[:-1] > 0.0) & (signal[1:] <= 0.0))[0]
    if hit.size == 0:
        return math.nan
    i = hit[0]
    frac = signal[i] / (signal[i] - signal[i + 1])
    return float(t[i] + frac * (t[i + 1] - t[i]))


def ceiling_clearances(positions, quaternions, scenario):
    """Smallest skin-to-ceiling gap at each sample, with the simulator's geometry function."""
    v, hold = scenario.vehicle, scenario.hold
    with jax_float64():
        gap = jax.jit(jax.vmap(lambda p, q: contact.ceiling_clearance(p, quat_to_matrix(q), v, hold)))
        return np.asarray(gap(jnp.asarray(positions), jnp.asarray(quaternions)))


def _interp(t, t_s, values):
    return float(np.interp(t, t_s, values)) if math.isfinite(t) and t <= t_s[-1] else math.nan


def mujoco_tipoff(scenario, duration_s, timestep_s=5e-4, stiff=True, *, sample_every=4,
                  model_hook=None) -> dict:
    """MuJoCo roll-out and tip-off of `scenario` over `duration_s`, gravity only.

    Samples every `sample_every` steps (2 ms at the default 0.5 ms step). The vehicle starts
    at rest in the simulator's initial pose, raised by the simulator's static floor
    deflection (millimetres) so that its rails just touch MuJoCo's stiff floor (the MJCF
    key "on_floor"), and is free from t = 0, as in the simulator with a zero release delay
    (a nonzero `hold.release_delay_s` is not modelled here). `model_hook`, if given, is
    called with the compiled `mujoco.MjModel` before stepping, to perturb the model on
    purpose in tests; the model's derived constants are then recomputed.

    Returns a dict of arrays, shape (n,) unless noted: t_s; position_m (n, 3) CG in carrier
    axes; quaternion (n, 4) scalar first, body to carrier; angular_velocity_radps (n, 3)
    body axes; velocity_mps (n, 3) carrier axes; pitch_deg, pitch_rate_dps, pallet_distance_m,
    cradle_front_x_m, ceiling_clearance_m; and the scalars exit_time_s, pitch_deg_at_exit,
    pitch_rate_dps_at_exit, pallet_distance_m_at_exit, and the same three 1 s after exit
    (`..._exit_plus_1s`), min_ceiling_clearance_m (over the samples), max_penetration_m
    (deepest contact over the samples).
    """
    model = mujoco.MjModel.from_xml_string(to_mjcf(scenario, stiff=stiff, timestep_s=timestep_s))
    data = mujoco.MjData(model)
    if model_hook is not None:
        model_hook(model)
        mujoco.mj_setConst(model, data)    # MuJoCo caches quantities derived from masses and inertias
    # start from the simulator's initial pose with the rails just touching the stiff floor
    mujoco.mj_resetDataKeyframe(model, data, model.key("on_floor").id)
    mujoco.mj_forward(model, data)
    n = int(round(duration_s / (timestep_s * sample_every)))
    qpos = np.empty((n + 1, model.nq))
    qvel = np.empty((n + 1, model.nv))
    t = np.empty(n + 1)
    deepest = 0.0
    qpos[0], qvel[0], t[0] = data.qpos, data.qvel, data.time
    for i in range(1, n + 1):
        mujoco.mj_step(model, data, nstep=sample_every)
        qpos[i], qvel[i], t[i] = data.qpos, data.qvel, data.time
        if data.ncon:
            deepest = max(deepest, -float(np.min(data.contact.dist[:data.ncon])))
    # free joint: qpos = (position, quaternion w x y z), qvel = (linear velocity in world
    # axes, angular velocity in body axes)
    pos, quat = qpos[:, 0:3], qpos[:, 3:7]
    quat = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    vel, omega = qvel[:, 0:3], qvel[:, 3:6]
    v = scenario.vehicle
    pitch, rate = pitch_and_rate(quat, omega, float(scenario.carrier.pitch_deg))
    front = cradle_front_x(pos, quat, v)
    pallet = pos[0, 0] - pos[:, 0]
    clearance = ceiling_clearances(pos, quat, scenario)
    t_exit = first_crossing(t, front)
    out = dict(t_s=t, position_m=pos, quaternion=quat, angular_velocity_radps=omega, velocity_mps=vel,
               pitch_deg=np.rad2deg(pitch), pitch_rate_dps=np.rad2deg(rate), pallet_distance_m=pallet,
               cradle_front_x_m=front, ceiling_clearance_m=clearance, exit_time_s=t_exit,
               min_ceiling_clearance_m=float(np.min(clearance)), max_penetration_m=deepest)
    for suffix, when in (("at_exit", t_exit), ("exit_plus_1s", t_exit + 1.0)):
        for name in ("pitch_deg", "pitch_rate_dps", "pallet_distance_m"):
            out[f"{name}_{suffix}"] = _interp(when, t, out[name])
    return out
