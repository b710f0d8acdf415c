"""The carrier frame: gravity and free stream seen from the hold, and the world (horizon) frame.

The carrier flies level at constant speed and pitch (paper section 3), so a frame fixed to
it is inertial. Its origin is the sill (aft edge of the ramp), x forward along the floor,
y to the left, z up normal to the floor. Integrating relative to it keeps positions to tens
or hundreds of metres, where float32 keeps millimetres.
"""
import jax.numpy as jnp

from .atmosphere import G0_MPS2
from .rotation import rotate, unrotate


def carrier_to_world(carrier):
    """Rotation matrix taking carrier-frame components to the world frame (x fwd horizontal, z up)."""
    th = jnp.deg2rad(carrier.pitch_deg)
    c, s = jnp.cos(th), jnp.sin(th)
    zero, one = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.array([[c, zero, -s], [zero, one, zero], [s, zero, c]])


def gravity(carrier):
    """Gravity acceleration in carrier axes: -g along the world vertical."""
    return unrotate(carrier_to_world(carrier), jnp.array([0.0, 0.0, -G0_MPS2]))


def free_stream(carrier):
    """Air velocity relative to the carrier in carrier axes: -V along the world horizontal."""
    return unrotate(carrier_to_world(carrier), jnp.stack([-carrier.speed_mps, 0.0 * carrier.speed_mps,
                                                         0.0 * carrier.speed_mps]))


def altitude(position_c, carrier):
    """Geopotential altitude of a carrier-frame point; the sill flies at the carrier altitude."""
    return carrier.altitude_m + rotate(carrier_to_world(carrier), position_c)[..., 2]
