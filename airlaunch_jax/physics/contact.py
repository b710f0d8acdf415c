"""Smooth contact between the vehicle (and its cradle) and the hold.

Penalty normal force with damping (gated by a smooth contact indicator, never pulling)
and regularised Coulomb friction: every force is continuous and differentiable in the
state and in every parameter. Surfaces, in carrier axes (origin on the sill):
- floor and ramp: plane z = 0 for 0 <= x <= floor + ramp length, touched by the cradle rails;
- sill: the ramp's aft edge, the line x = z = 0, touched by the rail lines (edge-edge
  contact; this is the tip-off pivot);
- ceiling: plane z = ceiling height for x >= ceiling_aft_x, touched by the vehicle's skin;
- side walls: planes y = +-width/2 along the floor, touched by the skin.
Each surface contributes probes (point, normal pointing into the vehicle, penetration,
extent gate, rolling direction); one contact law then acts on all probes at once.
Friction is anisotropic where the cradle rolls: its wheels roll along the vehicle's axis
(rolling coefficient) and resist side slip (side coefficient); the skin slides on the
ceiling and walls with the side coefficient. So a yawed vehicle rolls along its own axis
and drifts sideways toward a wall, as a wheeled cradle does. A surface's extent along
the hold is a smooth window of width `hold.edge_width_m` (a rounded sill: support fades
over the last decimetres of the ramp instead of within one time step); across the hold
(wall height, sill width) the windows are sharp, 10 x the penetration smoothing length. Forces and moments are in
carrier axes, moments about the vehicle's CG.
"""
from typing import NamedTuple

import jax.numpy as jnp

from ..rotation import dot, rotate
from ..smooth import sigmoid, smoothstep, soft_relu, window
from . import vehicle_body


class Probes(NamedTuple):
    points: jnp.ndarray       # (n, 3) contact points, carrier axes
    normals: jnp.ndarray      # (n, 3) unit normals, along the force on the vehicle
    penetration: jnp.ndarray  # (n,) positive = overlap
    gate: jnp.ndarray         # (n,) 0-1, the surface's extent
    rolls: jnp.ndarray        # (n,) 1 = cradle wheel rolling along body x, 0 = sliding skin


def _edge_width(hold):
    """Where surfaces end along the hold (sill, ramp end, ceiling end): rounded, wide."""
    return hold.edge_width_m


def _side_width(hold):
    """Where surfaces end across the hold (wall height, floor width): sharp, 10 x smoothing."""
    return 10.0 * hold.contact_smoothing_m


def normal_force(penetration, separating_velocity, hold):
    """Penalty force k*pen - c*v_sep where touching, never pulling (both smoothed).

    The outer ramp (no pull when separating fast) is itself gated by the contact indicator,
    so a probe away from its surface feels nothing.
    """
    s = hold.contact_smoothing_m
    touching = sigmoid(penetration, s)
    raw = (hold.contact_stiffness_npm * soft_relu(penetration, s)
           - hold.contact_damping_nspm * separating_velocity * touching)
    return touching * soft_relu(raw, 0.1 * hold.contact_stiffness_npm * s)


def floor_probes(pos, rot, vehicle, hold):
    """Cradle rail points on the floor and ramp."""
    pts = pos + rotate(rot, vehicle_body.cradle_points(vehicle))
    n = pts.shape[0]
    on_floor = window(pts[:, 0], 0.0, hold.floor_length_m + hold.ramp_length_m, _edge_width(hold))
    normals = jnp.broadcast_to(jnp.array([0.0, 0.0, 1.0]), (n, 3))
    return Probes(pts, normals, -pts[:, 2], on_floor, jnp.ones(n))


def radius_guard(vehicle):
    """Depth scale of the sill gate: contact fades out beyond twice this penetration
    (deeper means the edge is on the far side of the cradle, not under it)."""
    return vehicle_body.radius(vehicle) + vehicle.cradle_height_m


def sill_probes(pos, rot, vehicle, hold):
    """Edge-edge contact of the ramp sill (line along y through the origin) with both rails.

    The closest points of two lines (rail: a + s d, sill: u e_y) give the rail station s,
    the sill station u and the penetration along the rail normal.
    """
    x_aft, x_fwd, half_w, z_rail = vehicle_body.rail_ends(vehicle)
    d = rot[:, 0]                      # rail direction (body x) in carrier axes
    n = rot[:, 2]                      # rail normal, pointing into the vehicle
    sides = jnp.array([1.0, -1.0])
    a = pos[None, :] + (sides * half_w)[:, None] * rot[:, 1][None, :] + z_rail * n[None, :]
    b = d[1]
    denom = jnp.maximum(1.0 - b * b, 1e-6)
    d_w0, y_w0 = -dot(a, d), -a[:, 1]    # w0 = sill origin - rail origin
    s = (d_w0 - b * y_w0) / denom      # station along the rail (body x)
    u = (b * d_w0 - y_w0) / denom      # station along the sill (carrier y)
    rail_pt = a + s[:, None] * d[None, :]
    sill_pt = jnp.stack([jnp.zeros_like(u), u, jnp.zeros_like(u)], axis=-1)
    pen = -dot(rail_pt - sill_pt, n)
    w, ws = _edge_width(hold), _side_width(hold)
    gate = (window(s, x_aft, x_fwd, w) * window(u, -0.5 * hold.width_m, 0.5 * hold.width_m, ws)
            * sigmoid(2.0 * radius_guard(vehicle) - pen, ws))
    return Probes(sill_pt, jnp.broadcast_to(n, (2, 3)), pen, gate, jnp.ones(2))


def _skin_extreme(pos, rot, vehicle, normals):
    """Skin point furthest along each normal at each body station, shape (planes, stations, 3)."""
    x, _, r = vehicle_body.stations(vehicle)
    axis = rot[:, 0]
    centres = pos + x[:, None] * axis[None, :]
    perp = normals - dot(normals, axis)[:, None] * axis[None, :]
    perp = perp / jnp.sqrt(jnp.sum(perp * perp, axis=-1, keepdims=True) + 1e-9)
    return centres[None, :, :] + r[None, :, None] * perp[:, None, :]


_SKIN_NORMALS = ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (0.0, -1.0, 0.0))   # ceiling, left, right wall


def skin_probes(pos, rot, vehicle, hold):
    """Vehicle skin against the ceiling and both side walls, each a bounded plane."""
    outward = jnp.array(_SKIN_NORMALS)
    offsets = jnp.stack([hold.ceiling_height_m, 0.5 * hold.width_m, 0.5 * hold.width_m])
    pts = _skin_extreme(pos, rot, vehicle, outward)            # (3, n, 3)
    w, ws = _edge_width(hold), _side_width(hold)
    x_end = hold.floor_length_m + hold.ramp_length_m
    x, z = pts[..., 0], pts[..., 2]
    under_ceiling = window(x[0], hold.ceiling_aft_x_m, x_end, w)
    beside_walls = window(x[1:], 0.0, x_end, w) * window(z[1:], 0.0, hold.ceiling_height_m, ws)
    gate = jnp.concatenate([under_ceiling[None], beside_walls], axis=0)
    pen = jnp.sum(pts * outward[:, None, :], axis=-1) - offsets[:, None]
    normals = jnp.broadcast_to(-outward[:, None, :], pts.shape)
    return Probes(pts.reshape(-1, 3), normals.reshape(-1, 3), pen.reshape(-1), gate.reshape(-1),
                  jnp.zeros(pen.size))


def hold_contact(pos, rot, vel, omega_c, vehicle, hold):
    """Total contact force and moment of floor, sill, ceiling and walls on the vehicle."""
    parts = [floor_probes(pos, rot, vehicle, hold), sill_probes(pos, rot, vehicle, hold),
             skin_probes(pos, rot, vehicle, hold)]
    p = Probes(*(jnp.concatenate(f, axis=0) for f in zip(*parts)))
    arm = p.points - pos
    v_pt = vel + jnp.cross(omega_c, arm)
    vn = jnp.sum(v_pt * p.normals, axis=-1)
    fn = normal_force(p.penetration, vn, hold) * p.gate
    v_t = v_pt - vn[:, None] * p.normals
    forces = fn[:, None] * p.normals + friction(v_t, fn, rot[:, 0], p.rolls, hold)
    return jnp.sum(forces, axis=0), jnp.sum(jnp.cross(arm, forces), axis=0)


def friction(v_t, fn, axis, rolls, hold):
    """Regularised anisotropic Coulomb friction at each probe.

    Slip along the vehicle's axis meets the rolling coefficient where a wheel rolls
    (`rolls` = 1), slip across it the side coefficient; the two share one regularised
    speed, so the force is continuous through zero slip.
    """
    along = jnp.sum(v_t * axis, axis=-1, keepdims=True) * axis
    across = v_t - along
    mu_along = rolls * hold.friction_coefficient + (1.0 - rolls) * hold.side_friction_coefficient
    speed = jnp.sqrt(jnp.sum(v_t * v_t, axis=-1, keepdims=True) + hold.friction_slip_mps**2)
    return -fn[:, None] * (mu_along[:, None] * along + hold.side_friction_coefficient * across) / speed


def ceiling_gap(pos, rot, vehicle, hold):
    """Gap from the skin's highest point at each station to the ceiling (negative = strike).

    Under the ceiling the gap is vertical; aft of its end it is the distance to its aft edge.
    """
    top = _skin_extreme(pos, rot, vehicle, jnp.array([[0.0, 0.0, 1.0]]))[0]
    dz = hold.ceiling_height_m - top[:, 2]
    dx = jnp.maximum(hold.ceiling_aft_x_m - top[:, 0], 0.0)
    return jnp.where(dx > 0.0, jnp.sqrt(dx * dx + dz * dz + 1e-12), dz)


def ceiling_clearance(pos, rot, vehicle, hold):
    """Smallest vehicle-to-ceiling gap over the body (m)."""
    return jnp.min(ceiling_gap(pos, rot, vehicle, hold))


def restraint(pos, vel, t, initial_pos, hold):
    """Cradle restraint: holds the CG in the floor plane until the release delay, then lets go.

    Fully on until t = delay - 20 ms, fully off from t = delay (C1 ramp), so a zero delay
    means free at t = 0.
    """
    ramp_s = 0.02
    on = 1.0 - smoothstep((t - (hold.release_delay_s - ramp_s)) / ramp_s)
    k, c = hold.restraint_stiffness_npm, hold.restraint_damping_nspm
    f = -(k * (pos - initial_pos) + c * vel) * jnp.array([1.0, 1.0, 0.0])
    return on * f
