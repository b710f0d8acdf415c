"""Contact between the vehicle (its cradle and skin) and the hold: real geometry, penalty forces.

Surfaces, in carrier axes (origin on the sill, x forward along the floor, z up):
- floor and ramp: the plane z = 0 for 0 <= x <= floor + ramp length; it ends at the sill;
- sill: the ramp's rounded aft edge, a cylinder of radius R = `hold.sill_radius_m` about the
  line x = 0, z = -R - d0 (along y). It joins the floor to the ramp's underside; its top is
  level with the loaded floor support (d0 = `sill_drop`, the floor's static deflection), so
  the cradle rolls from floor onto sill without a step;
- ceiling: the plane z = ceiling height for ceiling_aft_x <= x <= floor + ramp length;
- side walls: the planes y = +-width/2 along the floor, up to the ceiling.

The cradle has two rails; each rail's bottom is a straight segment along the vehicle's axis.
- Floor support is continuous along the rail (a Winkler foundation, modulus `floor_stiffness_npm2`
  per metre of rail; e.g. Johnson, Contact Mechanics, 1985, ch. 5.9): the load per metre is
  k' * max(penetration, 0) over the part of the rail above the floor. The penetration is linear
  along the straight rail, so the load is exactly that of two point loads at the Gauss points of
  the part in contact. Where the floor ends at the sill that part ends, so the support varies
  continuously as the rail moves over the edge.
- The sill acts on each rail at the point of the rail nearest to the sill's axis: the straight
  segment (segment-to-line distance, its aft end square) or, ahead of its forward end, its skid
  tip (an arc of radius `vehicle.rail_tip_radius_m`), with penetration R - distance and the
  stiffness of the sill roller and its structure (`sill_stiffness_npm`). A rail clear of the
  cylinder feels nothing, however it lies: the force is exactly zero once distance >= R.
- The skin meets ceiling and walls at the body stations (point probes, `contact_stiffness_npm`).

Every normal force is a penalty k * pen - c * v_sep, never pulling, whose onset is smoothed over
the first `contact_smoothing_m` of penetration with C1 blends: clear of its surface, a contact
exerts exactly zero force. Friction is regularised Coulomb: the cradle rolls
along its axis (rolling coefficient, creep speed `rolling_slip_mps`) and resists side slip
(side coefficient, `friction_slip_mps`); the skin slides isotropically. Forces and moments are in
carrier axes, moments about the vehicle's CG.
"""
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .atmosphere import G0_MPS2
from .rotation import cross, dot, stack
from .smooth import compact_window, onset, ramp, safe_norm, smooth_max, smooth_min, smoothstep, step
from . import vehicle_body


class Rails(NamedTuple):
    aft: jnp.ndarray       # (2, 3) aft end of each rail's bottom line, carrier axes
    axis: jnp.ndarray      # (3,) rail direction (body x), carrier axes
    normal: jnp.ndarray    # (3,) rail normal (body z, into the vehicle), carrier axes
    length: jnp.ndarray    # () rail length (m)


class Support(NamedTuple):
    """One resultant contact per rail (floor, sill): where it acts and how hard it presses."""
    points: jnp.ndarray       # (n, 3) point of action, carrier axes
    normals: jnp.ndarray      # (n, 3) unit normal, along the force on the vehicle
    penetration: jnp.ndarray  # (n,) deepest overlap (m), positive = touching
    stiff_term: jnp.ndarray   # (n,) elastic force if undamped (N)
    stiffness: jnp.ndarray    # (n,) its stiffness (N/m), for the no-pull blend
    damping: jnp.ndarray      # (n,) damping coefficient of the contact (N s/m)


def rails(pos, rot, vehicle):
    x_aft, x_fwd, half_w, z_rail = vehicle_body.rail_ends(vehicle)
    d, n = rot[:, 0], rot[:, 2]
    sides = jnp.array([1.0, -1.0])
    aft = pos[None, :] + (sides * half_w)[:, None] * rot[:, 1][None, :] + (z_rail * n + x_aft * d)[None, :]
    return Rails(aft, d, n, x_fwd - x_aft)


_GAUSS = 0.5773502691896258   # 1/sqrt(3): two Gauss points integrate a cubic exactly


def _contact_interval(f_mid, slope, half):
    """Part of u in [-half, half] where f = f_mid + slope u > 0: its centre and half-length.

    C1 in f_mid, slope and half (the rail may be fully, partly or not at all in contact)."""
    b = jnp.abs(slope)
    v0 = jnp.clip(-f_mid / jnp.maximum(b, 1e-12), -half, half)   # contact on v in [v0, half], v = sgn u
    sgn = jnp.where(slope >= 0.0, 1.0, -1.0)
    return sgn * 0.5 * (v0 + half), 0.5 * (half - v0)


def floor_support(r: Rails, hold):
    """Each rail on the floor plane: Winkler foundation over the part of the rail above the floor.

    The penetration is linear along the rail, so the foundation's force and moment over the
    part in contact are exactly those of two point loads at its Gauss points, each carrying
    half the contact length; damping is distributed the same way (the normal velocity is
    linear along the rail too). Shape: 2 points per rail, rails first."""
    s = hold.contact_smoothing_m
    x_end = hold.floor_length_m + hold.ramp_length_m
    dx = jnp.maximum(r.axis[0], 1e-3)           # the rail points forward while it can touch the floor
    ax, az, dz = r.aft[:, 0], r.aft[:, 2], r.axis[2]
    lo = smooth_max(-ax / dx, 0.0, s)           # rail station where the floor begins (sill, x = 0)
    hi = smooth_min((x_end - ax) / dx, r.length, s)
    half = ramp(0.5 * (hi - lo), s)             # empty once the rail has left the floor
    mid = 0.5 * (lo + hi)
    f_mid = -(az + mid * dz)                    # penetration below z = 0 at mid-interval
    c, hc = _contact_interval(f_mid, -dz, half)
    sig = mid[:, None] + c[:, None] + jnp.array([-_GAUSS, _GAUSS])[None, :] * hc[:, None]   # (2 rails, 2)
    pen = -(az[:, None] + sig * dz)
    pts = r.aft[:, None, :] + sig[..., None] * r.axis
    weight = hc[:, None] * jnp.ones(2)          # each Gauss point stands for half the contact length
    normals = jnp.broadcast_to(jnp.array([0.0, 0.0, 1.0]), pts.shape)
    k = hold.floor_stiffness_npm2 * weight
    return Support(pts.reshape(-1, 3), normals.reshape(-1, 3), pen.reshape(-1),
                   (k * jnp.maximum(pen, 0.0)).reshape(-1), k.reshape(-1),
                   (hold.floor_damping_nspm2 * weight).reshape(-1))


def sill_drop(vehicle, hold):
    """How far the sill roller's top sits below the floor plane: the floor support's static
    deflection under the vehicle's weight, so that the roller is level with the loaded
    conveyors and the cradle rolls onto it without a step (rigging [est])."""
    x_aft, x_fwd, _, _ = vehicle_body.rail_ends(vehicle)
    return vehicle.mass_kg * G0_MPS2 / (2.0 * (x_fwd - x_aft) * hold.floor_stiffness_npm2)


TIP_RISE_M = 0.02     # [est] height the skid tip rises over its length
# [est] travel over which the skid's end lets go of the sill, its support fading from full to
# none, centred on the tip's end: about 3 steps of travel at exit (9 m/s). Ended at once, the
# release took 0.25 ms and the metrics came as a staircase (docs/physics.md section 5).
TIP_FADE_M = 0.25
TIE_M = 1.0e-4     # [est] 50 float32 roundings of the tip's 20 m lengths


def tip_length(tip_radius):
    """Length of the skid tip, an arc of the given radius rising TIP_RISE_M."""
    return jnp.sqrt(2.0 * tip_radius * TIP_RISE_M)


def sill_support(r: Rails, hold, drop=0.0, tip_radius=None):
    """Each rail on the sill cylinder: nearest point of the rail to the sill's axis.

    The rail is its straight bottom segment and, beyond its forward end, a skid tip: an arc of
    radius `tip_radius` tangent to the bottom at the end, curving up into the vehicle (None: a
    square end). The sill meets whichever is deeper; at the end the two are tangent (equal
    penetration and normal), so the contact stays C1 as the tip rolls over the sill."""
    rad = hold.sill_radius_m
    b = r.axis[1]
    z_axis = -(rad + drop)
    w0 = r.aft - jnp.array([0.0, 0.0, 1.0]) * z_axis    # rail start relative to the axis point (0, 0, z_axis)
    d_w, y_w = dot(w0, r.axis), w0[:, 1]
    sigma = (b * y_w - d_w) / jnp.maximum(1.0 - b * b, 1e-6)
    sigma = jnp.clip(sigma, 0.0, r.length)              # nearest point of the segment (ends included)
    pts = r.aft + sigma[:, None] * r.axis[None, :]
    u = pts[:, 1]                                       # nearest point on the axis: (0, u, -R)
    vec = pts - stack([jnp.zeros_like(u), u, jnp.zeros_like(u) + z_axis], -1)
    dist = safe_norm(vec)
    normals = vec / dist[:, None]
    pen = rad - dist
    if tip_radius is not None:
        centre = r.aft + r.length * r.axis[None, :] + tip_radius * r.normal[None, :]
        vec_t = centre - stack([jnp.zeros_like(u), centre[:, 1], jnp.zeros_like(u) + z_axis], -1)
        dist_t = safe_norm(vec_t)
        n_t = vec_t / dist_t[:, None]
        tip_pts = centre - tip_radius * n_t
        # the tip rises TIP_RISE_M over its length and ends there (by then it has usually lifted
        # the rail clear of the sill): the circle beyond it is not part of the rail, so the tip's
        # support fades out over TIP_FADE_M of travel centred on its end
        ahead = dot(tip_pts - (r.aft + r.length * r.axis[None, :]), r.axis)
        fade = 1.0 - step(ahead - tip_length(tip_radius) - 0.5 * TIP_FADE_M, TIP_FADE_M)
        pen_t = rad + tip_radius - dist_t
        # the deeper of the two; within 0.1 mm of a tie (the tip's point within 6 cm of the end,
        # where they part as x^2/2R, below float32's rounding of pen_t) by where the tip's point
        # lies, so float32 takes float64's branch (docs/physics.md section 5)
        on_tip = jnp.where(jnp.abs(pen_t - pen) < TIE_M, ahead > 0.0, pen_t > pen)
        support = jnp.where(on_tip, fade, 1.0)
        pts = jnp.where(on_tip[:, None], tip_pts, pts)
        normals = jnp.where(on_tip[:, None], n_t, normals)
        u = pts[:, 1]
        pen = jnp.where(on_tip, pen_t, pen)
    else:
        support = 1.0
    across = compact_window(u, -0.5 * hold.width_m, 0.5 * hold.width_m, _side_width(hold)) * support
    s = hold.contact_smoothing_m
    k = hold.sill_stiffness_npm * across
    return Support(pts, normals, pen, k * onset(pen, s), k, hold.sill_damping_nspm * across)


def _side_width(hold):
    """Blend width where surfaces end (wall height, hold width, ceiling end): 10 x smoothing."""
    return 10.0 * hold.contact_smoothing_m


def penalty(penetration, stiff_term, stiffness, damping, separating_velocity, hold):
    """Normal force of a contact: elastic term minus damping, never pulling.

    Exactly zero while the surfaces are apart; the damping fades in over the first s of
    penetration (a damper that acted before contact would brake a corner sliding over the
    rounded sill by its approach speed); the no-pull limit is blended over the force of a
    0.1 s penetration (it takes half of that, 0.1 mm at the default s, off a pressing contact)."""
    s = hold.contact_smoothing_m
    touching = step(penetration - s, s)
    raw = stiff_term - damping * separating_velocity * touching
    return touching * onset(raw, 0.1 * stiffness * s + 1.0)


def rolling_friction(v_t, fn, axis, hold):
    """Cradle on floor or sill roller: regularised rolling resistance along the rail, side slip across.

    With v_a the slip along the rail and v_c across it, v = |v_t|:
    F = -N (mu_r v_a / sqrt(v^2 + c_r^2) along + mu_s v_c / sqrt(v^2 + c_s^2) across).
    At speed the side force grows with the slip angle v_c / v, as a rolling wheel's does; the
    rolling resistance is Coulomb's within 0.5 % once v exceeds 10 creep speeds c_r."""
    v_a = dot(v_t, axis)
    along = v_a[:, None] * axis[None, :]
    across = v_t - along
    v2 = dot(v_t, v_t)
    f_a = hold.friction_coefficient * v_a / jnp.sqrt(v2 + hold.rolling_slip_mps ** 2)
    f_c = hold.side_friction_coefficient / jnp.sqrt(v2 + hold.friction_slip_mps ** 2)
    return -fn[:, None] * (f_a[:, None] * axis[None, :] + f_c[:, None] * across)


def sliding_friction(v_t, fn, hold):
    """Skin on ceiling or wall: isotropic regularised Coulomb friction."""
    speed = jnp.sqrt(dot(v_t, v_t) + hold.friction_slip_mps ** 2)
    return -fn[:, None] * hold.side_friction_coefficient * v_t / speed[:, None]


def _point_velocity(pts, pos, vel, omega_c):
    return vel + cross(omega_c, pts - pos)


def _normal_and_slip(points, normals, pos, vel, omega_c):
    v_pt = _point_velocity(points, pos, vel, omega_c)
    vn = dot(v_pt, normals)
    return vn, v_pt - vn[:, None] * normals


def cradle_forces(pos, rot, vel, omega_c, vehicle, hold):
    """Forces (n, 3) and their points of action from floor and sill on both rails."""
    r = rails(pos, rot, vehicle)
    parts = [floor_support(r, hold), sill_support(r, hold, sill_drop(vehicle, hold), vehicle.rail_tip_radius_m)]
    sup = Support(*(jnp.concatenate(f, axis=0) for f in zip(*parts)))
    vn, v_t = _normal_and_slip(sup.points, sup.normals, pos, vel, omega_c)
    fn = penalty(sup.penetration, sup.stiff_term, sup.stiffness, sup.damping, vn, hold)
    forces = fn[:, None] * sup.normals + rolling_friction(v_t, fn, r.axis, hold)
    return forces, sup.points


def _skin_extreme(pos, rot, vehicle, normals):
    """Skin point furthest along each normal at each body station, shape (planes, stations, 3)."""
    x, _, r = vehicle_body.stations(vehicle)
    axis = rot[:, 0]
    centres = pos + x[:, None] * axis[None, :]
    perp = normals - dot(normals, axis)[:, None] * axis[None, :]
    perp = perp / jnp.sqrt(jnp.sum(perp * perp, axis=-1, keepdims=True) + 1e-9)
    return centres[None, :, :] + r[None, :, None] * perp[:, None, :]


_SKIN_NORMALS = ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (0.0, -1.0, 0.0))   # ceiling, left, right wall


def skin_forces(pos, rot, vel, omega_c, vehicle, hold):
    """Skin against the ceiling and both walls, each a bounded plane: forces (n, 3) and points."""
    outward = jnp.array(_SKIN_NORMALS)
    offsets = jnp.stack([hold.ceiling_height_m, 0.5 * hold.width_m, 0.5 * hold.width_m])
    pts = _skin_extreme(pos, rot, vehicle, outward)            # (3, n, 3)
    ws = _side_width(hold)
    x_end = hold.floor_length_m + hold.ramp_length_m
    x, z = pts[..., 0], pts[..., 2]
    under_ceiling = compact_window(x[0], hold.ceiling_aft_x_m, x_end, ws)
    beside_walls = compact_window(x[1:], 0.0, x_end, ws) * compact_window(z[1:], 0.0, hold.ceiling_height_m, ws)
    gate = jnp.concatenate([under_ceiling[None], beside_walls], axis=0).reshape(-1)
    pen = (jnp.sum(pts * outward[:, None, :], axis=-1) - offsets[:, None]).reshape(-1)
    normals = jnp.broadcast_to(-outward[:, None, :], pts.shape).reshape(-1, 3)
    pts = pts.reshape(-1, 3)
    s = hold.contact_smoothing_m
    vn, v_t = _normal_and_slip(pts, normals, pos, vel, omega_c)
    k = hold.contact_stiffness_npm
    fn = gate * penalty(pen, k * onset(pen, s), k, hold.contact_damping_nspm, vn, hold)
    return fn[:, None] * normals + sliding_friction(v_t, fn, hold), pts


def _resultant(forces, points, pos):
    return jnp.sum(forces, axis=0), jnp.sum(cross(points - pos, forces), axis=0)


def cradle_contact(pos, rot, vel, omega_c, vehicle, hold):
    """Force and moment (about the CG) of floor and sill on the cradle's rails."""
    f, p = cradle_forces(pos, rot, vel, omega_c, vehicle, hold)
    return _resultant(f, p, pos)


def skin_contact(pos, rot, vel, omega_c, vehicle, hold):
    """Force and moment (about the CG) of ceiling and walls on the skin."""
    f, p = skin_forces(pos, rot, vel, omega_c, vehicle, hold)
    return _resultant(f, p, pos)


def hold_contact(pos, rot, vel, omega_c, vehicle, hold, gate=None):
    """Total contact force and moment (about the CG) of floor, sill, ceiling and walls.

    gate: a `Gate` (from `contact_gate`) whose False parts are skipped (`lax.cond`): they are
    exactly zero there, so the sum is the same; None evaluates both parts."""
    args = (pos, rot, vel, omega_c, vehicle, hold)
    if gate is None:
        parts = [cradle_contact(*args), skin_contact(*args)]
    else:
        parts = [_skippable(gate.cradle, cradle_contact, args), _skippable(gate.skin, skin_contact, args)]
    (f1, m1), (f2, m2) = parts
    return f1 + f2, m1 + m2


def _skippable(pred, fn, args):
    """fn(*args) where pred holds, else zero force and moment: a Python bool decides when the
    program is traced, an array at run time (`lax.cond`)."""
    if pred is True or pred is False:
        return fn(*args) if pred else (jnp.zeros_like(args[0]), jnp.zeros_like(args[0]))
    return _cond_packed(pred, fn, args)


def _cond_packed(pred, fn, args):
    """fn(*args) where pred holds, else zero force and moment, as a `lax.cond`.

    The arguments (arrays and the scenario's scalars, some forty leaves) travel as one packed
    vector: XLA's CPU conditional with more than about twenty operands cost 5 us a call here
    (jax 0.10), more than the contact itself; with one it costs nothing measurable."""
    leaves, tree = jax.tree_util.tree_flatten(args)
    leaves = [jnp.asarray(x) for x in leaves]
    dtype = jnp.result_type(*leaves)
    packed = jnp.concatenate([jnp.ravel(x).astype(dtype) for x in leaves])

    def run(v):
        out, at = [], 0
        for x in leaves:
            out.append(v[at:at + x.size].reshape(x.shape).astype(x.dtype))
            at += x.size
        return fn(*jax.tree_util.tree_unflatten(tree, out))
    zero = lambda v: (jnp.zeros(3, dtype), jnp.zeros(3, dtype))
    return jax.lax.cond(pred, run, zero, packed)


# ------------------------------------------------------------------ which contacts can act

class Gate(NamedTuple):
    """Which contact groups may exert a force during the coming step (() bool each)."""
    cradle: jnp.ndarray   # floor and sill on the rails
    skin: jnp.ndarray     # ceiling and walls on the skin


GATE_MARGIN_M = 0.05   # slack beyond the bound on the step's travel (m); any positive value is safe


def reach(vehicle):
    """Bound on the distance from the CG to any point that can touch the hold: body ends,
    skin, rails and their skid tips, up to where the tip's support has faded out, half of
    TIP_FADE_M past its end (a point of the tip's circle a along the rail has risen a^2 / 2r)."""
    x_aft, x_fwd, half_w, z_rail = vehicle_body.rail_ends(vehicle)
    along = jnp.maximum(-vehicle_body.nozzle_x(vehicle), vehicle_body.nose_x(vehicle))
    across = jnp.maximum(vehicle_body.radius(vehicle), jnp.sqrt(half_w ** 2 + z_rail ** 2))
    a = tip_length(vehicle.rail_tip_radius_m) + 0.5 * TIP_FADE_M
    return along + across + a + a * a / (2.0 * vehicle.rail_tip_radius_m)


def contact_gate(pos, rot, vel, omega_c, vehicle, hold, dt=0.0):
    """Conservative test of which contact groups can be non-zero anywhere within `dt` of this
    state (the states of an RK4 step's stages included).

    Every contact force here is exactly zero while its penetration is <= 0 (see `penalty`) or
    while its point lies beyond its surface's blend band; each test below bounds the deepest
    penetration the group can reach, from a few points, by how far any point of the body can
    travel in the step: 1.5 dt (|v| + |omega| r) with r = `reach`, plus GATE_MARGIN_M and the
    blend widths. A False part may be skipped without changing the result. Tested against the
    full contact at random states (tests/test_contact_gate.py)."""
    s, ws = hold.contact_smoothing_m, _side_width(hold)
    r_max = reach(vehicle)
    w_norm = safe_norm(omega_c)
    v_norm = safe_norm(vel)
    travel = 1.5 * dt * (v_norm + w_norm * r_max) + GATE_MARGIN_M + ws + s
    # skin: every skin point of station i lies within its radius of the station's centre
    x, _, rad = vehicle_body.stations(vehicle)
    c = pos + x[:, None] * rot[:, 0][None, :]
    near_x = lambda x0: c[:, 0] + rad + travel > x0
    ceiling = near_x(hold.ceiling_aft_x_m - ws) & (c[:, 2] + rad + travel > hold.ceiling_height_m)
    walls = near_x(-ws) & (jnp.abs(c[:, 1]) + rad + travel > 0.5 * hold.width_m)
    skin = jnp.any(ceiling | walls)
    # floor: the loads act on the rails' straight bottoms, between their ends
    r = rails(pos, rot, vehicle)
    ends = jnp.concatenate([r.aft, r.aft + r.length * r.axis[None, :]], axis=0)
    floor = (jnp.max(ends[:, 0]) + travel > 0.0) & (jnp.min(ends[:, 2]) - travel < 0.0)
    # sill: its own penetration now; the skid tip's circle centre sits tip_radius further out
    tip_r = vehicle.rail_tip_radius_m
    pen = sill_support(r, hold, sill_drop(vehicle, hold), tip_r).penetration
    travel_tip = 1.5 * dt * (v_norm + w_norm * (r_max + tip_r)) + GATE_MARGIN_M + ws + s
    sill = jnp.max(pen) + travel_tip > 0.0
    return Gate(floor | sill, skin)


# [est, measured] how far ahead of the rail's straight end the sub-stepped phase begins: over
# its last metre the floor lets go of the rail as the vehicle tips about the sill. The ripple of
# max pitch over the design box (rms about a line over 0.048 deg of carrier pitch, median of 24
# points, `benchmarks.gradient_map`'s map) was 7.7e-5 deg with no lead, 2.0e-5 with 0.5 m,
# 1.3e-5 with 1 m and 1.3e-5 with 2 m.
SUBSTEP_LEAD_M = 1.0


def rail_end_on_sill(pos, rot, vel, omega_c, vehicle, hold, dt):
    """Whether a rail's end (the last of its straight bottom, its skid tip and the tip's fade)
    may press on the sill within the coming step: where the sill's support changes over a few
    millimetres of travel, the phase that `sim.integrate` resolves in sub-steps.

    A rail counts where its point nearest the sill lies within SUBSTEP_LEAD_M plus one step's
    travel (1.5 dt times that point's speed, plus two blend widths) of the straight bottom's
    forward end or beyond it, and its penetration is within one step's approach (1.5 dt times
    the normal speed, plus two blend widths) of the contact's onset. Not a bound on the force
    (`contact_gate` is that): a choice of where to refine the step."""
    r = rails(pos, rot, vehicle)
    sup = sill_support(r, hold, sill_drop(vehicle, hold), vehicle.rail_tip_radius_m)
    v_pt = vel[None, :] + cross(jnp.broadcast_to(omega_c, sup.points.shape), sup.points - pos[None, :])
    band = 2.0 * hold.contact_smoothing_m
    slide = 1.5 * dt * safe_norm(v_pt) + band + SUBSTEP_LEAD_M   # along the rail
    close = 1.5 * dt * jnp.abs(dot(v_pt, sup.normals)) + band     # towards the sill
    along = dot(sup.points - r.aft, jnp.broadcast_to(r.axis, sup.points.shape))
    return jnp.any((along > r.length - slide) & (sup.penetration + close > 0.0))


def sill_gap(pos, rot, vehicle, hold):
    """Smallest distance (m) from either rail to the sill's surface (negative = pressed in)."""
    sup = sill_support(rails(pos, rot, vehicle), hold, sill_drop(vehicle, hold), vehicle.rail_tip_radius_m)
    return -jnp.max(sup.penetration)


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
