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
from ..physics import parachute, vehicle_body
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


OMEGA_DT_MAX = 1.0   # RK4 is stable to |omega dt| = 2.83 on the imaginary axis; keep a margin


def stable_dt(scenario):
    """Largest time step (s) with omega * dt <= OMEGA_DT_MAX for the stiffest modes we know:
    the vehicle heaving and pitching on its floor support (bounded by the sum of the squared
    uncoupled rates), on the sill (a spring at the far end of a rail acts on the effective mass
    1 / (1/m + d^2/I)), the skin on a wall at every station, friction below
    its creep speed (a viscous rate mu g / v_creep), the canopy bouncing on the riser, and the
    canopy swinging about its confluence point under the steady pull q CA."""
    v, hold = scenario.vehicle, scenario.hold
    f = lambda x: np.asarray(x, dtype=float)    # batched concrete fields: take the worst case
    m = f(v.mass_kg)
    x_aft, x_fwd, _, z_rail = (f(x) for x in vehicle_body.rail_ends(v))
    i_pitch = f(vehicle_body.inertia_diag(v)[1])
    lever2 = np.maximum(x_aft ** 2, x_fwd ** 2) + z_rail ** 2
    inv_mass = 1.0 / m + lever2 / i_pitch        # at a rail end, the worst point
    length, centre = x_fwd - x_aft, 0.5 * (x_aft + x_fwd)
    k_floor = 2.0 * f(hold.floor_stiffness_npm2)          # both rails, per metre
    heave, pitch = k_floor * length / m, k_floor * (length ** 3 / 12.0 + length * centre ** 2) / i_pitch
    omegas = [np.max(np.sqrt(heave + pitch)),             # bound on the coupled heave-pitch pair
              np.max(np.sqrt(2.0 * f(hold.sill_stiffness_npm) * inv_mass)),
              np.max(np.sqrt(v.body_stations * f(hold.contact_stiffness_npm) / m)),
              np.max(f(hold.side_friction_coefficient) * G0_MPS2 / f(hold.friction_slip_mps)),
              np.max(f(hold.friction_coefficient) * G0_MPS2 / f(hold.rolling_slip_mps))]
    if scenario.chute is not None and scenario.chute.model == ChuteModel.KIRCHHOFF:
        c, carrier = scenario.chute, scenario.carrier
        omegas.append(np.max(np.sqrt(f(riser_stiffness(c)) / f(c.mass_kg))))
        q = 0.5 * f(density(carrier.altitude_m)) * f(carrier.speed_mps) ** 2
        swing = q * f(c.drag_area_m2) * f(parachute.line_length(c))
        omegas.append(np.max(np.sqrt(swing / f(parachute.inertia_diag(c)[1]))))
    return OMEGA_DT_MAX / max(omegas)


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
    _check_wake(scenario)
    v = scenario.vehicle
    if _all_concrete(v.cradle_aft_m, v.cradle_fwd_m, v.length_m):
        if not float(v.cradle_aft_m) < float(v.cradle_fwd_m) <= float(v.length_m):
            raise ScenarioError(
                f"scenario.vehicle.cradle_fwd_m = {float(v.cradle_fwd_m)!r} must lie in "
                f"(cradle_aft_m = {float(v.cradle_aft_m)!r}, length_m = {float(v.length_m)!r}]")
    if _all_concrete(v.nose_length_m, v.length_m) and float(v.nose_length_m) > 0.5 * float(v.length_m):
        raise ScenarioError(f"scenario.vehicle.nose_length_m = {float(v.nose_length_m)!r} is outside "
                            f"the allowed range (0, {0.5 * float(v.length_m):g}] (half the length)")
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
    try:
        dt_max = stable_dt(scenario)
    except (jax.errors.ConcretizationTypeError, jax.errors.TracerArrayConversionError):
        dt_max = None           # stiffness or masses are traced: checked where they were concrete
    if dt_max is not None and scenario.sim.dt_s > dt_max:
        raise ScenarioError(
            f"scenario.sim.dt_s = {scenario.sim.dt_s!r} is outside the allowed range (0, {dt_max:.3g}] "
            f"set by the contact, riser and canopy stiffness (omega * dt <= {OMEGA_DT_MAX:g})")
    if scenario.sim.output_interval_s < scenario.sim.dt_s:
        raise ScenarioError(f"scenario.sim.output_interval_s = {scenario.sim.output_interval_s!r} is "
                            f"outside the allowed range [dt_s = {scenario.sim.dt_s!r}, 10]")
    return concrete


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
