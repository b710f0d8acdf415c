"""Propellant slosh: one equivalent pendulum per tank, coupled to the vehicle's rigid body.

Equivalent mechanical model of the first lateral mode of a flat-bottomed upright circular
cylinder of radius R filled to depth h (Abramson, ed., The Dynamic Behavior of Liquids in
Moving Containers, NASA SP-106, 1966, ch. 6; Dodge, The New "Dynamic Behavior of Liquids in
Moving Containers", Southwest Research Institute, 2000, ch. 3), with xi = 1.841 the first
root of J1':

  omega^2 = (a xi / R) tanh(xi h / R),   m_1 / m_liquid = 2 tanh(xi h / R) / (xi (xi^2 - 1) h / R),
  pendulum length l_1 = R / (xi tanh(xi h / R))  (so omega^2 = a / l_1).

The damping of a smooth-walled tank, as a logarithmic decrement (Stephens, Leonard and Perry,
NASA TN D-1367, 1962; SP-106 ch. 4):
  delta = 4.98 nu^(1/2) R^(-3/4) g^(-1/4) [1 + (0.318 / sinh(1.84 h / R)) (1 + (1 - h / R) / cosh(1.84 h / R))],
zeta = delta / (2 pi), to which `baffle_damping_ratio` adds what baffles give.

Here the pendulum is a spherical one: its bob (the slosh mass m_1) hangs from a hinge on the
tank's axis at the tank's centre and swings in whatever specific force the tank feels, so its
frequency follows that force, sqrt(a / l_1) with a = |g - a_hinge|. On the floor that is close
to g. After exit, in near free fall, only the air loads and the parachute's pull are felt
(a about 0.1 g here), and the pendulum slows accordingly. The model stays one of inertia and
gravity as long as the Bond number rho a R^2 / sigma is large (Dodge 2000, ch. 11: low-gravity
slosh, where surface tension takes over below Bo ~ 10-100); for liquid oxygen in a 1 m tank at
0.1 g it is about 1e5. The rod is a stiff spring (`rod_frequency_radps`, with its own damping),
a regularisation of the constraint that the tests halve and double.

The rest of the liquid (m_0 = m_liquid - m_1) moves with the tank: it stays in the vehicle's
rigid body. The rigid part, the vehicle less the slosh masses, then has its centre of gravity
d_r = -sum(m_1 x_i) / m_r along the axis from the vehicle's (x_i the hinges), and the inertia
I_r = I - sum m_1 x_i^2 - m_r d_r^2 about its transverse axes (the roll inertia unchanged):
with every bob at its hinge the whole is the vehicle as given. `lock_frequency_radps` > 0 holds
each bob to its hinge with a spring of that frequency (a frozen liquid, for checks).
"""
import jax.numpy as jnp

from .atmosphere import G0_MPS2
from .smooth import safe_norm

XI = 1.841     # first root of J1'


def radius(slosh):
    return 0.5 * slosh.tank_diameter_m


def depth(slosh):
    return slosh.fill_fraction * slosh.tank_length_m


def liquid_mass(slosh):
    """Liquid in one tank (kg)."""
    return slosh.liquid_density_kgpm3 * jnp.pi * radius(slosh) ** 2 * depth(slosh)


def slosh_mass(slosh):
    r, h = radius(slosh), depth(slosh)
    return liquid_mass(slosh) * 2.0 * jnp.tanh(XI * h / r) / (XI * (XI * XI - 1.0) * h / r)


def pendulum_length(slosh):
    r, h = radius(slosh), depth(slosh)
    return r / (XI * jnp.tanh(XI * h / r))


def frequency(slosh, accel=G0_MPS2):
    """The first mode's angular frequency (rad/s) under an axial acceleration `accel`."""
    r, h = radius(slosh), depth(slosh)
    return jnp.sqrt(accel * XI / r * jnp.tanh(XI * h / r))


def damping_ratio(slosh):
    r, h = radius(slosh), depth(slosh)
    hr = h / r
    delta = 4.98 * jnp.sqrt(slosh.liquid_viscosity_m2ps) * r ** -0.75 * G0_MPS2 ** -0.25 * (
        1.0 + 0.318 / jnp.sinh(1.84 * hr) * (1.0 + (1.0 - hr) / jnp.cosh(1.84 * hr)))
    return delta / (2.0 * jnp.pi) + slosh.baffle_damping_ratio


def hinges_x(slosh, vehicle):
    """Body x of each tank's hinge (the tank's centre on the axis), from the vehicle's CG."""
    from .vehicle_body import nozzle_x
    k = jnp.arange(slosh.tanks, dtype=jnp.result_type(float))
    frac = slosh.first_tank_from_nozzle_fraction + k * slosh.tank_spacing_fraction
    return nozzle_x(vehicle) + frac * vehicle.length_m


def rigid_part(slosh, vehicle, inertia_diag):
    """(mass, CG offset along body x, inertia diagonal about its own CG) of the vehicle less
    its slosh masses."""
    m1, x = slosh_mass(slosh), hinges_x(slosh, vehicle)
    m_r = vehicle.mass_kg - slosh.tanks * m1
    d_r = -m1 * jnp.sum(x) / m_r
    transverse = m1 * jnp.sum(x * x) + m_r * d_r * d_r
    return m_r, d_r, inertia_diag - jnp.stack([0.0 * transverse, transverse, transverse])


def hinge_points(slosh, vehicle, position, rot, velocity, omega_c):
    """Carrier-frame positions and velocities of the hinges, (tanks, 3) each."""
    x = hinges_x(slosh, vehicle)
    arms = x[:, None] * rot[:, 0][None, :]
    return position[None, :] + arms, velocity[None, :] + jnp.cross(omega_c[None, :], arms)


def bob_forces(slosh, bobs, p_h, v_h):
    """Forces on the bobs from their rods, the slosh damping and the lock (carrier axes, (tanks, 3));
    the vehicle takes minus each at its hinge. `bobs`: (tanks, 6) positions and velocities."""
    m1, l1 = slosh_mass(slosh), pendulum_length(slosh)
    d = bobs[:, :3] - p_h
    v = bobs[:, 3:] - v_h
    length = safe_norm(d, eps=1e-9)
    u = d / length[:, None]
    radial_rate = jnp.sum(v * u, axis=-1)
    w_r = slosh.rod_frequency_radps
    rod = -(m1 * w_r ** 2 * (length - l1) + 2.0 * slosh.rod_damping_ratio * m1 * w_r * radial_rate)[:, None] * u
    tangential = v - radial_rate[:, None] * u
    damp = -2.0 * damping_ratio(slosh) * m1 * jnp.sqrt(G0_MPS2 / l1) * tangential
    w_l = slosh.lock_frequency_radps
    lock = -m1 * w_l ** 2 * d - 2.0 * m1 * w_l * v
    return rod + damp + lock


def initial_bobs(slosh, vehicle, position, rot, gravity_c):
    """Each bob at rest below its hinge, along gravity, where its rod, its weight and the lock
    balance: l = (w_rod^2 l_1 + g) / (w_rod^2 + w_lock^2) (the rod's static stretch with no lock)."""
    p_h, _ = hinge_points(slosh, vehicle, position, rot, 0.0 * position, 0.0 * position)
    g_norm = safe_norm(gravity_c, eps=1e-12)
    w_r2, w_l2 = slosh.rod_frequency_radps ** 2, slosh.lock_frequency_radps ** 2
    hang = (w_r2 * pendulum_length(slosh) + g_norm) / (w_r2 + w_l2)
    p = p_h + hang * (gravity_c / g_norm)[None, :]
    return jnp.concatenate([p, jnp.zeros_like(p)], axis=1)


def whole_cg_body(slosh, vehicle, position, rot, bobs):
    """The whole vehicle's CG (rigid part and bobs) in body axes, from the vehicle's reference CG."""
    m_r, d_r, _ = rigid_part(slosh, vehicle, jnp.ones(3))
    m1 = slosh_mass(slosh)
    rel = rot.T @ (jnp.sum(bobs[:, :3], axis=0) - slosh.tanks * position)
    return (m_r * jnp.stack([d_r, 0.0 * d_r, 0.0 * d_r]) + m1 * rel) / vehicle.mass_kg
