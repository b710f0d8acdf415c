"""How deep the vehicle is in the hold's surfaces, and how deep is too deep: the contact failed.

A penalty contact (`contact`) lets the bodies overlap by force / stiffness; that overlap is the
model of the structures' compliance, millimetres under the vehicle's weight at the defaults.
An overlap of the size of the contact's own geometry is no longer compliance: the vehicle
has passed through the surface (a time step the contact cannot resolve, a contact
outside its blend window, a stiffness too soft for the load), and what follows is not an
extraction. `depths` measures the overlap with every surface, geometrically and without the
smoothing of the forces; `limits` is how deep each may go before the run is flagged
(`Metrics.contact_held`).

The limit of each surface is half the overlap at which its contact's geometry stops
describing it, plus PASS_THROUGH_WIDTHS smoothing widths (so that it always lies beyond the
smoothed onset):
- floor: the cradle's height (deeper, the skin itself would be in the floor, a contact no
  part of the model describes);
- sill: the roller's radius (deeper, the rail is past the roller's axis, and the normal
  pushes it on through);
- ceiling and walls: the vehicle's radius (deeper, its axis is past the plane).
At the defaults that is 0.204 m (floor), 0.054 m (sill) and 0.554 m (ceiling, walls). A
limit scaled by the contacts' static deflections instead (5 widths plus 3 deflections under
the weight: 19.5 mm on the floor) flagged 79 of 431 fuzzed draws, nearly all on the floor at
a few centimetres, where an off-centre CG and a soft floor press a rail's end in by several
mean deflections: compliance as the user's stiffness sets it, not a failure. The half is an
estimate, this project's choice.
"""
import jax.numpy as jnp

from . import vehicle_body

PASS_THROUGH_FRACTION = 0.5  # [est] of the overlap where each contact's geometry ends
PASS_THROUGH_WIDTHS = 2.0    # [est] smoothing widths added, so the limit lies past the onset

SURFACES = ("floor", "sill", "ceiling", "walls")


def _rails(pos, rot, vehicle):
    x_aft, x_fwd, half_w, z_rail = vehicle_body.rail_ends(vehicle)
    sides = jnp.array([1.0, -1.0])
    aft = pos[None, :] + (sides * half_w)[:, None] * rot[:, 1][None, :] + (z_rail * rot[:, 2] + x_aft * rot[:, 0])[None, :]
    return aft, rot[:, 0], x_fwd - x_aft


def floor_depth(pos, rot, vehicle, hold):
    """Deepest point of either rail below the floor plane where the floor is (0 <= x <= floor
    + ramp length); the rail is straight, so the deepest point is an end of its part over the
    floor. Negative: clear of the floor (or off its end)."""
    aft, axis, length = _rails(pos, rot, vehicle)
    x_end = hold.floor_length_m + hold.ramp_length_m
    dx = jnp.where(jnp.abs(axis[0]) > 1e-9, axis[0], 1e-9)
    a = (0.0 - aft[:, 0]) / dx
    b = (x_end - aft[:, 0]) / dx
    lo = jnp.clip(jnp.minimum(a, b), 0.0, length)
    hi = jnp.clip(jnp.maximum(a, b), 0.0, length)
    depth = jnp.maximum(-(aft[:, 2] + lo * axis[2]), -(aft[:, 2] + hi * axis[2]))
    over = hi > lo
    return jnp.max(jnp.where(over, depth, -1.0))


def sill_depth(pos, rot, vehicle, hold):
    """Deepest point of either rail's straight bottom inside the sill cylinder (radius R about
    the line x = 0, z = -R - drop, across the hold's width): R - distance from its axis."""
    from .contact import sill_drop
    aft, axis, length = _rails(pos, rot, vehicle)
    rad = hold.sill_radius_m
    z_axis = -(rad + sill_drop(vehicle, hold))
    w0 = aft - jnp.array([0.0, 0.0, z_axis])
    # nearest point of each segment to the axis line (along y): minimise the x-z distance
    axz = jnp.array([axis[0], axis[2]])
    wxz = jnp.stack([w0[:, 0], w0[:, 2]], -1)
    sigma = jnp.clip(-(wxz @ axz) / jnp.maximum(axz @ axz, 1e-12), 0.0, length)
    pts = aft + sigma[:, None] * axis[None, :]
    dist = jnp.sqrt(pts[:, 0] ** 2 + (pts[:, 2] - z_axis) ** 2 + 1e-18)
    inside = jnp.abs(pts[:, 1]) <= 0.5 * hold.width_m
    return jnp.max(jnp.where(inside, rad - dist, -1.0))


def skin_depths(pos, rot, vehicle, hold):
    """Deepest skin point above the ceiling (where the ceiling is, ceiling_aft_x <= x <= floor
    + ramp length) and beyond either wall (where the walls are, 0 <= x <= floor + ramp length,
    0 <= z <= ceiling height), over the body stations: (ceiling, walls)."""
    x, _, r = vehicle_body.stations(vehicle)
    axis = rot[:, 0]
    centres = pos[None, :] + x[:, None] * axis[None, :]
    x_end = hold.floor_length_m + hold.ramp_length_m

    def extreme(normal):
        perp = normal - jnp.dot(normal, axis) * axis
        perp = perp / jnp.sqrt(jnp.sum(perp * perp) + 1e-18)
        return centres + r[:, None] * perp[None, :]

    top = extreme(jnp.array([0.0, 0.0, 1.0]))
    under = (top[:, 0] >= hold.ceiling_aft_x_m) & (top[:, 0] <= x_end)
    ceiling = jnp.max(jnp.where(under, top[:, 2] - hold.ceiling_height_m, -1.0))
    walls = []
    for sign in (1.0, -1.0):
        side = extreme(jnp.array([0.0, sign, 0.0]))
        beside = ((side[:, 0] >= 0.0) & (side[:, 0] <= x_end) & (side[:, 2] >= 0.0)
                  & (side[:, 2] <= hold.ceiling_height_m))
        walls.append(jnp.max(jnp.where(beside, sign * side[:, 1] - 0.5 * hold.width_m, -1.0)))
    return ceiling, jnp.maximum(walls[0], walls[1])


def depths(pos, rot, vehicle, hold):
    """Overlap (m) with the floor, the sill, the ceiling and the walls, in `SURFACES` order;
    negative or -1: clear of that surface."""
    ceiling, walls = skin_depths(pos, rot, vehicle, hold)
    return jnp.stack([floor_depth(pos, rot, vehicle, hold), sill_depth(pos, rot, vehicle, hold), ceiling, walls])


def limits(vehicle, hold):
    """How deep (m) each surface may be overlapped before the contact counts as failed, in
    `SURFACES` order (the module docstring says why)."""
    r = vehicle_body.radius(vehicle)
    geometric = jnp.stack([vehicle.cradle_height_m + 0.0 * r, hold.sill_radius_m + 0.0 * r, r, r])
    return PASS_THROUGH_FRACTION * geometric + PASS_THROUGH_WIDTHS * hold.contact_smoothing_m


def worst_ratio(pos, rot, vehicle, hold):
    """The largest overlap over its limit across the surfaces: above 1, the contact failed."""
    return jnp.max(depths(pos, rot, vehicle, hold) / limits(vehicle, hold))
