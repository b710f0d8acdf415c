"""Quantities people look at, computed from one state: pitch, clearances, distances."""
from dataclasses import dataclass

import jax
import jax.numpy as jnp

from ..physics import carrier_motion, contact, frames, penetration, vehicle_body
from ..physics.rotation import cross, quat_to_matrix, rotate, stack


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Observables:
    pitch_raw_rad: jax.Array        # nose above the horizon in the vertical plane, wrapped to (-pi, pi]
    pitch_rate_radps: jax.Array
    pallet_distance_m: jax.Array    # CG travel aft along the floor since t = 0
    separation_m: jax.Array         # CG to the sill line
    separation_rate_mps: jax.Array  # its rate of change
    ceiling_clearance_m: jax.Array  # smallest skin-to-ceiling gap (negative = strike)
    altitude_m: jax.Array           # CG altitude
    climb_rate_mps: jax.Array       # its rate of change
    cradle_front_x_m: jax.Array     # carrier x of the cradle's forward end (exit when < 0)
    penetration_ratio: jax.Array    # deepest overlap with a surface over its limit (> 1: passed through)


def observe(state, initial_pos, scenario) -> Observables:
    """With `scenario.carrier_motion`, pitch, altitude and climb are taken in the world frame
    the carrier moves in (its pitch, climb and rotation added); the rest stays in the hold's."""
    vs, v, carrier, motion = state.vehicle, scenario.vehicle, scenario.carrier, scenario.carrier_motion
    rot = quat_to_matrix(vs.quaternion)
    if motion is None:
        to_world = frames.carrier_to_world(carrier)
    else:
        to_world = carrier_motion.to_world(carrier_motion.pitch(state.carrier, carrier))
    nose_w = rotate(to_world, rot[:, 0])
    nose_dot_w = rotate(to_world, cross(rotate(rot, vs.angular_velocity_radps), rot[:, 0]))
    fwd, up = nose_w[0], nose_w[2]
    pitch = jnp.arctan2(up, fwd)
    pitch_rate = (fwd * nose_dot_w[2] - up * nose_dot_w[0]) / (fwd * fwd + up * up + 1e-12)
    x_aft, x_fwd, _, z_rail = vehicle_body.rail_ends(v)
    front = vs.position_m + rotate(rot, stack([x_fwd, 0.0 * x_fwd, z_rail], 0))
    pos, vel = vs.position_m, vs.velocity_mps
    separation = jnp.sqrt(pos[0] ** 2 + pos[2] ** 2)
    return Observables(
        pitch_raw_rad=pitch,
        pitch_rate_radps=pitch_rate,
        pallet_distance_m=initial_pos[0] - pos[0],
        separation_m=separation,
        separation_rate_mps=(pos[0] * vel[0] + pos[2] * vel[2]) / jnp.maximum(separation, 1e-9),
        ceiling_clearance_m=contact.ceiling_clearance(pos, rot, v, scenario.hold),
        altitude_m=(frames.altitude(pos, carrier) if motion is None
                    else carrier_motion.altitude(state.carrier, pos, motion, carrier)),
        climb_rate_mps=(rotate(to_world, vel)[2] if motion is None
                        else carrier_motion.climb_rate(state.carrier, pos, vel, motion, carrier)),
        cradle_front_x_m=front[0],
        penetration_ratio=penetration.worst_ratio(pos, rot, v, scenario.hold),
    )
