"""The state that changes every step, apart from the static scenario.

Vehicle: CG position and velocity in carrier axes, attitude quaternion (body to carrier),
angular velocity in body axes. Canopy: position in carrier axes, attitude, and its velocity
relative to the air and angular velocity in its own body axes (the Kirchhoff variables).
"""
from dataclasses import dataclass

import jax
import jax.numpy as jnp

from ..physics import carrier_motion, frames, parachute, riser_line, slosh, vehicle_body
from ..physics.rotation import quat_from_axis_angle, quat_from_yaw_pitch, quat_to_matrix


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class BodyState:
    position_m: jax.Array          # (3,) carrier axes
    quaternion: jax.Array          # (4,) scalar first, body to carrier
    velocity_mps: jax.Array        # (3,) vehicle: carrier axes; canopy: body axes, relative to air
    angular_velocity_radps: jax.Array  # (3,) body axes


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class State:
    vehicle: BodyState
    chute: BodyState | None
    carrier: jax.Array | None = None   # (6,) `physics.carrier_motion`, or None: the paper's carrier
    riser: jax.Array | None = None     # (N - 1, 6) the riser's interior nodes (position, velocity; carrier
                                       # axes, relative to the hold), or None: the massless riser
    slosh: jax.Array | None = None     # (tanks, 6) the slosh masses (`physics.slosh`), or None: frozen liquid


def initial_state(scenario) -> State:
    """Vehicle at rest on its cradle, settled on the floor; canopy just deployed behind it."""
    v, hold, carrier = scenario.vehicle, scenario.hold, scenario.carrier
    yaw = jnp.deg2rad(v.yaw_deg)
    q = quat_from_yaw_pitch(yaw, 0.0 * yaw)
    rot = quat_to_matrix(q)
    g_normal = -frames.gravity(carrier)[2]
    x_aft, x_fwd, _, _ = vehicle_body.rail_ends(v)
    settle = v.mass_kg * g_normal / (2.0 * (x_fwd - x_aft) * hold.floor_stiffness_npm2)
    nozzle_c = jnp.stack([v.nozzle_to_sill_m, v.lateral_offset_m,
                          vehicle_body.radius(v) + v.cradle_height_m - settle])
    pos = nozzle_c - rot @ jnp.stack([vehicle_body.nozzle_x(v), 0.0 * yaw, 0.0 * yaw])
    zero3 = jnp.zeros(3, dtype=pos.dtype)
    vehicle = BodyState(pos, q, zero3, zero3)
    chute = None
    if scenario.chute is not None:
        c = scenario.chute
        u_inf = frames.free_stream(carrier)
        u_hat = u_inf / carrier.speed_mps
        p_chute = nozzle_c + (c.riser_length_m + parachute.line_length(c)) * u_hat
        th = jnp.deg2rad(carrier.pitch_deg)
        q_c = quat_from_axis_angle(jnp.array([0.0, 1.0, 0.0]), th)
        v_air = quat_to_matrix(q_c).T @ (-u_inf)
        chute = BodyState(p_chute, q_c, v_air, zero3)
    motion = None if scenario.carrier_motion is None else jnp.zeros(carrier_motion.N_STATE, dtype=pos.dtype)
    line = None
    if scenario.chute is not None and scenario.chute.riser_segments > 1:
        c = scenario.chute
        p_conf = nozzle_c + c.riser_length_m * u_hat
        nodes = riser_line.initial_nodes(nozzle_c, p_conf, c.riser_segments)
        line = jnp.concatenate([nodes, jnp.zeros_like(nodes)], axis=1)       # at rest in the hold
    bobs = None
    if scenario.slosh is not None:
        bobs = slosh.initial_bobs(scenario.slosh, v, pos, rot, frames.gravity(carrier))
    return State(vehicle, chute, motion, line, bobs)
