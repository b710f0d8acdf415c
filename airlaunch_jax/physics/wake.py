"""Smooth analytic carrier wake: the air velocity, relative to the carrier, at any point.

Two effects, both analytic and differentiable in position and parameters:
1. Shielding: inside the hold and just behind the sill the flow is strongly shielded
   (no published figures found: shielded [est]). The speed ratio is
   f = 1 - (1 - f_hold) S_x S_y S_z, where S_y, S_z are smooth windows of the hold's
   cross-section (shear layers of thickness `shield_edge_m`) and S_x = 1 inside the hold,
   decaying as exp(x / recovery length) aft of the sill.
2. Downwash of the wing's trailing vortex pair (Ahmad, Proctor et al., AIAA 2014):
   circulation G0 = W / (rho V b0), b0 = (pi/4) B; Burnham-Hallock swirl
   v = G r / (2 pi (r^2 + rc^2)) about each vortex; each vortex is semi-infinite, starting
   at the wing, so its induced velocity grows from half to the full 2-D value aft of it
   (Biot-Savart, factor (1 + cos b) / 2). The vortices lie along the carrier's x axis.
The wake acts on the vehicle, and on the canopy's drag where `chute.in_wake` is set; the paper
neglects it on the parachute.

Interface: carrier-frame points in, carrier-frame air velocities out; `aero.wake` chooses
the model (None: this analytic one; a FittedWake: `physics.wake_field`).
"""
import jax.numpy as jnp

from .atmosphere import G0_MPS2, density
from .rotation import stack
from .smooth import soft_relu, window
from . import frames, wake_field


def shield_factor(points, hold, aero):
    """Flow speed ratio (0-1) at carrier-frame points, shape (n,)."""
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    e = aero.shield_edge_m
    s_x = jnp.exp(-soft_relu(-x, e) / aero.shield_recovery_m)
    s_y = window(y, -0.5 * hold.width_m, 0.5 * hold.width_m, e)
    s_z = window(z, 0.0, hold.ceiling_height_m, e)
    return 1.0 - (1.0 - aero.hold_shield_factor) * s_x * s_y * s_z


def vortex_circulation(carrier):
    """Root circulation of the trailing vortex pair (m^2/s): G0 = W / (rho V b0)."""
    b0 = 0.25 * jnp.pi * carrier.wingspan_m
    rho = density(carrier.altitude_m)
    return carrier.mass_kg * G0_MPS2 / (rho * carrier.speed_mps * b0)


def vortex_downwash(points, carrier):
    """Velocity induced by the vortex pair at carrier-frame points, shape (n, 3)."""
    b0 = 0.25 * jnp.pi * carrier.wingspan_m
    gamma = vortex_circulation(carrier)
    rc2 = carrier.vortex_core_radius_m**2
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    u_y = jnp.zeros_like(y)
    u_z = jnp.zeros_like(z)
    for y_v, sense in ((0.5 * b0, 1.0), (-0.5 * b0, -1.0)):
        dy, dz = y - y_v, z - carrier.vortex_height_m
        r2 = dy * dy + dz * dz
        aft = carrier.wing_ahead_of_sill_m - x
        semi_infinite = 0.5 * (1.0 + aft / jnp.sqrt(aft * aft + r2 + rc2))
        k = sense * gamma / (2.0 * jnp.pi * (r2 + rc2)) * semi_infinite
        u_y = u_y - k * dz
        u_z = u_z + k * dy
    return stack([jnp.zeros_like(x), u_y, u_z], -1)


def air_velocity(points, carrier, hold, aero, gust_c=None):
    """Local air velocity relative to the carrier (carrier axes) at points, shape (n, 3).

    `gust_c`, the atmospheric gust in carrier axes (`physics.turbulence`), adds to the free
    stream before the hold's shielding, like the rest of the free stream. With a fitted wake
    (`aero.wake`, `physics.wake_field`) the fitted field replaces the shielding; the vortex
    pair's downwash, absent from a fuselage-only flow solution, is added as here."""
    if aero.wake is not None:
        extra = aero.wake_downwash * vortex_downwash(points, carrier)
        if gust_c is not None:
            extra = extra + gust_c[None, :]
        return wake_field.air_velocity(aero.wake, points, carrier, extra)
    u_inf = frames.free_stream(carrier)[None, :]
    if gust_c is not None:
        u_inf = u_inf + gust_c[None, :]
    u = u_inf + aero.wake_downwash * vortex_downwash(points, carrier)
    return shield_factor(points, hold, aero)[:, None] * u


def wake_velocity(scenario, points):
    """Air velocity relative to the carrier (carrier axes, m/s) at carrier-frame points of shape
    (n, 3), in calm air, for the scenario's wake, analytic or fitted."""
    from ..model.scenario import Aero
    aero = Aero() if scenario.aero is None else scenario.aero
    points = jnp.asarray(points)
    if points.ndim != 2 or points.shape[-1] != 3:
        raise ValueError(f"points has shape {points.shape}; expected (n, 3)")
    return air_velocity(points, scenario.carrier, scenario.hold, aero)
