"""Smooth contact between the vehicle (and its cradle) and the hold.

Penalty normal force with damping (Hunt and Crossley style, gated by a smooth contact
indicator) and regularised Coulomb friction: every force is continuous and differentiable
in the state and in every parameter. Surfaces, in carrier axes (origin on the sill):
- floor and ramp: plane z = 0 for 0 <= x <= floor + ramp length, touched by the cradle rails;
- sill: the ramp's aft edge, the line x = z = 0, touched by the rail lines (edge-edge
  contact; this is the tip-off pivot);
- ceiling: plane z = ceiling height for x >= ceiling_aft_x, touched by the vehicle's skin;
- side walls: planes y = +-width/2 along the floor, touched by the skin.
A surface's extent is a smooth window of width 10 x the penetration smoothing length.
Forces and moments returned are in carrier axes, moments about the vehicle's CG.
"""
import jax.numpy as jnp

from ..smooth import sigmoid, smooth_coulomb, smoothstep, soft_relu, window
from . import vehicle_body


def _edge_width(hold):
    return 10.0 * hold.contact_smoothing_m


def normal_force(penetration, normal_velocity, hold):
    """Penalty force k*pen - c*v_n where touching, never pulling (both smoothed)."""
    s = hold.contact_smoothing_m
    touching = sigmoid(penetration, s)
    raw = (hold.contact_stiffness_npm * soft_relu(penetration, s)
           - hold.contact_damping_nspm * normal_velocity * touching)
    return soft_relu(raw, 0.1 * hold.contact_stiffness_npm * s)


def _apply(points, forces, cg):
    return jnp.sum(forces, axis=0), jnp.sum(jnp.cross(points - cg, forces), axis=0)


def floor_contact(pos, rot, vel, omega_c, vehicle, hold):
    """Cradle rails on the floor and ramp."""
    pts = pos + vehicle_body.cradle_points(vehicle) @ rot.T
    vpt = vel + jnp.cross(omega_c, pts - pos)
    on_floor = window(pts[:, 0], 0.0, hold.floor_length_m + hold.ramp_length_m, _edge_width(hold))
    fn = normal_force(-pts[:, 2], vpt[:, 2], hold) * on_floor
    ft = smooth_coulomb(vpt[:, :2], fn, hold.friction_coefficient, hold.friction_slip_mps)
    forces = jnp.concatenate([ft, fn[:, None]], axis=1)
    return _apply(pts, forces, pos)


def sill_contact(pos, rot, vel, omega_c, vehicle, hold):
    """Edge-edge contact of the ramp sill (line along y through the origin) with each rail."""
    x_aft, x_fwd, half_w, z_rail = vehicle_body.rail_ends(vehicle)
    d = rot[:, 0]                      # rail direction (body x) in carrier axes
    n = rot[:, 2]                      # rail normal, pointing into the vehicle
    e_y = jnp.array([0.0, 1.0, 0.0])
    forces, points = [], []
    for side in (1.0, -1.0):
        a = pos + rot @ jnp.stack([0.0 * x_aft, side * half_w, z_rail])  # rail point at body x = 0
        w0 = -a                          # sill origin minus rail origin
        b = d[1]
        denom = jnp.maximum(1.0 - b * b, 1e-6)
        s = (d @ w0 - b * (e_y @ w0)) / denom      # station along the rail (body x)
        u = (b * (d @ w0) - (e_y @ w0)) / denom    # station along the sill (carrier y)
        rail_pt = a + s * d
        sill_pt = u * e_y
        pen = -(rail_pt - sill_pt) @ n
        v_pt = vel + jnp.cross(omega_c, rail_pt - pos)
        gate = (window(s, x_aft, x_fwd, _edge_width(hold))
                * window(u, -0.5 * hold.width_m, 0.5 * hold.width_m, _edge_width(hold))
                * sigmoid(2.0 * radius_guard(vehicle) - pen, _edge_width(hold)))
        fn = normal_force(pen, v_pt @ n, hold) * gate
        v_t = v_pt - (v_pt @ n) * n
        ft = smooth_coulomb(v_t[None, :], fn[None], hold.friction_coefficient, hold.friction_slip_mps)[0]
        forces.append(fn * n + ft)
        points.append(sill_pt)
    return _apply(jnp.stack(points), jnp.stack(forces), pos)


def radius_guard(vehicle):
    """Deepest penetration still taken as contact (deeper means the edge is on the far side)."""
    return vehicle_body.radius(vehicle) + vehicle.cradle_height_m


def _skin_extreme(pos, rot, vehicle, normal):
    """For each body station: centre, local radius, and the skin point furthest along `normal`."""
    x, _, r = vehicle_body.stations(vehicle)
    centres = pos + jnp.outer(x, rot[:, 0])
    axis = rot[:, 0]
    perp = normal - (normal @ axis) * axis
    perp_len = jnp.sqrt(perp @ perp + 1e-9)
    extreme = centres + r[:, None] * (perp / perp_len)[None, :]
    return extreme, r * perp_len


def ceiling_gap(pos, rot, vehicle, hold):
    """Gap from the skin's highest point at each station to the ceiling (negative = strike).

    Under the ceiling the gap is vertical; aft of its end it is the distance to its aft edge.
    """
    top, _ = _skin_extreme(pos, rot, vehicle, jnp.array([0.0, 0.0, 1.0]))
    dz = hold.ceiling_height_m - top[:, 2]
    dx = jnp.maximum(hold.ceiling_aft_x_m - top[:, 0], 0.0)
    return jnp.where(dx > 0.0, jnp.sqrt(dx * dx + dz * dz + 1e-12), dz)


def ceiling_clearance(pos, rot, vehicle, hold):
    """Smallest vehicle-to-ceiling gap over the body (m)."""
    return jnp.min(ceiling_gap(pos, rot, vehicle, hold))


def _skin_plane_contact(pos, rot, vel, omega_c, vehicle, hold, normal, offset, gate_fn):
    """Skin against the plane normal . p = offset, solid on the far side of the normal."""
    pts, _ = _skin_extreme(pos, rot, vehicle, normal)
    pen = pts @ normal - offset
    vpt = vel + jnp.cross(omega_c, pts - pos)
    vn = vpt @ normal
    fn = normal_force(pen, -vn, hold) * gate_fn(pts)
    v_t = vpt - vn[:, None] * normal[None, :]
    ft = smooth_coulomb(v_t, fn, hold.friction_coefficient, hold.friction_slip_mps)
    forces = -fn[:, None] * normal[None, :] + ft
    return _apply(pts, forces, pos)


def ceiling_contact(pos, rot, vel, omega_c, vehicle, hold):
    w = _edge_width(hold)
    x_end = hold.floor_length_m + hold.ramp_length_m
    return _skin_plane_contact(pos, rot, vel, omega_c, vehicle, hold, jnp.array([0.0, 0.0, 1.0]),
                               hold.ceiling_height_m,
                               lambda p: window(p[:, 0], hold.ceiling_aft_x_m, x_end, w))


def wall_contact(pos, rot, vel, omega_c, vehicle, hold):
    w = _edge_width(hold)
    x_end = hold.floor_length_m + hold.ramp_length_m

    def in_hold(p):
        return window(p[:, 0], 0.0, x_end, w) * window(p[:, 2], 0.0, hold.ceiling_height_m, w)

    f_l, m_l = _skin_plane_contact(pos, rot, vel, omega_c, vehicle, hold, jnp.array([0.0, 1.0, 0.0]),
                                   0.5 * hold.width_m, in_hold)
    f_r, m_r = _skin_plane_contact(pos, rot, vel, omega_c, vehicle, hold, jnp.array([0.0, -1.0, 0.0]),
                                   0.5 * hold.width_m, in_hold)
    return f_l + f_r, m_l + m_r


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
