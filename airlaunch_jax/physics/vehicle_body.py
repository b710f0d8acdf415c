"""Vehicle geometry and mass properties: a cylinder with a conical nose, on a cradle.

Body frame: origin at the centre of gravity, x toward the nose, z away from the cradle.
Mass properties: measured radii of gyration about the CG where given (I = m k^2), else a solid
cylinder about the CG, a first estimate (I_xx = m r^2 / 2, I_yy = I_zz = m (3 r^2 + L^2) / 12;
e.g. Meriam and Kraige, Engineering Mechanics: Dynamics, table D/4); the cradle's mass is lumped in.
"""
import jax.numpy as jnp


def radius(vehicle):
    return 0.5 * vehicle.diameter_m


def nozzle_x(vehicle):
    """Body x of the nozzle end (the aft end, where the riser is fastened)."""
    return -vehicle.cg_from_nozzle_fraction * vehicle.length_m


def nose_x(vehicle):
    return (1.0 - vehicle.cg_from_nozzle_fraction) * vehicle.length_m


def inertia_diag(vehicle):
    """Principal moments about the CG: m k^2 for a measured radius of gyration k (a Vehicle
    field > 0), else the solid cylinder's."""
    r, m, L = radius(vehicle), vehicle.mass_kg, vehicle.length_m
    i_axial = 0.5 * m * r * r
    i_trans = m * (3.0 * r * r + L * L) / 12.0
    k_roll, k_pitch = vehicle.roll_gyration_m, vehicle.pitch_gyration_m
    i_axial = jnp.where(k_roll > 0.0, m * k_roll * k_roll, i_axial)
    i_trans = jnp.where(k_pitch > 0.0, m * k_pitch * k_pitch, i_trans)
    return jnp.stack([i_axial, i_trans, i_trans])


def stations(vehicle):
    """Centres (body x), lengths and local radii of the body strips, nozzle to nose."""
    n = vehicle.body_stations
    dx = vehicle.length_m / n
    x = nozzle_x(vehicle) + (jnp.arange(n) + 0.5) * dx
    return x, dx, local_radius(vehicle, x)


def local_radius(vehicle, x_body):
    """Radius at body station x: constant, then a cone over the nose length."""
    taper = jnp.clip((nose_x(vehicle) - x_body) / vehicle.nose_length_m, 0.0, 1.0)
    return radius(vehicle) * taper


def rail_ends(vehicle):
    """Body x of the cradle's aft and forward ends, and the rails' y and z, for edge contact."""
    x_aft = nozzle_x(vehicle) + vehicle.cradle_aft_m
    x_fwd = nozzle_x(vehicle) + vehicle.cradle_fwd_m
    z = -(radius(vehicle) + vehicle.cradle_height_m)
    return x_aft, x_fwd, vehicle.cradle_half_width_m, z
