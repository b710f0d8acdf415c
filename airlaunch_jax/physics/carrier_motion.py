"""The carrier's longitudinal response: speed, flight path, pitch and a pitch-hold autopilot.

The source paper holds the carrier at constant speed and pitch (its section 3). Here the
carrier is a rigid airframe flying in the vertical plane, perturbed from level trim by the
load it carries. Small perturbations of speed u, flight path angle g, pitch t = t0 + t' and
pitch rate q, with the classical linearised longitudinal equations of a rigid aircraft
(Etkin and Reid, Dynamics of Flight, 3rd ed., ch. 4 and 6; Nelson, Flight Stability and
Automatic Control, 2nd ed., ch. 4), written about the flight path:

  M_c u'  = -(2 W / (E V0)) u - M_c g sin g' + F_t
  M_c V g' = W (1 + 2 u / V0) + qbar S C_La a' - M_c g cos g' + F_n
  I q'     = qbar S c [C_ma a' + (c / 2 V0)(C_mq q + C_ma. a.')] + M_trim + M_e - I (k_t t' + k_q q + k_i e)

with a' = t' - g', e the integral of t', W = M g the trimmed lift (the gross weight, load
included), E the lift-to-drag ratio (thrust held at its trim value, drag and lift
proportional to V^2 at fixed incidence: Lanchester's phugoid, period pi sqrt(2) V0 / g),
M_c = M - m the carrier without the load, and (F_t, F_n, M_e) what the load puts on the
floor: minus the contact, friction and restraint forces on the vehicle, and their moment
about the carrier's centre of gravity. At t = 0 the load rests on the floor, so its reaction
is its weight (F_n = -m g) and the trim moment M_trim cancels its moment; the flight starts in
equilibrium. The autopilot is a proportional-integral pitch hold with rate damping
(Stevens and Lewis, Aircraft Control and Simulation, 2nd ed., section 4.5; Nelson ch. 10),
its gains given as pitch accelerations per radian, so independent of the inertia.

The hold's frame (origin on the sill) then moves: its centre of gravity accelerates at
a_cg = u' t_hat + V g' n_hat (t_hat along the flight path, n_hat normal to it) and it turns at
q about its lateral axis. A body's acceleration relative to that frame is (Goldstein,
Classical Mechanics, section 4.10)
  a_rel = F / m - a_cg - w' x r - w x (w x r) - 2 w x v_rel,   r = p - p_cg,
gravity is -g along the world vertical at the current pitch, and the air relative to the
frame at a point is -V t_hat - w x r.

The state x = (u, g', t', q, e, h') in SI units and radians; h' is the climb of the carrier's
centre of gravity. Axes as `physics.frames`: x forward along the floor, y left, z up; a
nose-up rate q is an angular velocity -q about y.
"""
import jax.numpy as jnp

from .atmosphere import G0_MPS2, density
from .rotation import cross

N_STATE = 6


def weight(carrier):
    return carrier.mass_kg * G0_MPS2


def own_mass(carrier, vehicle):
    """The carrier without its load (kg)."""
    return carrier.mass_kg - vehicle.mass_kg


def inertia(motion, carrier, vehicle):
    return own_mass(carrier, vehicle) * motion.pitch_gyration_m ** 2


def dynamic_pressure(carrier):
    return 0.5 * density(carrier.altitude_m) * carrier.speed_mps ** 2


def cg_position(motion):
    """The carrier's centre of gravity in the hold's frame (m, carrier axes)."""
    zero = 0.0 * motion.cg_ahead_of_sill_m
    return jnp.stack([motion.cg_ahead_of_sill_m, zero, motion.cg_above_floor_m])


def to_world(theta):
    """Carrier to world axes at pitch theta (rad), as `frames.carrier_to_world`."""
    c, s = jnp.cos(theta), jnp.sin(theta)
    zero, one = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.array([[c, zero, -s], [zero, one, zero], [s, zero, c]])


def path_axes(gamma):
    """World components of the flight path's tangent and upward normal at flight path gamma."""
    c, s = jnp.cos(gamma), jnp.sin(gamma)
    return jnp.stack([c, 0.0 * c, s]), jnp.stack([-s, 0.0 * c, c])


def pitch(x, carrier):
    """The carrier's pitch (rad) above the horizon."""
    return jnp.deg2rad(carrier.pitch_deg) + x[2]


def angular_velocity(x):
    """The frame's angular velocity in carrier axes (rad/s)."""
    return jnp.stack([0.0 * x[3], -x[3], 0.0 * x[3]])


def gravity(x, carrier):
    """Gravity in carrier axes at the current pitch."""
    return to_world(pitch(x, carrier)).T @ jnp.stack([0.0 * x[0], 0.0 * x[0], 0.0 * x[0] - G0_MPS2])


def cg_velocity_world(x, carrier):
    t_hat, _ = path_axes(x[1])
    return (carrier.speed_mps + x[0]) * t_hat


def air_velocity(x, points, motion, carrier):
    """The undisturbed air's velocity relative to the moving frame at carrier-frame points
    (n, 3): minus the carrier's velocity at each point."""
    v_cg = to_world(pitch(x, carrier)).T @ cg_velocity_world(x, carrier)
    r = points - cg_position(motion)[None, :]
    return -v_cg[None, :] - cross(angular_velocity(x)[None, :], r)


def point_velocity_world(x, point, v_rel, motion, carrier):
    """World velocity of a point moving at v_rel (carrier axes) relative to the frame."""
    r = point - cg_position(motion)
    v_c = cross(angular_velocity(x), r) + v_rel
    return cg_velocity_world(x, carrier) + to_world(pitch(x, carrier)) @ v_c


def altitude(x, point, motion, carrier):
    """World altitude of a carrier-frame point: the sill starts at the carrier's altitude."""
    p_cg = cg_position(motion)
    start = to_world(jnp.deg2rad(carrier.pitch_deg)) @ p_cg
    return carrier.altitude_m + x[5] + (to_world(pitch(x, carrier)) @ (point - p_cg))[2] + start[2]


def climb_rate(x, point, v_rel, motion, carrier):
    return point_velocity_world(x, point, v_rel, motion, carrier)[2]


def trim_moment(motion, carrier, vehicle, p_vehicle0):
    """The elevator's trim moment (N m, carrier axes, about the carrier's centre of gravity)
    that cancels the resting load's: minus (p0 - p_cg) x (m g)."""
    g0 = to_world(jnp.deg2rad(carrier.pitch_deg)).T @ jnp.array([0.0, 0.0, -G0_MPS2])
    return -cross(p_vehicle0 - cg_position(motion), vehicle.mass_kg * g0)


def aero_derivatives(motion, carrier, vehicle):
    """Dimensional derivatives: (X_u, Z_a, M_a, M_q, M_ad), per unit mass or inertia."""
    qs = dynamic_pressure(carrier) * motion.wing_area_m2
    m_c, i_y, v0, c = own_mass(carrier, vehicle), inertia(motion, carrier, vehicle), carrier.speed_mps, \
        motion.mean_chord_m
    x_u = -2.0 * weight(carrier) / (motion.lift_to_drag * v0 * m_c)
    z_a = qs * motion.lift_curve_slope_per_rad / (m_c * v0)
    m_a = qs * c * motion.cm_alpha_per_rad / i_y
    m_q = qs * c * c / (2.0 * v0) * motion.cm_q_per_rad / i_y
    m_ad = qs * c * c / (2.0 * v0) * motion.cm_alpha_dot_per_rad / i_y
    return x_u, z_a, m_a, m_q, m_ad


def short_period(motion, carrier, vehicle):
    """Natural frequency (rad/s) and damping ratio of the short-period approximation, autopilot
    off (Etkin and Reid, section 6.4; Nelson, section 4.3): s^2 - (M_q + M_ad - Z_a) s
    - (M_a + M_q Z_a) = 0 with Z_a = qbar S C_La / (M_c V0) (the states a' and q, speed and
    gravity left out)."""
    _, z_a, m_a, m_q, m_ad = aero_derivatives(motion, carrier, vehicle)
    omega = jnp.sqrt(-m_a - m_q * z_a)
    return omega, -(m_q + m_ad - z_a) / (2.0 * omega)


def own_force(x, motion, carrier, vehicle):
    """The carrier's own forces (N) along and normal to its flight path: thrust minus drag and
    its weight, and its lift, the load's reaction left out."""
    u, gam, th = x[0], x[1], x[2]
    g, v0 = G0_MPS2, carrier.speed_mps
    m_c = own_mass(carrier, vehicle)
    x_u, z_a, _, _, _ = aero_derivatives(motion, carrier, vehicle)
    f_t = m_c * (x_u * u - g * jnp.sin(gam))
    f_n = weight(carrier) * (1.0 + 2.0 * u / v0) + m_c * z_a * v0 * (th - gam) - m_c * g * jnp.cos(gam)
    return f_t, f_n


def own_force_world(x, motion, carrier, vehicle):
    t_hat, n_hat = path_axes(x[1])
    f_t, f_n = own_force(x, motion, carrier, vehicle)
    return f_t * t_hat + f_n * n_hat


def rates(x, force_c, moment_c, motion, carrier, vehicle, m_trim):
    """dx/dt, the frame's centre-of-gravity acceleration (carrier axes) and the pitch
    acceleration, for the force and moment (about the carrier's centre of gravity, carrier
    axes) the load puts on the carrier."""
    u, gam, th, q, e = x[0], x[1], x[2], x[3], x[4]
    m_c, i_y = own_mass(carrier, vehicle), inertia(motion, carrier, vehicle)
    _, _, m_a, m_q, m_ad = aero_derivatives(motion, carrier, vehicle)
    rot = to_world(pitch(x, carrier))
    t_hat, n_hat = path_axes(gam)
    f_w = rot @ force_c
    f_t, f_n = own_force(x, motion, carrier, vehicle)
    v = carrier.speed_mps + u
    u_dot = (f_t + jnp.dot(f_w, t_hat)) / m_c
    gam_dot = (f_n + jnp.dot(f_w, n_hat)) / (m_c * v)
    alpha = th - gam
    alpha_dot = q - gam_dot
    # nose-up moments: minus the y components (y points left)
    m_e = -(moment_c[1] + m_trim[1]) / i_y
    q_dot = (m_a * alpha + m_q * q + m_ad * alpha_dot + m_e
             - (motion.autopilot_pitch_gain_ps2 * th + motion.autopilot_rate_gain_ps * q
                + motion.autopilot_integral_gain_ps3 * e))
    h_dot = v * jnp.sin(gam)
    dx = jnp.stack([u_dot, gam_dot, q, q_dot, th, h_dot])
    a_cg = rot.T @ (u_dot * t_hat + v * gam_dot * n_hat)
    return dx, a_cg, q_dot


def frame_acceleration(x, q_dot, a_cg, point, v_rel, motion):
    """What the frame's motion subtracts from a body's acceleration at `point` moving at v_rel
    (carrier axes): a_cg + w' x r + w x (w x r) + 2 w x v_rel."""
    w = angular_velocity(x)
    w_dot = jnp.stack([0.0 * q_dot, -q_dot, 0.0 * q_dot])
    r = point - cg_position(motion)
    return a_cg + cross(w_dot, r) + cross(w, cross(w, r)) + 2.0 * cross(w, v_rel)
