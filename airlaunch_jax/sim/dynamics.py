"""Equations of motion: one straight line from state to state derivative.

vehicle kinematics -> hold contact -> air loads -> parachute and riser -> Newton-Euler and
Kirchhoff -> the carrier's response. Options (no air loads, no parachute, parachute model,
the carrier's motion, the canopy in the wake) are static choices; with the carrier's motion
off (`scenario.carrier_motion = None`) the frame is the paper's inertial one and none of
its terms is traced.
"""
import jax
import jax.numpy as jnp

from ..physics.atmosphere import air_data
from ..physics import (carrier_motion, contact, frames, parachute, riser, riser_line, rigid_body, slosh,
                       vehicle_aero, vehicle_body, wake)
from ..physics.rotation import cross, quat_derivative, quat_to_matrix, rotate, unrotate
from ..model.scenario import ChuteModel
from ..physics.smooth import safe_norm
from .state import BodyState, State


def vehicle_frame(vs):
    """The vehicle's rotation and its angular velocity in carrier axes (inertial: relative to the
    hold where the carrier flies uniformly, `relative_frame` otherwise)."""
    rot = quat_to_matrix(vs.quaternion)
    return rot, rotate(rot, vs.angular_velocity_radps)


def frame_rate(state, scenario):
    """The hold's angular velocity in carrier axes (rad/s), or None where it is inertial."""
    if scenario.carrier_motion is None:
        return None
    return carrier_motion.angular_velocity(state.carrier)


def relative_frame(state, scenario):
    """The vehicle's rotation and its angular velocity relative to the hold (carrier axes): what
    the contact, the nozzle's velocity and the air loads' strips see."""
    rot, omega_c = vehicle_frame(state.vehicle)
    w_f = frame_rate(state, scenario)
    return rot, (omega_c if w_f is None else omega_c - w_f)


def air_at(points, state, scenario):
    """The undisturbed air's velocity relative to the hold at carrier-frame points (n, 3)."""
    if scenario.carrier_motion is None:
        return jnp.broadcast_to(frames.free_stream(scenario.carrier), points.shape)
    return carrier_motion.air_velocity(state.carrier, points, scenario.carrier_motion, scenario.carrier)


def gravity_at(state, scenario):
    if scenario.carrier_motion is None:
        return frames.gravity(scenario.carrier)
    return carrier_motion.gravity(state.carrier, scenario.carrier)


def _body_quat_rate(q, omega_b, rot, w_f):
    """The quaternion's rate (body to carrier) for the body's inertial rate omega_b."""
    if w_f is None:
        return quat_derivative(q, omega_b)
    return quat_derivative(q, omega_b - unrotate(rot, w_f))


def nozzle_point(vs, rot, omega_c, vehicle):
    arm = rot[:, 0] * vehicle_body.nozzle_x(vehicle)
    return vs.position_m + arm, vs.velocity_mps + cross(omega_c, arm)


def confluence_point(cs, chute):
    """Canopy's riser attachment: carrier position and velocity relative to the carrier."""
    rot = quat_to_matrix(cs.quaternion)
    arm = rot[:, 0] * parachute.line_length(chute)
    return rot, arm, cs.position_m + arm


def hold_loads(vs, rot, omega_c, t, initial_pos, scenario, gate=None):
    """Contact (skipping the groups a `contact.Gate` rules out) and the cradle restraint."""
    v, hold = scenario.vehicle, scenario.hold
    f, m = contact.hold_contact(vs.position_m, rot, vs.velocity_mps, omega_c, v, hold, gate)
    f = f + contact.restraint(vs.position_m, vs.velocity_mps, t, initial_pos, hold)
    return f, m


def chute_loads(state, rot, omega_c, t, scenario, gust_c):
    """Riser/parachute force on the nozzle, its moment about the CG, canopy rates, tension.
    `omega_c`: the vehicle's angular velocity relative to the hold (`relative_frame`).

    The gust changes the air the canopy's drag sees; its unsteady added-mass forcing is
    neglected (docs/physics.md, turbulence)."""
    return chute_and_line_loads(state, rot, omega_c, t, scenario, gust_c)[:4]


def chute_and_line_loads(state, rot, omega_c, t, scenario, gust_c, frame=None):
    """`chute_loads` and the rates of the riser's interior nodes (None for the massless riser).
    The tension is the riser's at the nozzle. `frame`: the moving hold's centre-of-gravity
    acceleration and pitch acceleration, `(a_cg, q_dot)` from `carrier_motion.rates`, which the
    riser's nodes need with `scenario.carrier_motion` (None with the fixed carrier)."""
    vs, cs, c, carrier = state.vehicle, state.chute, scenario.chute, scenario.carrier
    p_n, v_n = nozzle_point(vs, rot, omega_c, scenario.vehicle)
    arm_n = p_n - vs.position_m
    speed = carrier.speed_mps
    if c.model == ChuteModel.SIMPLE:
        f_n = _simple_pull(c, p_n, v_n, air_at(p_n[None, :], state, scenario)[0], gust_c, t, carrier)
        rates = BodyState(jnp.zeros(3), jnp.zeros(4), jnp.zeros(3), jnp.zeros(3))
        return f_n, cross(arm_n, f_n), rates, safe_norm(f_n, eps=0.0), None
    w_f = frame_rate(state, scenario)
    rot_c, arm_c, p_conf, v_chute, v_conf = _canopy_kinematics(cs, c, air_at(cs.position_m[None, :], state,
                                                                              scenario)[0], w_f)
    rho = air_data(frames.altitude(cs.position_m, carrier)).density_kgpm3
    line_rates = None
    if c.riser_segments == 1:
        f_n, tension = riser.riser_force(p_n, v_n, p_conf, v_conf, c)
        on_conf = -f_n
    else:
        f_n, on_conf, line_rates, tension = _line(state, scenario, p_n, v_n, p_conf, v_conf, gust_c, rho, frame)
    v_gust_air = cs.velocity_mps - unrotate(rot_c, canopy_air(cs.position_m, scenario, gust_c))
    f_aero, m_aero = parachute.aero_loads(c, v_gust_air, cs.angular_velocity_radps, rho, t, speed)
    f_riser_b = unrotate(rot_c, on_conf)
    f_b = f_aero + f_riser_b + unrotate(rot_c, c.mass_kg * gravity_at(state, scenario))
    m_b = m_aero + cross(jnp.array([1.0, 0.0, 0.0]) * parachute.line_length(c), f_riser_b)
    v_dot, w_dot = parachute.kirchhoff_rates(c, cs.velocity_mps, cs.angular_velocity_radps, f_b, m_b, rho)
    rates = BodyState(v_chute, _body_quat_rate(cs.quaternion, cs.angular_velocity_radps, rot_c, w_f), v_dot, w_dot)
    return f_n, cross(arm_n, f_n), rates, tension, line_rates


def _line(state, scenario, p_n, v_n, p_conf, v_conf, gust_c, rho, frame=None):
    """The riser with mass (`physics.riser_line`): the pull on the nozzle and on the confluence
    point, the interior nodes' rates and the tension at the nozzle. The nodes feel gravity, the
    line's tension and drag in the local air, and the moving hold's terms (§1a) from `frame`,
    the hold's `(a_cg, q_dot)` as `derivatives` finds them (the floor's reaction and the trim
    moment included)."""
    c, nodes = scenario.chute, state.riser
    pts = jnp.concatenate([p_n[None, :], nodes[:, :3], p_conf[None, :]], axis=0)
    mid = 0.5 * (pts[1:] + pts[:-1])
    air = air_at(mid, state, scenario) + air_change(mid, scenario, gust_c)
    on_nozzle, on_conf, on_nodes, tension = riser_line.chain_forces(p_n, v_n, nodes, p_conf, v_conf, air, c, rho)
    accel = on_nodes / riser_line.node_mass(c) + gravity_at(state, scenario)[None, :]
    if scenario.carrier_motion is not None:
        if frame is None:
            raise ValueError("chute.riser_segments > 1 with carrier_motion needs the hold's motion "
                             "(frame=(a_cg, q_dot)); call dynamics.derivatives")
        x, (a_cg, q_dot) = state.carrier, frame
        accel = accel - jax.vmap(lambda p, v: carrier_motion.frame_acceleration(
            x, q_dot, a_cg, p, v, scenario.carrier_motion))(nodes[:, :3], nodes[:, 3:])
    return on_nozzle, on_conf, jnp.concatenate([nodes[:, 3:], accel], axis=1), tension


def _with_slosh(state, scenario, rot, omega_c, force, moment):
    """Newton-Euler for the vehicle less its slosh masses, and the slosh masses' rates
    (`physics.slosh`). `force` holds the whole vehicle's weight and the loads on it, `moment`
    their moment about the vehicle's reference CG (the body origin, where the weight acts)."""
    vs, v, sl = state.vehicle, scenario.vehicle, scenario.slosh
    m_r, d_r, i_r = slosh.rigid_part(sl, v, vehicle_body.inertia_diag(v))
    m1 = slosh.slosh_mass(sl)
    g = gravity_at(state, scenario)
    p_h, v_h = slosh.hinge_points(sl, v, vs.position_m, rot, vs.velocity_mps, omega_c)
    on_bobs = slosh.bob_forces(sl, state.slosh, p_h, v_h)
    loads = force - v.mass_kg * g - jnp.sum(on_bobs, axis=0)        # everything but weight, at or about O
    arm_r = rot[:, 0] * d_r                                           # O to the rigid part's CG
    m_loads = moment + jnp.sum(cross(p_h - vs.position_m[None, :], -on_bobs), axis=0)
    m_rcg = m_loads - cross(arm_r, loads)
    a_rcg, omega_dot = rigid_body.newton_euler(m_r, i_r, loads + m_r * g, m_rcg, rot, vs.angular_velocity_radps)
    w_c = rotate(rot, vs.angular_velocity_radps)
    alpha_c = rotate(rot, omega_dot)
    accel = a_rcg - cross(alpha_c, arm_r) - cross(w_c, cross(w_c, arm_r))
    bob_rates = jnp.concatenate([state.slosh[:, 3:], on_bobs / m1 + g[None, :]], axis=1)
    return accel, omega_dot, bob_rates


def air_change(points, scenario, gust_c):
    """The air's velocity at points (n, 3) relative to the undisturbed stream: the gust, or with
    `chute.in_wake` the wake's there minus the free stream (`canopy_air`, at several points)."""
    if not scenario.chute.in_wake:
        return jnp.broadcast_to(gust_c, points.shape)
    local = wake.air_velocity(points, scenario.carrier, scenario.hold, scenario.aero, gust_c)
    return local - frames.free_stream(scenario.carrier)[None, :]


def canopy_air(p_canopy, scenario, gust_c):
    """The air's velocity at the canopy relative to the undisturbed stream (carrier axes): the
    gust alone, or, with `chute.in_wake`, the scenario's wake there (`physics.wake`) minus the
    free stream, gust included. The canopy's state stays its velocity relative to the
    undisturbed air; only its air loads see the local flow (docs/physics.md, section 8, the
    canopy in the carrier's wake)."""
    if not scenario.chute.in_wake:
        return gust_c
    local = wake.air_velocity(p_canopy[None, :], scenario.carrier, scenario.hold, scenario.aero, gust_c)[0]
    return local - frames.free_stream(scenario.carrier)


def _canopy_kinematics(cs, chute, u_inf, w_f=None):
    """Canopy rotation, its confluence-point arm and position, its velocity and the
    confluence point's velocity, both relative to the carrier; `u_inf` is the undisturbed
    air's velocity relative to the hold at the canopy, `w_f` the hold's rate (None: none)."""
    rot_c, arm_c, p_conf = confluence_point(cs, chute)
    omega_cc = rotate(rot_c, cs.angular_velocity_radps)
    if w_f is not None:
        omega_cc = omega_cc - w_f
    v_chute = rotate(rot_c, cs.velocity_mps) + u_inf
    return rot_c, arm_c, p_conf, v_chute, v_chute + cross(omega_cc, arm_c)


def _simple_pull(c, p_n, v_n, u_inf, gust_c, t, carrier):
    rho = air_data(frames.altitude(p_n, carrier)).density_kgpm3
    return parachute.simple_tension(c, v_n - u_inf - gust_c, rho, t, carrier.speed_mps)


def riser_tension(state: State, t, scenario, gust_c=None):
    """The riser tension (N) at one state, as `derivatives` returns it, from the riser (or the
    simple tension model) alone: what a saved sample needs, without the rest of the model."""
    dtype = state.vehicle.position_m.dtype
    if scenario.chute is None:
        return jnp.zeros((), dtype)
    gust_c = jnp.zeros(3, dtype=dtype) if gust_c is None else gust_c
    vs, cs, c, carrier = state.vehicle, state.chute, scenario.chute, scenario.carrier
    rot, omega_c = relative_frame(state, scenario)
    p_n, v_n = nozzle_point(vs, rot, omega_c, scenario.vehicle)
    if c.model == ChuteModel.SIMPLE:
        return safe_norm(_simple_pull(c, p_n, v_n, air_at(p_n[None, :], state, scenario)[0], gust_c, t,
                                      carrier), eps=0.0)
    _, _, p_conf, _, v_conf = _canopy_kinematics(cs, c, air_at(cs.position_m[None, :], state, scenario)[0],
                                                 frame_rate(state, scenario))
    if c.riser_segments > 1:                 # the first segment's, at the nozzle
        first = state.riser[0]
        return riser_line.segment_tensions(jnp.stack([p_n, first[:3]]), jnp.stack([v_n, first[3:]]), c)[0][0]
    return riser.riser_force(p_n, v_n, p_conf, v_conf, c)[1]


def derivatives(state: State, t, initial_pos, scenario, gust_c=None, gate=None):
    """State derivative and the riser tension (N) at time t; `gust_c` is the atmospheric gust
    (carrier axes, m/s) at t, or None for calm air; `gate` a `contact.Gate` saying which
    contact groups can act (None: all are evaluated).

    With `scenario.carrier_motion`, the hold is a moving frame (`physics.carrier_motion`):
    gravity turns with the carrier's pitch, the air loads see the carrier's velocity at the
    vehicle's CG as a change of the free stream (its gradient over the body, the pitch rate
    times the body's length, is left out), the vehicle's acceleration relative to the hold
    loses the frame's, and the carrier takes the floor's reaction."""
    if gust_c is None:
        gust_c = jnp.zeros(3, dtype=state.vehicle.position_m.dtype)
    vs, v, motion = state.vehicle, scenario.vehicle, scenario.carrier_motion
    rot, omega_c = relative_frame(state, scenario)
    force = v.mass_kg * gravity_at(state, scenario)
    f_hold, m_hold = hold_loads(vs, rot, omega_c, t, initial_pos, scenario, gate)
    force, moment = force + f_hold, m_hold
    if motion is not None:                      # the hold's motion: the floor's reaction and the trim
        x, carrier = state.carrier, scenario.carrier
        r_cg = vs.position_m - carrier_motion.cg_position(motion)
        on_carrier = -(cross(r_cg, f_hold) + m_hold)       # about the carrier's CG
        m_trim = carrier_motion.trim_moment(motion, carrier, v, initial_pos)
        dx, a_cg, q_dot = carrier_motion.rates(x, -f_hold, on_carrier, motion, carrier, v, m_trim)
    if scenario.aero is not None:
        air = air_data(frames.altitude(vs.position_m, scenario.carrier))
        gust_v = gust_c
        if motion is not None:
            gust_v = gust_c + air_at(vs.position_m[None, :], state, scenario)[0] - frames.free_stream(scenario.carrier)
        f, m = vehicle_aero.air_loads(vs.position_m, rot, vs.velocity_mps, omega_c, air, scenario, gust_v)
        force, moment = force + f, moment + m
    chute_rates, line_rates, tension = None, None, jnp.zeros(())
    if scenario.chute is not None:
        frame = None if motion is None else (a_cg, q_dot)
        f, m, chute_rates, tension, line_rates = chute_and_line_loads(state, rot, omega_c, t, scenario, gust_c,
                                                                      frame)
        force, moment = force + f, moment + m
    if scenario.slosh is not None:
        accel, omega_dot, bob_rates = _with_slosh(state, scenario, rot, omega_c, force, moment)
        vehicle_rates = BodyState(vs.velocity_mps, quat_derivative(vs.quaternion, vs.angular_velocity_radps),
                                  accel, omega_dot)
        return State(vehicle_rates, chute_rates, None, line_rates, bob_rates), tension
    accel, omega_dot = rigid_body.newton_euler(v.mass_kg, vehicle_body.inertia_diag(v), force, moment,
                                               rot, vs.angular_velocity_radps)
    if motion is None:
        vehicle_rates = BodyState(vs.velocity_mps, quat_derivative(vs.quaternion, vs.angular_velocity_radps),
                                  accel, omega_dot)
        return State(vehicle_rates, chute_rates, None, line_rates), tension
    accel = accel - carrier_motion.frame_acceleration(x, q_dot, a_cg, vs.position_m, vs.velocity_mps, motion)
    vehicle_rates = BodyState(vs.velocity_mps, _body_quat_rate(vs.quaternion, vs.angular_velocity_radps, rot,
                                                               frame_rate(state, scenario)), accel, omega_dot)
    return State(vehicle_rates, chute_rates, dx, line_rates), tension
