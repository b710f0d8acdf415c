"""Checks of a scenario before tracing: every refusal names the field, its value and the range.

Ranges live in each field's metadata (`airlaunch_jax.model.scenario`). Traced values (inside jit,
vmap or grad) cannot be inspected and pass through; they were checked where they were made
concrete, or are the caller's responsibility.
"""
import dataclasses
import math

import jax
import numpy as np

from ..physics.atmosphere import G0_MPS2, density
from ..physics import parachute, penetration, riser_line, slosh, vehicle_body
from ..physics.riser import stiffness as riser_stiffness
from .scenario import ChuteModel, Scenario


class ScenarioError(ValueError):
    """A scenario value outside its physical range."""


def _concrete(x):
    return not isinstance(x, jax.core.Tracer)


def _numeric(value):
    try:
        dtype = np.asarray(value).dtype
    except (TypeError, ValueError):
        return False
    return jax.numpy.issubdtype(dtype, jax.numpy.integer) or jax.numpy.issubdtype(dtype, jax.numpy.floating)


def _check_range(path, value, meta):
    lo, hi = meta["range"]
    if lo is None:
        return
    if isinstance(value, (bool, np.bool_)) or not _numeric(value):
        raise ScenarioError(f"{path} = {value!r}: expected a number in [{lo}, {hi}]")
    arr = np.asarray(value, dtype=float)
    opener = "(" if meta.get("lo_open") else "["
    allowed = f"{opener}{lo:g}, {hi:g}]"
    bad = ~np.isfinite(arr) | (arr > hi) | ((arr <= lo) if meta.get("lo_open") else (arr < lo))
    if np.any(bad):
        shown = arr if arr.ndim == 0 else arr[bad].ravel()[0]
        raise ScenarioError(f"{path} = {float(shown)!r} is outside the allowed range {allowed}")


def _walk(obj, prefix):
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        path = f"{prefix}.{f.name}"
        if f.metadata.get("toml") == "wake":
            continue                   # checked by _check_wake
        if dataclasses.is_dataclass(value):
            yield from _walk(value, path)
        elif value is not None and "range" in f.metadata:
            yield path, value, f.metadata


OMEGA_DT_MAX = 1.0   # RK4 is stable to |lambda dt| = 2.83 on the imaginary axis, 2.79 on the real one; keep a margin


def _rate(omega, gamma):
    """The largest |eigenvalue| of x'' + gamma x' + omega^2 x = 0: omega where it is
    underdamped (gamma <= 2 omega), gamma / 2 + sqrt(gamma^2 / 4 - omega^2) where overdamped,
    which tends to gamma as the damping grows (an explicit step is then limited by c dt / m).
    Batched fields: the worst member."""
    omega, gamma = np.asarray(omega, float), np.asarray(gamma, float)
    over = np.sqrt(np.maximum(0.25 * gamma ** 2 - omega ** 2, 0.0))
    return float(np.max(np.where(gamma > 2.0 * omega, 0.5 * gamma + over, omega)))


def stable_rates(scenario):
    """{field that sets it: rate (1/s)} for the stiffest modes we know, damping included: the
    vehicle heaving and pitching on its floor support (bounded by the sums of the squared
    uncoupled rates and of the damping rates), on the sill (a spring-damper at the far end of a
    rail acts on the effective mass 1 / (1/m + d^2/I)), rolling on the two rails (floor and sill:
    the rails pushing against each other), the skin on a wall or the ceiling at
    every station, the restraint, friction below its creep speed (a viscous rate mu g /
    v_creep), the canopy bouncing on the riser, the canopy swinging about its confluence
    point under the steady pull q CA, and the decay rates of the canopy's drag and rotational
    damping."""
    v, hold = scenario.vehicle, scenario.hold
    f = lambda x: np.asarray(x, dtype=float)    # batched concrete fields: take the worst case
    m = f(v.mass_kg)
    x_aft, x_fwd, half_width, z_rail = (f(x) for x in vehicle_body.rail_ends(v))
    i_roll, i_pitch = (f(x) for x in vehicle_body.inertia_diag(v)[:2])
    lever2 = np.maximum(x_aft ** 2, x_fwd ** 2) + z_rail ** 2
    inv_mass = 1.0 / m + lever2 / i_pitch        # at a rail end, the worst point
    length, centre = x_fwd - x_aft, 0.5 * (x_aft + x_fwd)
    moment = length ** 3 / 12.0 + length * centre ** 2
    k_floor, c_floor = 2.0 * f(hold.floor_stiffness_npm2), 2.0 * f(hold.floor_damping_nspm2)   # both rails
    # the two rails load together (heave with pitch: the squared rates summed, a bound on the
    # coupled pair) or against each other (roll: a slender body on rails set wide rolls fast)
    floor = _rate(np.sqrt(k_floor * (length / m + moment / i_pitch)), c_floor * (length / m + moment / i_pitch))
    roll_arm = length * half_width ** 2 / i_roll
    floor_roll = _rate(np.sqrt(k_floor * roll_arm), c_floor * roll_arm)
    sill_roll_arm = 2.0 * half_width ** 2 / i_roll
    rates = {
        "hold.floor_stiffness_npm2 and floor_damping_nspm2": floor,
        "hold.floor_stiffness_npm2 and floor_damping_nspm2 (rolling on the rails)": floor_roll,
        "hold.sill_stiffness_npm and sill_damping_nspm (rolling on the rails)": _rate(
            np.sqrt(f(hold.sill_stiffness_npm) * sill_roll_arm), f(hold.sill_damping_nspm) * sill_roll_arm),
        "hold.sill_stiffness_npm and sill_damping_nspm": _rate(np.sqrt(2.0 * f(hold.sill_stiffness_npm) * inv_mass),
                                                              2.0 * f(hold.sill_damping_nspm) * inv_mass),
        "hold.contact_stiffness_npm and contact_damping_nspm": _rate(
            np.sqrt(v.body_stations * f(hold.contact_stiffness_npm) / m), v.body_stations * f(hold.contact_damping_nspm) / m),
        "hold.restraint_stiffness_npm and restraint_damping_nspm": _rate(
            np.sqrt(f(hold.restraint_stiffness_npm) / m), f(hold.restraint_damping_nspm) / m),
        "hold.side_friction_coefficient over friction_slip_mps": float(np.max(
            f(hold.side_friction_coefficient) * G0_MPS2 / f(hold.friction_slip_mps))),
        "hold.friction_coefficient over rolling_slip_mps": float(np.max(
            f(hold.friction_coefficient) * G0_MPS2 / f(hold.rolling_slip_mps))),
    }
    if scenario.chute is not None and scenario.chute.model == ChuteModel.KIRCHHOFF:
        c, carrier = scenario.chute, scenario.carrier
        omega = np.sqrt(f(riser_stiffness(c)) / f(c.mass_kg))
        rates["chute.riser_rated_load_n, riser_rated_strain, riser_length_m and riser_damping_ratio"] = _rate(
            omega, 2.0 * f(c.riser_damping_ratio) * omega)
        q = 0.5 * f(density(carrier.altitude_m)) * f(carrier.speed_mps) ** 2
        swing = q * f(c.drag_area_m2) * f(parachute.line_length(c))
        rates["chute.drag_area_m2 over the canopy's inertia"] = float(np.max(
            np.sqrt(swing / f(parachute.inertia_diag(c)[1]))))
        # first-order decay rates of the canopy's air loads (`parachute.aero_loads`): the drag
        # on a speed perturbation, rho V CA / (m + a11), and the rotational damping about its
        # axis, 0.5 rho V CA D0^2 c_rot / I_axial (no added inertia there)
        rho, speed = f(density(carrier.altitude_m)), f(carrier.speed_mps)
        a_lin, _ = parachute.added_masses(c, rho)
        rates["chute.drag_area_m2 over chute.mass_kg (the drag's decay)"] = float(np.max(
            rho * speed * f(c.drag_area_m2) / (f(c.mass_kg) + f(a_lin[0]))))
        d0 = f(parachute.nominal_diameter(c))
        rates["chute.rotational_damping"] = float(np.max(
            0.5 * rho * speed * f(c.drag_area_m2) * d0 ** 2 * f(c.rotational_damping) / f(parachute.inertia_diag(c)[0])))
        if isinstance(c.riser_segments, (int, np.integer)) and c.riser_segments > 1:
            omega = f(riser_line.highest_rate(c))
            rates["chute.riser_segments and riser_line_density_kgpm (the line's stiffest mode, 2 N sqrt(EA / mu) / L)"] = \
                _rate(omega, 4.0 * f(riser_line.segment_damping(c)) / f(riser_line.node_mass(c)))
    sl = scenario.slosh
    if sl is not None:
        rates["slosh.rod_frequency_radps and rod_damping_ratio"] = _rate(
            f(sl.rod_frequency_radps), 2.0 * f(sl.rod_damping_ratio) * f(sl.rod_frequency_radps))
        rates["slosh.lock_frequency_radps"] = _rate(f(sl.lock_frequency_radps), 2.0 * f(sl.lock_frequency_radps))
    return rates


def stable_dt(scenario):
    """Largest time step (s) with |lambda| dt <= OMEGA_DT_MAX for every mode of `stable_rates`."""
    return OMEGA_DT_MAX / max(stable_rates(scenario).values())


def _check_fit(scenario):
    """The vehicle fits in the hold and rests on its floor: its CG over its cradle (else it tips
    over), its top under the ceiling (clear
    by more than the contact smoothing, where a contact starts to push), and its cradle's
    forward end on the floor and ramp. (Inside the walls: the lateral check in `validate`.)"""
    v, h = scenario.vehicle, scenario.hold
    if _all_concrete(v.diameter_m, v.cradle_height_m, h.ceiling_height_m, h.contact_smoothing_m):
        need = float(np.max(np.asarray(v.diameter_m, float) + np.asarray(v.cradle_height_m, float)
                            + np.asarray(h.contact_smoothing_m, float)))
        if np.any(np.asarray(h.ceiling_height_m, float) <= need):
            raise ScenarioError(
                f"scenario.hold.ceiling_height_m = {float(np.min(h.ceiling_height_m))!r} is outside the allowed "
                f"range ({need:.4g}, 10]: the vehicle (vehicle.diameter_m {float(np.max(v.diameter_m)):g} on "
                f"vehicle.cradle_height_m {float(np.max(v.cradle_height_m)):g}, plus hold.contact_smoothing_m) "
                "would not fit under the ceiling")
    if _all_concrete(v.cg_from_nozzle_fraction, v.length_m, v.cradle_aft_m, v.cradle_fwd_m):
        cg = np.asarray(v.cg_from_nozzle_fraction, float) * np.asarray(v.length_m, float)
        for name, bad, side in (("cradle_fwd_m", cg > np.asarray(v.cradle_fwd_m, float), "behind"),
                                ("cradle_aft_m", cg < np.asarray(v.cradle_aft_m, float), "ahead of")):
            if np.any(bad):
                value = float(np.max(getattr(v, name)) if name == "cradle_fwd_m" else np.min(getattr(v, name)))
                raise ScenarioError(
                    f"scenario.vehicle.{name} = {value!r}: the CG ({float(np.max(cg)):.4g} m from the nozzle, "
                    f"vehicle.cg_from_nozzle_fraction x length_m) lies {side} the cradle; a vehicle resting on "
                    f"its cradle needs its CG over it (allowed: cradle_aft_m <= CG <= cradle_fwd_m), or it tips "
                    "over on the floor")
    if _all_concrete(v.nozzle_to_sill_m, v.cradle_fwd_m, v.yaw_deg, h.floor_length_m, h.ramp_length_m):
        floor = np.asarray(h.floor_length_m, float) + np.asarray(h.ramp_length_m, float)
        reach = np.asarray(v.cradle_fwd_m, float) * np.cos(np.radians(np.asarray(v.yaw_deg, float)))
        room = float(np.min(floor - reach))
        if np.any(np.asarray(v.nozzle_to_sill_m, float) > floor - reach):
            allowed = f"[0, {room:.4g}]" if room >= 0 else "empty"
            raise ScenarioError(
                f"scenario.vehicle.nozzle_to_sill_m = {float(np.max(v.nozzle_to_sill_m))!r} is outside the allowed "
                f"range {allowed}: the cradle's forward end (vehicle.cradle_fwd_m "
                f"{float(np.max(v.cradle_fwd_m)):g} from the nozzle) would lie beyond the floor and ramp "
                f"(hold.floor_length_m + ramp_length_m = {float(np.min(floor)):g} m); the vehicle must start on "
                "the floor")


def _check_support(scenario):
    """The floor and the sill carry the vehicle at rest within their pass-through limits
    (`physics.penetration.limits`): else the vehicle sinks through either before it moves.

    Floor: a rigid rail on a Winkler foundation under a load W per rail at eccentricity e from
    its centre presses its nearer end in by W (1 + 6e / L) / (k' L) while e <= L / 6, and by
    2 W / (3 k' (L / 2 - e)) beyond, where its far end lifts off (the eccentrically loaded
    footing: J. E. Bowles, Foundation Analysis and Design, 5th ed., 1996, ch. 4). Sill: the
    whole weight on both rails' rollers, W / k_sill each, as the vehicle tips over it."""
    v, h = scenario.vehicle, scenario.hold
    fields = (v.mass_kg, v.length_m, v.diameter_m, v.cg_from_nozzle_fraction, v.cradle_aft_m, v.cradle_fwd_m,
              v.cradle_height_m, h.floor_stiffness_npm2, h.sill_stiffness_npm, h.sill_radius_m, h.contact_smoothing_m)
    if not _all_concrete(*fields) or any(np.ndim(x) for x in fields):
        return
    w = 0.5 * float(v.mass_kg) * G0_MPS2                      # per rail
    rail = float(v.cradle_fwd_m) - float(v.cradle_aft_m)
    e = abs(float(v.cg_from_nozzle_fraction) * float(v.length_m) - 0.5 * (float(v.cradle_aft_m) + float(v.cradle_fwd_m)))
    per_k = (1.0 + 6.0 * e / rail) / rail if e <= rail / 6.0 else 2.0 / (3.0 * max(0.5 * rail - e, 1e-9))
    # `penetration.limits` of the floor and the sill, in Python floats (no jnp while a caller traces)
    floor_limit, sill_limit = (penetration.PASS_THROUGH_FRACTION * float(g)
                               + penetration.PASS_THROUGH_WIDTHS * float(h.contact_smoothing_m)
                               for g in (v.cradle_height_m, h.sill_radius_m))
    for name, stiffness, per, limit, what in (
            ("floor_stiffness_npm2", float(h.floor_stiffness_npm2), w * per_k, floor_limit,
             "the cradle's end nearer the CG"),
            ("sill_stiffness_npm", float(h.sill_stiffness_npm), w, sill_limit, "each rail on the sill roller")):
        need = per / limit
        if stiffness < need:
            raise ScenarioError(
                f"scenario.hold.{name} = {stiffness!r} is outside the allowed range [{need:.4g}, 1e+09]: under "
                f"the vehicle's weight {what} would sink {per / stiffness:.4g} m, past the contact's "
                f"pass-through depth of {limit:.4g} m (physics.penetration)")


def validate(scenario):
    """Raise ScenarioError for the first concrete field outside its range."""
    if not isinstance(scenario, Scenario):
        raise ScenarioError(f"scenario: expected a Scenario, got {type(scenario).__name__}")
    concrete = True
    for path, value, meta in _walk(scenario, "scenario"):
        if isinstance(value, ChuteModel):
            continue
        if not _concrete(value) or any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(value)):
            concrete = False
            continue
        _check_range(path, value, meta)
    counts = [("scenario.vehicle.body_stations", scenario.vehicle.body_stations),
              ("scenario.sim.sill_substeps", scenario.sim.sill_substeps)]
    if scenario.chute is not None:
        counts.append(("scenario.chute.riser_segments", scenario.chute.riser_segments))
    for path, value in counts:
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
            raise ScenarioError(f"{path} = {value!r}: expected a whole number (it fixes the program's loops)")
    _check_wake(scenario)
    _check_options(scenario)
    _check_carrier_mass(scenario)
    _check_slosh(scenario)
    v = scenario.vehicle
    if _all_concrete(v.cradle_aft_m, v.cradle_fwd_m, v.length_m):
        if not float(v.cradle_aft_m) < float(v.cradle_fwd_m) <= float(v.length_m):
            raise ScenarioError(
                f"scenario.vehicle.cradle_fwd_m = {float(v.cradle_fwd_m)!r} must lie in "
                f"(cradle_aft_m = {float(v.cradle_aft_m)!r}, length_m = {float(v.length_m)!r}]")
    if _all_concrete(v.aft_flare_length_m, v.length_m) and float(v.aft_flare_length_m) > float(v.length_m):
        raise ScenarioError(f"scenario.vehicle.aft_flare_length_m = {float(v.aft_flare_length_m)!r} is outside the "
                            f"allowed range [0, {float(v.length_m):g}] (the vehicle's length)")
    if _all_concrete(v.nose_length_m, v.length_m) and float(v.nose_length_m) > 0.5 * float(v.length_m):
        raise ScenarioError(f"scenario.vehicle.nose_length_m = {float(v.nose_length_m)!r} is outside "
                            f"the allowed range (0, {0.5 * float(v.length_m):g}] (half the length)")
    if _all_concrete(v.roll_gyration_m, v.pitch_gyration_m, v.mass_kg, v.length_m, v.diameter_m):
        m, r, L = float(v.mass_kg), 0.5 * float(v.diameter_m), float(v.length_m)
        k_r, k_p = float(v.roll_gyration_m), float(v.pitch_gyration_m)    # 0: the solid cylinder's
        i_roll = m * k_r * k_r if k_r > 0.0 else 0.5 * m * r * r
        i_pitch = m * k_p * k_p if k_p > 0.0 else m * (3.0 * r * r + L * L) / 12.0
        if i_roll > 2.0 * i_pitch * (1.0 + 1e-12):
            # a rigid body's principal moments obey I_1 <= I_2 + I_3 (the triangle inequality)
            k_max = math.sqrt(2.0 * i_pitch / float(v.mass_kg))
            raise ScenarioError(
                f"scenario.vehicle.roll_gyration_m = {float(v.roll_gyration_m)!r} is outside the allowed range "
                f"[0, {k_max:.4g}]: the roll inertia {i_roll:.4g} kg m^2 would exceed the sum of the two "
                f"transverse ones ({2.0 * i_pitch:.4g}), which no rigid body can have")
    h = scenario.hold
    if _all_concrete(v.lateral_offset_m, v.yaw_deg, v.length_m, v.diameter_m, h.width_m):
        reach = float(v.length_m) * math.sin(math.radians(float(v.yaw_deg)))
        lo = -0.5 * float(h.width_m) + 0.5 * float(v.diameter_m) - min(0.0, reach)
        hi = 0.5 * float(h.width_m) - 0.5 * float(v.diameter_m) - max(0.0, reach)
        if not lo <= float(v.lateral_offset_m) <= hi:
            raise ScenarioError(
                f"scenario.vehicle.lateral_offset_m = {float(v.lateral_offset_m)!r} is outside the allowed "
                f"range [{lo:.3g}, {hi:.3g}] for yaw_deg = {float(v.yaw_deg)!r}: the vehicle would start "
                f"inside a side wall of the {float(h.width_m):g} m hold")
    _check_fit(scenario)
    _check_support(scenario)
    try:
        rates = stable_rates(scenario)
    except (jax.errors.ConcretizationTypeError, jax.errors.TracerArrayConversionError):
        rates = None            # stiffness or masses are traced: checked where they were concrete
    if rates is not None:
        source, rate = max(rates.items(), key=lambda kv: kv[1])
        dt_max = OMEGA_DT_MAX / rate
        if scenario.sim.dt_s > dt_max:
            raise ScenarioError(
                f"scenario.sim.dt_s = {scenario.sim.dt_s!r} is outside the allowed range (0, {dt_max:.3g}] "
                f"set by scenario.{source} (an explicit step needs |lambda| dt <= {OMEGA_DT_MAX:g}; "
                f"this mode's rate is {rate:.4g} 1/s)")
    if scenario.sim.output_interval_s < scenario.sim.dt_s:
        raise ScenarioError(f"scenario.sim.output_interval_s = {scenario.sim.output_interval_s!r} is "
                            f"outside the allowed range [dt_s = {scenario.sim.dt_s!r}, 10]")
    return concrete


def _check_options(scenario):
    """The switches of the paper's future work (issue 29): booleans, and what each needs."""
    c = scenario.chute
    if c is not None:
        if not isinstance(c.in_wake, (bool, np.bool_)):
            raise ScenarioError(f"scenario.chute.in_wake = {c.in_wake!r}: expected true or false")
        if c.in_wake and c.model != ChuteModel.KIRCHHOFF:
            raise ScenarioError(f"scenario.chute.in_wake = True needs scenario.chute.model = 'kirchhoff' (a canopy "
                                f"with a position in the wake), got {c.model.value!r}")
        if c.riser_segments != 1 and c.model != ChuteModel.KIRCHHOFF:
            raise ScenarioError(f"scenario.chute.riser_segments = {c.riser_segments!r} needs scenario.chute.model = "
                                f"'kirchhoff' (a canopy to hang the line on), got {c.model.value!r}")
        if c.in_wake and scenario.aero is None:
            raise ScenarioError("scenario.chute.in_wake = True needs scenario.aero (the wake it flies in); "
                                "scenario.aero is None")


def _check_slosh(scenario):
    sl, v = scenario.slosh, scenario.vehicle
    if sl is None:
        return
    if scenario.carrier_motion is not None:
        raise ScenarioError("scenario.slosh with scenario.carrier_motion: not supported together yet (the slosh "
                            "masses take no moving-frame terms); set one of them to None")
    if isinstance(sl.tanks, (bool, np.bool_)) or not isinstance(sl.tanks, (int, np.integer)):
        raise ScenarioError(f"scenario.slosh.tanks = {sl.tanks!r}: expected a whole number (it fixes the state's size)")
    if not _all_concrete(sl.first_tank_from_nozzle_fraction, sl.tank_spacing_fraction, sl.tank_diameter_m,
                         sl.tank_length_m, sl.fill_fraction, sl.liquid_density_kgpm3, v.mass_kg):
        return
    last = float(sl.first_tank_from_nozzle_fraction) + (sl.tanks - 1) * float(sl.tank_spacing_fraction)
    if last > 1.0:
        raise ScenarioError(f"scenario.slosh.tank_spacing_fraction = {float(sl.tank_spacing_fraction)!r} puts tank "
                            f"{sl.tanks} at {last:.3g} of the length from the nozzle, past the nose (allowed up to 1)")
    liquid = sl.tanks * float(slosh.liquid_mass(sl))
    if not liquid < float(v.mass_kg):
        raise ScenarioError(f"scenario.slosh.fill_fraction = {float(sl.fill_fraction)!r} holds {liquid:.4g} kg of liquid "
                            f"in {sl.tanks} tanks, not less than scenario.vehicle.mass_kg = {float(v.mass_kg)!r}")


def _check_carrier_mass(scenario):
    ca, v = scenario.carrier, scenario.vehicle
    if scenario.carrier_motion is None or not _all_concrete(ca.mass_kg, v.mass_kg):
        return
    if not float(ca.mass_kg) > float(v.mass_kg):
        raise ScenarioError(f"scenario.carrier.mass_kg = {float(ca.mass_kg)!r} must exceed scenario.vehicle.mass_kg "
                            f"= {float(v.mass_kg)!r} with scenario.carrier_motion: it is the gross mass, load included")


def _check_wake(scenario):
    """A fitted wake: its arrays well formed, and a concrete carrier pitch inside its angles."""
    from ..physics.wake_field import FittedWake
    wake = None if scenario.aero is None else scenario.aero.wake
    if wake is None:
        return
    if not isinstance(wake, FittedWake):
        raise ScenarioError(f"scenario.aero.wake: expected None (analytic) or a FittedWake, got "
                            f"{type(wake).__name__}")
    shape = getattr(wake.coefficients, "shape", ())
    if len(shape) < 5 or shape[-1] != 3 or min(shape[-4:-1]) < 4:
        raise ScenarioError(f"scenario.aero.wake.coefficients has shape {shape}; expected (..., n_pitch, nx, "
                            "ny, nz, 3) with at least 4 nodes per axis")
    if _all_concrete(wake.pitch_deg, scenario.carrier.pitch_deg):
        angles = np.asarray(wake.pitch_deg, float).reshape(-1)
        pitch = np.asarray(scenario.carrier.pitch_deg, float)
        lo, hi = float(angles.min()), float(angles.max())
        if np.any((pitch < lo - 1e-9) | (pitch > hi + 1e-9)):
            bad = float(pitch.reshape(-1)[np.argmax(((pitch < lo) | (pitch > hi)).reshape(-1))])
            raise ScenarioError(f"scenario.carrier.pitch_deg = {bad!r} is outside the allowed range "
                                f"[{lo:g}, {hi:g}] of the fitted wake's angles ({wake.name or 'unnamed'})")


def _all_concrete(*xs):
    return all(_concrete(x) and not any(isinstance(l, jax.core.Tracer) for l in jax.tree_util.tree_leaves(x))
               for x in xs)
