"""Guide parachute: canopy size, inflation, added masses and the Kirchhoff equations.

The canopy is an axisymmetric body whose frame has its origin at the aerodynamic centre
(the paper's hypotheses (1) and (2)); body x points from the canopy toward the riser.
Its motion relative to the air follows the Kirchhoff equations, the paper's Eq. (2):
  d/dt(dT/dV) + w x dT/dV = F,  d/dt(dT/dw) + V x dT/dV + w x dT/dw = M,
with the kinetic energy of canopy plus entrained air
  T = V . diag(m + a11, m + a22, m + a33) V / 2 + w . diag(Ix, Iy + a55, Iz + a66) w / 2,
a22 = a33 and a55 = a66. Written out in body axes these give the paper's scalar Eq. (3);
the term V x dT/dV (the Munk moment, (a33 - a11) V_x V_z and its twin) is kept here. Eq. (3)
as printed has (Iz - Ix - a66) in its M_y row where Euler's equations give
-(Iz + a66 - Ix); we follow Eq. (2).
The air is uniform (the paper neglects the carrier wake at the parachute), so a frame
moving with it is inertial and V is the canopy's velocity relative to the air. With
`chute.in_wake` the wake enters the air loads only, as a gust does (`sim.dynamics.canopy_air`).
"""
import jax.numpy as jnp

from .rotation import cross
from .smooth import safe_norm


def nominal_diameter(chute):
    """D0 from the drag area: CA = Cd pi D0^2 / 4 (Knacke)."""
    return jnp.sqrt(4.0 * chute.drag_area_m2 / (jnp.pi * chute.drag_coefficient))


def fill_time(chute, speed_mps):
    """Knacke's filling time t_f = n D0 / V."""
    return chute.fill_constant * nominal_diameter(chute) / speed_mps


def drag_area(chute, t_s, speed_mps):
    """Drag area during filling, CA (t / t_f)^j, full from t_f on (Knacke)."""
    s = jnp.clip(t_s / fill_time(chute, speed_mps), 1e-6, 1.0)
    return chute.drag_area_m2 * s**chute.fill_exponent


def line_length(chute):
    """Suspension lines: confluence point ahead of the canopy's aerodynamic centre."""
    return chute.line_length_ratio * nominal_diameter(chute)


def added_masses(chute, rho):
    """(a11, a22 = a33) and (a55 = a66) of the canopy [est].

    Hemisphere of radius R = D0/2, volume 2/3 pi R^3: a11 = k rho volume with k the
    scenario's coefficient [est]; a cup moving sideways entrains less air than
    one moving along its axis, so a22 = a33 = a11 / 2 [est]; a55 = a66 = a11 (R/2)^2 [est].
    """
    r = 0.5 * nominal_diameter(chute)
    a = chute.added_mass_coefficient * rho * (2.0 / 3.0) * jnp.pi * r**3
    return jnp.stack([a, 0.5 * a, 0.5 * a]), jnp.stack([0.0 * a, 0.25 * a * r * r, 0.25 * a * r * r])


def inertia_diag(chute):
    """Canopy and lines about the aerodynamic centre [est].

    70 % of the mass as a ring of radius R at the origin, 30 % spread along the lines.
    """
    r, ls, m = 0.5 * nominal_diameter(chute), line_length(chute), chute.mass_kg
    i_axial = 0.7 * m * r * r
    i_trans = 0.35 * m * r * r + 0.3 * m * ls * ls / 3.0
    return jnp.stack([i_axial, i_trans, i_trans])


def aero_loads(chute, v_air_body, omega_b, rho, t_s, speed_mps):
    """Drag at the aerodynamic centre and a rotational damping moment [est] (about all
    three axes, roll included), body axes."""
    ca = drag_area(chute, t_s, speed_mps)
    speed = safe_norm(v_air_body, eps=1e-6)
    force = -0.5 * rho * ca * speed * v_air_body
    d0 = nominal_diameter(chute)
    moment = -0.5 * rho * speed * ca * d0 * d0 * chute.rotational_damping * omega_b
    return force, moment


def kirchhoff_rates(chute, v_air_body, omega_b, force_b, moment_b, rho):
    """dV/dt and dw/dt from Eq. (2) with diagonal added-mass and inertia tensors."""
    a_lin, a_rot = added_masses(chute, rho)
    m_lin = chute.mass_kg + a_lin
    i_rot = inertia_diag(chute) + a_rot
    p = m_lin * v_air_body           # dT/dV
    h = i_rot * omega_b              # dT/dw
    v_dot = (force_b - cross(omega_b, p)) / m_lin
    w_dot = (moment_b - cross(v_air_body, p) - cross(omega_b, h)) / i_rot
    return v_dot, w_dot


def kirchhoff_energy(chute, v_air_body, omega_b, rho):
    """Kinetic energy of the canopy and its entrained air, T of Eq. (2)."""
    a_lin, a_rot = added_masses(chute, rho)
    return 0.5 * (jnp.sum((chute.mass_kg + a_lin) * v_air_body**2)
                  + jnp.sum((inertia_diag(chute) + a_rot) * omega_b**2))


def simple_tension(chute, nozzle_air_velocity, rho, t_s, speed_mps):
    """Paper ref. [9]: tension q CA along minus the nozzle's velocity relative to the air."""
    ca = drag_area(chute, t_s, speed_mps)
    speed = safe_norm(nozzle_air_velocity, eps=1e-6)
    return -0.5 * rho * ca * speed * nozzle_air_velocity
