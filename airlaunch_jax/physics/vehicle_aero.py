"""Vehicle air loads at any angle of attack: Jorgensen's slender-body model on strips.

Jorgensen (NASA TR R-474, 1977), after Allen and Perkins (NACA TR 1048):
  C_N = (S_b/S_ref) sin(2a) cos(a/2) + eta C_dn (A_p/S_ref) sin^2 a,
  C_A = C_A0 cos a |cos a|.
The potential term is the slender-body normal force per unit length, q sin(2a) cos(a/2)
dS/dx; the viscous term is the crossflow drag of each section, eta C_dn q_c D dx. Summing
both over strips along the body, each strip seeing its own local air velocity (carrier
wake, body rotation), gives Jorgensen's C_N and C_m in uniform flow (the potential normal force exactly, the
moment and the crossflow term to strip resolution, since the sum of (x_m - x) dS/dx tends
to V_b - S_b (l - x_m)) and extends them to a non-uniform wake.
Forces are then the paper's Eq. (1): F = q S C with q = rho V^2 / 2.

Per strip, with w the strip's velocity relative to the air in body axes, w_a its axial
and w_c its crossflow part (|w_c| = |w| sin a, w_a = |w| cos a):
  potential: dF = -rho w_a cos(a/2) dS w_c,
  viscous:   dF = -(rho/2) eta C_dn(M_c) D dx |w_c| w_c,
  axial (at the CG): F_x = -(rho/2) C_A0 S_ref w_a |w_a|.
"""
import jax.numpy as jnp
import numpy as np

from .rotation import cross, rotate, stack, unrotate
from .smooth import safe_norm
from . import vehicle_body, wake

# Jorgensen (NASA TR R-474), crossflow drag proportionality factor eta vs fineness ratio.
ETA_FINENESS = (5.0, 7.0, 10.0, 15.0, 20.0)
ETA_VALUE = (0.62, 0.65, 0.68, 0.72, 0.75)
# Jorgensen (NASA TR R-474), crossflow drag coefficient vs crossflow Mach number;
# 1.2 is the subcritical value, held to M_c = 0.2 [est: plateau below the first tabled point].
CDN_MACH = (0.0, 0.2, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
CDN_VALUE = (1.2, 1.2, 1.29, 1.34, 1.41, 1.51, 1.66, 1.85, 2.00)


def _hinge_table(x_knots, y_knots):
    """A table as y0 + sum of slope changes times relu(x - x_k): the same piecewise-linear
    interpolation as jnp.interp inside the table, held constant outside, in a handful of
    vector operations (no search)."""
    x_knots = np.asarray(x_knots, dtype=float)
    slopes = np.diff(np.asarray(y_knots, dtype=float)) / np.diff(x_knots)
    changes = np.diff(np.concatenate([[0.0], slopes, [0.0]]))

    def f(x):
        x = jnp.asarray(x)[..., None]
        return y_knots[0] + jnp.sum(changes * jnp.maximum(x - x_knots, 0.0), axis=-1)
    return f


_eta_table = _hinge_table(ETA_FINENESS, ETA_VALUE)
_cdn_table = _hinge_table(CDN_MACH, CDN_VALUE)


def crossflow_factor(vehicle, aero):
    table = _eta_table(vehicle.length_m / vehicle.diameter_m)
    return jnp.where(aero.crossflow_factor < 0.0, table, aero.crossflow_factor)


def crossflow_drag_coefficient(crossflow_mach):
    return _cdn_table(crossflow_mach)


def strip_geometry(vehicle):
    """Strip centres (body x), planform widths and cross-section area changes dS."""
    x, dx, _ = vehicle_body.stations(vehicle)
    r_aft = vehicle_body.local_radius(vehicle, x - 0.5 * dx)
    r_fwd = vehicle_body.local_radius(vehicle, x + 0.5 * dx)
    width = r_aft + r_fwd                     # mean diameter of the strip
    d_area = jnp.pi * (r_aft**2 - r_fwd**2)   # area gained going aft from the nose
    # appendages: the cradle's and the aft flare's crossflow width, each over its span, in
    # proportion to the share of the strip it covers (viscous crossflow only; physics page, section 7)
    x0 = vehicle_body.nozzle_x(vehicle)
    width = (width + vehicle.cradle_crossflow_width_m * _cover(x, dx, x0 + vehicle.cradle_aft_m, x0 + vehicle.cradle_fwd_m)
             + vehicle.aft_flare_width_m * _cover(x, dx, x0, x0 + vehicle.aft_flare_length_m))
    return x, dx, width, d_area


def _cover(x, dx, lo, hi):
    """The share of each strip [x - dx/2, x + dx/2] that lies inside [lo, hi]."""
    return jnp.clip((jnp.minimum(x + 0.5 * dx, hi) - jnp.maximum(x - 0.5 * dx, lo)) / dx, 0.0, 1.0)


def strip_loads_body(w_body, rho, speed_of_sound, width, dx, d_area, eta, c_a0, s_ref):
    """Body-axis forces on each strip from its relative air velocity w_body, shape (n, 3)."""
    w_a = w_body[:, 0]
    zero = jnp.zeros_like(w_a)
    w_c = stack([zero, w_body[:, 1], w_body[:, 2]], -1)
    w_c_mag = safe_norm(w_c, eps=1e-6)
    w_mag = safe_norm(w_body, eps=1e-6)
    cos_half = jnp.sqrt(jnp.clip(0.5 * (1.0 + w_a / w_mag), 1e-9, 1.0))
    c_dn = crossflow_drag_coefficient(w_c_mag / speed_of_sound)
    potential = -(rho * w_a * cos_half * d_area)[:, None] * w_c
    viscous = -(0.5 * rho * eta * c_dn * width * dx * w_c_mag)[:, None] * w_c
    axial_total = -0.5 * rho * c_a0 * s_ref * jnp.mean(w_a * jnp.abs(w_a))
    axial = stack([zero + axial_total / w_body.shape[0], zero, zero], -1)
    return potential + viscous + axial


def air_loads(pos, rot, vel, omega_c, air, scenario, gust_c=None):
    """Force and moment about the CG (carrier axes) of the air on the vehicle.

    The narrow interface a wake surrogate must keep: the pose and rates relative to the
    carrier and the air data (`atmosphere.AirData` at the vehicle) in; force and moment out.
    """
    vehicle, aero = scenario.vehicle, scenario.aero
    x, dx, width, d_area = strip_geometry(vehicle)
    arms = x[:, None] * rot[:, 0][None, :]
    pts = pos + arms
    v_pts = vel + cross(omega_c, arms)
    u_air = wake.air_velocity(pts, scenario.carrier, scenario.hold, aero, gust_c)
    w_body = unrotate(rot, v_pts - u_air)
    s_ref = jnp.pi * vehicle_body.radius(vehicle) ** 2
    f_body = strip_loads_body(w_body, air.density_kgpm3, air.speed_of_sound_mps, width, dx, d_area,
                              crossflow_factor(vehicle, aero), aero.axial_coefficient, s_ref)
    f_c = rotate(rot, f_body)
    # axial parts lie along the axis through the CG and add no moment
    return jnp.sum(f_c, axis=0), jnp.sum(cross(arms, f_c), axis=0)
