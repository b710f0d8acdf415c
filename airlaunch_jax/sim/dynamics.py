"""Equations of motion: one straight line from state to state derivative.

vehicle kinematics -> hold contact -> air loads -> parachute and riser -> Newton-Euler and
Kirchhoff. Options (no air loads, no parachute, parachute model) are static choices.
"""
import jax.numpy as jnp

from ..physics.atmosphere import air_data
from ..physics import contact, frames, parachute, riser, rigid_body, vehicle_aero, vehicle_body
from ..physics.rotation import cross, quat_derivative, quat_to_matrix, rotate, unrotate
from ..model.scenario import ChuteModel
from ..physics.smooth import safe_norm
from .state import BodyState, State


def vehicle_frame(vs):
    rot = quat_to_matrix(vs.quaternion)
    return rot, rotate(rot, vs.angular_velocity_radps)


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

    The gust changes the air the canopy's drag sees; its unsteady added-mass forcing is
    neglected (docs/physics.md, turbulence)."""
    vs, cs, c, carrier = state.vehicle, state.chute, scenario.chute, scenario.carrier
    p_n, v_n = nozzle_point(vs, rot, omega_c, scenario.vehicle)
    arm_n = p_n - vs.position_m
    u_inf = frames.free_stream(carrier)
    speed = carrier.speed_mps
    if c.model == ChuteModel.SIMPLE:
        f_n = _simple_pull(c, p_n, v_n, u_inf, gust_c, t, carrier)
        rates = BodyState(jnp.zeros(3), jnp.zeros(4), jnp.zeros(3), jnp.zeros(3))
        return f_n, cross(arm_n, f_n), rates, safe_norm(f_n, eps=0.0)
    rot_c, arm_c, p_conf, v_chute, v_conf = _canopy_kinematics(cs, c, u_inf)
    f_n, tension = riser.riser_force(p_n, v_n, p_conf, v_conf, c)
    rho = air_data(frames.altitude(cs.position_m, carrier)).density_kgpm3
    v_gust_air = cs.velocity_mps - unrotate(rot_c, gust_c)   # canopy relative to the gusting air
    f_aero, m_aero = parachute.aero_loads(c, v_gust_air, cs.angular_velocity_radps, rho, t, speed)
    f_riser_b = unrotate(rot_c, -f_n)
    f_b = f_aero + f_riser_b + unrotate(rot_c, c.mass_kg * frames.gravity(carrier))
    m_b = m_aero + cross(jnp.array([1.0, 0.0, 0.0]) * parachute.line_length(c), f_riser_b)
    v_dot, w_dot = parachute.kirchhoff_rates(c, cs.velocity_mps, cs.angular_velocity_radps, f_b, m_b, rho)
    rates = BodyState(v_chute, quat_derivative(cs.quaternion, cs.angular_velocity_radps), v_dot, w_dot)
    return f_n, cross(arm_n, f_n), rates, tension


def _canopy_kinematics(cs, chute, u_inf):
    """Canopy rotation, its confluence-point arm and position, its velocity and the
    confluence point's velocity, both relative to the carrier."""
    rot_c, arm_c, p_conf = confluence_point(cs, chute)
    omega_cc = rotate(rot_c, cs.angular_velocity_radps)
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
    rot, omega_c = vehicle_frame(vs)
    p_n, v_n = nozzle_point(vs, rot, omega_c, scenario.vehicle)
    u_inf = frames.free_stream(carrier)
    if c.model == ChuteModel.SIMPLE:
        return safe_norm(_simple_pull(c, p_n, v_n, u_inf, gust_c, t, carrier), eps=0.0)
    _, _, p_conf, _, v_conf = _canopy_kinematics(cs, c, u_inf)
    return riser.riser_force(p_n, v_n, p_conf, v_conf, c)[1]


def derivatives(state: State, t, initial_pos, scenario, gust_c=None, gate=None):
    """State derivative and the riser tension (N) at time t; `gust_c` is the atmospheric gust
    (carrier axes, m/s) at t, or None for calm air; `gate` a `contact.Gate` saying which
    contact groups can act (None: all are evaluated)."""
    if gust_c is None:
        gust_c = jnp.zeros(3, dtype=state.vehicle.position_m.dtype)
    vs, v = state.vehicle, scenario.vehicle
    rot, omega_c = vehicle_frame(vs)
    force = v.mass_kg * frames.gravity(scenario.carrier)
    f, m = hold_loads(vs, rot, omega_c, t, initial_pos, scenario, gate)
    force, moment = force + f, m
    if scenario.aero is not None:
        air = air_data(frames.altitude(vs.position_m, scenario.carrier))
        f, m = vehicle_aero.air_loads(vs.position_m, rot, vs.velocity_mps, omega_c, air, scenario, gust_c)
        force, moment = force + f, moment + m
    chute_rates, tension = None, jnp.zeros(())
    if scenario.chute is not None:
        f, m, chute_rates, tension = chute_loads(state, rot, omega_c, t, scenario, gust_c)
        force, moment = force + f, moment + m
    accel, omega_dot = rigid_body.newton_euler(v.mass_kg, vehicle_body.inertia_diag(v), force, moment,
                                               rot, vs.angular_velocity_radps)
    vehicle_rates = BodyState(vs.velocity_mps, quat_derivative(vs.quaternion, vs.angular_velocity_radps),
                              accel, omega_dot)
    return State(vehicle_rates, chute_rates), tension
