"""`simulate`: one extraction from t = 0 to the end of the span, as a `Trajectory`."""
import dataclasses
from dataclasses import dataclass

import jax
import jax.numpy as jnp

from ..physics import frames
from ..physics.turbulence import dryden_gusts
from ..physics.wake_field import at_pitch
from ..physics.rotation import unrotate
from ..model.scenario import ChuteModel
from ..model.validation import validate
from .integrate import Running, integrate
from .options import options_or_default
from .state import initial_state


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Trajectory:
    """Saved samples, shape (n,) unless noted, from t = 0 every output interval.

    A run that went non-finite has `finite` False and NaN in every sample; `metrics` then
    reports NaN.
    """
    t_s: jax.Array
    pitch_deg: jax.Array              # vehicle axis above the horizon (unwrapped, vertical plane)
    pitch_rate_dps: jax.Array
    pallet_distance_m: jax.Array      # cradle travel aft along the floor
    separation_m: jax.Array           # vehicle CG to the sill
    ceiling_clearance_m: jax.Array    # smallest vehicle-ceiling gap; negative = strike
    altitude_m: jax.Array             # vehicle CG altitude
    riser_tension_n: jax.Array
    vehicle_position_m: jax.Array     # (n, 3) CG, carrier axes (origin on the sill)
    vehicle_quaternion: jax.Array     # (n, 4) body to carrier
    chute_position_m: jax.Array       # (n, 3) canopy, carrier axes (NaN without a 6-DOF canopy)
    running: Running                  # reductions that saw every step (SI, radians)
    finite: jax.Array                 # () bool
    carrier_state: jax.Array | None = None   # (n, 6) `physics.carrier_motion`'s state, or None: the
                                             # paper's carrier (speed, flight path, pitch, rate, integral, climb)
    slosh_state: jax.Array | None = None     # (n, tanks, 6) the slosh masses (`physics.slosh`), or None


def _grid(sim):
    k = max(1, int(round(sim.output_interval_s / sim.dt_s)))
    n = max(1, int(round(sim.duration_s / (k * sim.dt_s))))
    return n, k


def gust_table(scenario, key, n_steps):
    """Dryden gusts at every step boundary in carrier axes, shape (n_steps + 1, 3).

    The realisation's components (u along the flight path, v lateral, w vertical) lie along
    the world axes; zero intensity gives exact zeros, so calm air costs no accuracy."""
    tb = scenario.turbulence
    g = dryden_gusts(key, n_steps, scenario.sim.dt_s, scenario.carrier.speed_mps,
                     tb.intensity_mps, tb.scale_length_m)
    return unrotate(frames.carrier_to_world(scenario.carrier), g)


def for_flight(scenario):
    """The scenario as the step sees it: a fitted wake reduced once to the carrier's pitch."""
    if scenario.aero is None or scenario.aero.wake is None:
        return scenario
    wake = at_pitch(scenario.aero.wake, scenario.carrier.pitch_deg)
    return dataclasses.replace(scenario, aero=dataclasses.replace(scenario.aero, wake=wake))


def default_key():
    """The gust realisation `simulate` uses when none is given."""
    return jax.random.key(0)


def sqrt_segments(total):
    """The divisor of `total` nearest its square root: the segment count of least
    reverse-mode memory (a carry per segment plus one segment's steps)."""
    divisors = [d for d in range(1, total + 1) if total % d == 0]
    return min(divisors, key=lambda d: (abs(d - total ** 0.5), d))


def run_to_end(scenario, key, segments=None, axis_name=None, options=None):
    """The running reductions of one extraction, no saved samples (the Monte Carlo path).

    segments: None runs one scan; an integer s (dividing the step count) runs s checkpointed
    scans, so that reverse-mode differentiation stores s carries and one segment's steps
    instead of every step; "sqrt" takes the divisor nearest the square root of the step count
    (least memory: it then grows as the square root of the steps). The result is the same.
    axis_name: the name of the `vmap` axis this runs under, if any, for batch-wide contact
    gates (`sim.integrate.step`). options: an `Options` as in `sim.integrate.step` (None:
    the default)."""
    n, k = _grid(scenario.sim)
    dt = scenario.sim.dt_s
    scenario = for_flight(scenario)
    state0 = initial_state(scenario)
    total = n * k
    if segments == "sqrt":
        segments = sqrt_segments(total)
    outer = 1 if segments is None else int(segments)
    if total % outer:
        raise ValueError(f"segments = {segments}: must divide the {total} steps")
    run, _, _ = integrate(state0, scenario, outer, total // outer, dt, gust_table(scenario, key, total),
                          remat=segments is not None, save=False, axis_name=axis_name, options=options)
    return run


def _simulate(scenario, key, axis_name=None, calm=False, options=None):
    n, k = _grid(scenario.sim)
    dt = scenario.sim.dt_s
    scenario = for_flight(scenario)
    state0 = initial_state(scenario)
    gusts = None if calm else gust_table(scenario, key, n * k)   # calm: the table is exactly zero
    run, samples, first = integrate(state0, scenario, n, k, dt, gusts, axis_name=axis_name, options=options)
    return trajectory_of(run, samples, first, scenario, k * dt)


def trajectory_of(run, samples, first, scenario, interval_s):
    """The Trajectory from an integrator's running reductions, its saved samples and the
    first sample (state, observation, pitch, tension), NaN throughout if the run went
    non-finite; `interval_s` is the time between saved samples."""
    cat = lambda a, b: jnp.concatenate([jnp.asarray(a)[None], b], axis=0)
    states, obs, pitch, tension = jax.tree_util.tree_map(cat, first, samples)
    n = pitch.shape[0] - 1
    t = jnp.arange(n + 1) * interval_s
    has_canopy = scenario.chute is not None and scenario.chute.model == ChuteModel.KIRCHHOFF
    chute_pos = states.chute.position_m if has_canopy else jnp.full((n + 1, 3), jnp.nan)
    bad = ~run.finite
    mask = lambda x: jnp.where(bad, jnp.nan, x)
    return Trajectory(
        t_s=t, pitch_deg=mask(jnp.rad2deg(pitch)), pitch_rate_dps=mask(jnp.rad2deg(obs.pitch_rate_radps)),
        pallet_distance_m=mask(obs.pallet_distance_m), separation_m=mask(obs.separation_m),
        ceiling_clearance_m=mask(obs.ceiling_clearance_m), altitude_m=mask(obs.altitude_m),
        riser_tension_n=mask(tension), vehicle_position_m=mask(states.vehicle.position_m),
        vehicle_quaternion=mask(states.vehicle.quaternion), chute_position_m=mask(chute_pos),
        running=run, finite=run.finite,
        carrier_state=None if states.carrier is None else mask(states.carrier),
        slosh_state=None if states.slosh is None else mask(states.slosh))


# jax's own cache, keyed on (axis_name, calm, options) and the scenario's structure
_simulate_jit = jax.jit(_simulate, static_argnums=(2, 3, 4))


def _calm(scenario):
    """True where the turbulence intensity is a concrete zero: the program then leaves out the
    gust generator (a tenth of its compilation), whose output would be exactly zero."""
    x = scenario.turbulence.intensity_mps
    if isinstance(x, jax.core.Tracer):
        return False
    try:
        return float(x) == 0.0
    except TypeError:         # an array of several values (a batch of scenarios)
        return False


def simulate(scenario, key=None, axis_name=None, options=None) -> "Trajectory":
    """Simulate one extraction. Concrete fields are validated first (errors name the field,
    its value and the allowed range); traced fields (under jit, vmap, grad) pass through.

    `key` (a `jax.random.key`) draws the turbulence realisation when
    `scenario.turbulence.intensity_mps` > 0; None takes `default_key()`.

    axis_name: under `jax.vmap(..., axis_name=name)`, that name: each step then decides for
    the whole batch whether contact needs evaluating, and a batch that has left the hold skips
    it, and a sub-step on the sill runs only where a member needs it (`integrate.advance`).
    Without it a vmapped step evaluates both contact branches and all `sim.sill_substeps`
    sub-steps for every member, at several times the cost. The results are the same.

    options: an `Options` (how the program is compiled; None: the default)."""
    validate(scenario)
    opts = options_or_default(options)
    return _simulate_jit(scenario, default_key() if key is None else key, axis_name, _calm(scenario), opts)
