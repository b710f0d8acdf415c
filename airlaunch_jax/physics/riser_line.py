"""A riser with mass: a lumped-mass line of N elastic, tension-only segments with line drag.

The line from the nozzle to the canopy's confluence point is cut into N equal segments
(`chute.riser_segments`, static); its mass mu L (`chute.riser_line_density_kgpm` times the
length) sits on the N - 1 interior nodes, mu L / N each (the halves at the two ends go to the
vehicle and the canopy, whose masses are far larger). The classical lumped-mass cable model
(Walton and Polachek, Math. Comp. 14, 1960; Buckham, Driscoll and Nahon, 2003, for towed
lines). Each segment is the massless riser's law (`physics.riser`) at its own length:

  k_s = EA / l_s,   EA = F_rated / strain_rated,   l_s = L / N,

so the N springs in series are the massless riser's k = EA / L. Each segment is damped at a
fraction `riser_damping_ratio` of the critical value of its own axial mode,
c_s = 2 zeta sqrt(k_s mu l_s): every mode of the line then loses about the same fraction of its
energy a cycle, as a textile's hysteresis does (a loss nearly independent of frequency). A
viscous (Kelvin-Voigt) material would instead give c_s = N c, whose zig-zag mode decays at
4 N c / m_node, a rate that grows as N^2 and that an explicit step cannot follow (at N = 8,
steps of 50 us). The massless riser refers the ratio to the canopy's bounce on the whole
riser; here the bounce is damped by the canopy's drag and the segments' share, so the two
damp that mode differently.

Line drag: each segment's crossflow drag, -(rho/2) C_d d l_s |w_c| w_c, with w_c the part of
the segment's mean velocity relative to the air normal to it (Hoerner, Fluid-Dynamic Drag,
ch. 3 and 4: the crossflow principle for inclined cylinders; the tangential skin friction is
neglected), split equally between its two end nodes. The air is the free stream, or the
carrier's wake where `chute.in_wake` is set.

A tension wave runs along the line at c = sqrt(EA / mu) (the longitudinal wave equation of an
elastic string), and the stiffest interior mode (the zig-zag one) is 2 sqrt(k_s / m_node) =
2 N c / L with its damping 4 c_s / m_node, which the step must resolve (`model.validation`).

N = 1 has no interior node: it is the massless riser itself.
"""
import jax.numpy as jnp

from .riser import line_tension
from .smooth import safe_norm


def axial_stiffness(chute):
    """EA (N): rated load over its strain."""
    return chute.riser_rated_load_n / chute.riser_rated_strain


def segment_length(chute):
    return chute.riser_length_m / chute.riser_segments


def node_mass(chute):
    return chute.riser_line_density_kgpm * segment_length(chute)


def segment_stiffness(chute):
    return axial_stiffness(chute) / segment_length(chute)


def segment_damping(chute):
    return 2.0 * chute.riser_damping_ratio * jnp.sqrt(segment_stiffness(chute) * node_mass(chute))


def wave_speed(chute):
    """sqrt(EA / mu) (m/s), along the unstretched line."""
    return jnp.sqrt(axial_stiffness(chute) / chute.riser_line_density_kgpm)


def highest_rate(chute):
    """The stiffest interior mode's angular frequency (1/s): 2 sqrt(k_s / m_node)."""
    return 2.0 * jnp.sqrt(segment_stiffness(chute) / node_mass(chute))


def initial_nodes(p_start, p_end, n_segments):
    """Interior nodes evenly spaced on the straight line from p_start to p_end, (n - 1, 3)."""
    s = jnp.arange(1, n_segments, dtype=p_start.dtype) / n_segments
    return p_start[None, :] + s[:, None] * (p_end - p_start)[None, :]


def segment_tensions(points, velocities, chute):
    """Tension (N) of each segment of the chain of points (n + 1, 3) moving at velocities, and
    its unit vector from each segment's first point to its second, (n,) and (n, 3)."""
    d = points[1:] - points[:-1]
    length = safe_norm(d, eps=1e-9)
    u = d / length[:, None]
    rate = jnp.sum(u * (velocities[1:] - velocities[:-1]), axis=-1)
    l_s = segment_length(chute)
    width = 1e-3 * l_s
    k, c = segment_stiffness(chute), segment_damping(chute)
    return line_tension(length - l_s, rate, k, c, width), u


def line_drag(points, velocities, air, chute, rho):
    """Crossflow drag of each segment (N, carrier axes), (n, 3); `air` the air's velocity at the
    segments' midpoints relative to the frame the points move in, (n, 3)."""
    d = points[1:] - points[:-1]
    u = d / safe_norm(d, eps=1e-9)[:, None]
    w = 0.5 * (velocities[1:] + velocities[:-1]) - air
    w_c = w - jnp.sum(w * u, axis=-1)[:, None] * u
    speed = safe_norm(w_c, eps=1e-6)
    return -0.5 * rho * chute.riser_drag_coefficient * chute.riser_width_m * segment_length(chute) * \
        speed[:, None] * w_c


def chain_forces(p_nozzle, v_nozzle, nodes, p_conf, v_conf, air, chute, rho):
    """The line's pull on the nozzle (toward the canopy), on the confluence point, the force on
    each interior node (tension and drag, gravity and the frame's terms left to the caller) and
    the tension of the first segment (at the nozzle)."""
    points = jnp.concatenate([p_nozzle[None, :], nodes[:, :3], p_conf[None, :]], axis=0)
    vel = jnp.concatenate([v_nozzle[None, :], nodes[:, 3:], v_conf[None, :]], axis=0)
    t, u = segment_tensions(points, vel, chute)
    pull = t[:, None] * u                       # on each segment's first point, toward its second
    drag = line_drag(points, vel, air, chute, rho)
    half = 0.5 * drag
    on_points = jnp.zeros_like(points)
    on_points = on_points.at[:-1].add(pull + half).at[1:].add(-pull + half)
    return on_points[0], on_points[-1], on_points[1:-1], t[0]
