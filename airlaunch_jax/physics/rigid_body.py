"""Newton-Euler equations of a rigid body with a diagonal inertia tensor in body axes.

m dv/dt = F (inertial carrier frame); I dw/dt + w x (I w) = M (body frame, Euler's
equations; e.g. Goldstein, Classical Mechanics, section 5.6).
"""
import jax.numpy as jnp

from .rotation import cross, unrotate


def newton_euler(mass, inertia_diag, force_c, moment_c, rotation, omega_b):
    """Linear acceleration (carrier axes) and angular acceleration (body axes)."""
    accel = force_c / mass
    moment_b = unrotate(rotation, moment_c)
    omega_dot = (moment_b - cross(omega_b, inertia_diag * omega_b)) / inertia_diag
    return accel, omega_dot


def kinetic_energy(mass, inertia_diag, velocity, omega_b):
    return 0.5 * mass * jnp.sum(velocity**2) + 0.5 * jnp.sum(inertia_diag * omega_b**2)


def angular_momentum(inertia_diag, rotation, omega_b):
    """Angular momentum about the CG in the parent frame."""
    return rotation @ (inertia_diag * omega_b)
