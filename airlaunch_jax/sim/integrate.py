"""Fixed-step RK4 in `lax.scan`, outputs saved every k steps, metrics reduced every step.

Classic RK4 (e.g. Hairer, Norsett and Wanner, Solving ODEs I, II.1): fourth order, and with
the stiffest modes bounded by validation (omega dt <= 1) inside its stability limit
(|omega dt| < 2.8). The quaternions are renormalised after each step.

While a rail's end is on the sill the step is taken as `sim.sill_substeps` RK4 sub-steps
(`advance`): the sill's support changes there over millimetres of travel.

The running reductions see every step: crossing times are located by linear interpolation
inside the step where a signal changes sign, so they vary continuously with the parameters
(differentiable almost everywhere).
"""
import dataclasses
from dataclasses import dataclass

import jax
import jax.numpy as jnp

from ..physics import contact
from ..physics.contact import Gate
from ..physics import rotation
from ..physics.rotation import quat_normalize
from .dynamics import derivatives, relative_frame, riser_tension
from .observe import Observables, observe
from .options import options_or_default
from .state import BodyState, State


def _axpy(a, x, y):
    return jax.tree_util.tree_map(lambda xi, yi: yi + a * xi, x, y)


# Loops whose carries start as constants. Under `jax.vmap` and `jax.jvp`, `lax.scan` (and the
# `fori_loop` of the stages) finds which carries are batched, or have non-zero tangents, by a
# fixpoint: it transforms its whole body again for every round in which a carry that started
# unbatched (a zero, a False) comes out batched, and the loops nest three deep (samples, steps,
# stages). Starting such carries from an exact zero that depends on the inputs makes the first
# round the last. It changes no value (x - (+0) = x; a non-finite input gives +0 too); it takes
# the trace of a forward-mode Jacobian of a vmapped flight from 10 rounds of the body to 2, and
# XLA's compile time stayed as it was (benchmarks/RESULTS.md, "Tracing").
def _exact_zero(tree, dtype):
    """+0 of `dtype` that depends on every floating leaf of `tree` (batched where one is, with
    a tangent where one has). Each term is +0 or -0, and +0 + (-0) = +0, so the sum stays +0.
    The leaves go into one vector and one sum. With a sum per leaf, XLA's optimised program of
    `simulate` held 1,055 is-finite tests and 36,601 lines, against 13 and 31,421 now."""
    parts = [jnp.ravel(leaf).astype(dtype) for leaf in map(jnp.asarray, jax.tree_util.tree_leaves(tree))
             if jnp.issubdtype(leaf.dtype, jnp.floating)]
    zero = jnp.zeros((), dtype)
    if not parts:
        return zero
    v = jnp.concatenate(parts)
    return zero + jnp.sum(jnp.where(jnp.isfinite(v), v, 0) * 0)


def _like_inputs(tree, zero):
    """`tree` with the +0 `zero` subtracted from its floating leaves (x - (+0) is x for every x,
    -0 and NaN included, where x + 0 would turn -0 into +0) and or-ed into its boolean ones."""
    def one(leaf):
        if jnp.issubdtype(leaf.dtype, jnp.floating):
            return leaf - zero.astype(leaf.dtype)
        if leaf.dtype == jnp.bool_:
            return leaf | (zero != 0)
        return leaf
    return jax.tree_util.tree_map(one, tree)


# classic RK4 tableau: stage i evaluates at t + C[i] dt from y + A[i] dt k_{i-1}, weights B
_RK4_A = (0.0, 0.5, 0.5, 1.0)
_RK4_B = (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0)
_RK4_C = (0.0, 0.5, 0.5, 1.0)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class StepInfo:
    """What one step saw besides the new state: from its first stage (the state at t)."""
    tension_n: jax.Array       # riser tension at t
    gate: Gate                 # contact groups evaluated in this step


def step(state, t, dt, initial_pos, scenario, gusts=None, axis_name=None, contact_gate=None, options=None):
    """One RK4 step of the equations of motion from t to t + dt: (new state, `StepInfo`).

    `gusts` = (gust at t, gust at t + dt) in carrier axes, or None for calm air, linearly
    interpolated at the midpoint stages. `scenario` as the flight sees it (`for_flight`).

    Contact: `contact.contact_gate` decides once, from the state at t, which contact groups can
    act anywhere in the step; the others are skipped (they are exactly zero). Under `jax.vmap`
    with `axis_name` naming the mapped axis, the decision is taken over the whole batch
    (a group runs if any member needs it), so the skip remains a branch instead of a select
    of both sides; a member's result is the same either way. `contact_gate`: a `Gate` to use
    instead (Python bools fix the program: `Gate(True, True)` evaluates all contact).

    The four stages run as a loop over one traced evaluation of the equations of motion
    (`lax.fori_loop` over the tableau), so the step's program holds the model once, not
    four times (twice in all: with and without contact); the tension comes from the first
    stage. `options` (an `Options`; None: the default) says how the step is compiled: the
    stages in line or in a loop ("auto" is the loop here; a program builder resolves it), how
    contact is skipped, and how small vectors are assembled.
    Under `jax.vmap` without `axis_name` both branches run for every member."""
    opts = options_or_default(options)
    if gusts is None:
        z = jnp.zeros(3, dtype=state.vehicle.position_m.dtype)
        gusts = (z, z)
    g0, g1 = gusts
    a = jnp.asarray(_RK4_A, dtype=g0.dtype)
    b = jnp.asarray(_RK4_B, dtype=g0.dtype)
    c = jnp.asarray(_RK4_C, dtype=g0.dtype)
    vs = state.vehicle
    rot, omega_c = relative_frame(state, scenario)
    if contact_gate is not None:
        gate = contact_gate
    else:
        gate = contact.contact_gate(vs.position_m, rot, vs.velocity_mps, omega_c, scenario.vehicle,
                                    scenario.hold, dt)
    if axis_name is not None and contact_gate is None:
        gate = Gate(*(jax.lax.pmax(g.astype(jnp.int32), axis_name) > 0 for g in gate))

    def stages(gate_used):
        def stage(i, carry):
            acc, k_prev, tension = carry
            y = _axpy(a[i] * dt, k_prev, state)
            g = g0 + c[i] * (g1 - g0)
            k, tension_i = derivatives(y, t + c[i] * dt, initial_pos, scenario, g, gate_used)
            acc = jax.tree_util.tree_map(lambda s_, k_: s_ + b[i] * k_, acc, k)
            return acc, k, jnp.where(i == 0, tension_i, tension)
        # zeros that follow the state's batching and tangents (`_exact_zero`); one scalar of it
        z = _exact_zero(state.vehicle.position_m[0], g0.dtype)
        zeros = jax.tree_util.tree_map(lambda s_: jnp.zeros_like(s_) + z.astype(s_.dtype), state)
        incr, _, tension = jax.lax.fori_loop(0, 4, stage, (zeros, zeros, z.astype(g0.dtype)),
                                             unroll=opts.unrolled())
        return incr, tension
    # a step clear of the hold traces no contact at all; inside, each group has its own branch
    # (contact_branches "groups"), or all groups run ("step"), or nothing branches ("none")
    with rotation.vector_form(opts.vector_form):
        if all(isinstance(g, bool) for g in gate):
            incr, tension = stages(gate)
        elif opts.contact_branches == "none":
            incr, tension = stages(Gate(True, True))
        else:
            inside = gate if opts.contact_branches == "groups" else Gate(True, True)
            incr, tension = jax.lax.cond(gate.cradle | gate.skin, lambda: stages(inside),
                                         lambda: stages(Gate(False, False)))
    new = jax.tree_util.tree_map(lambda s_, d: s_ + dt * d, state, incr)
    return _renormalise(new), StepInfo(tension, Gate(*(jnp.asarray(g) for g in gate)))


def rk4_step(state, t, dt, initial_pos, scenario, gusts=None, axis_name=None, options=None):
    """The new state of `step` alone."""
    return step(state, t, dt, initial_pos, scenario, gusts, axis_name, options=options)[0]


def advance(state, t, dt, initial_pos, scenario, gusts=None, axis_name=None, options=None, substeps=1):
    """One step of the flight from t to t + dt: `rk4_step`, or, while a rail's end is on the
    sill (`contact.rail_end_on_sill`), `substeps` RK4 steps of dt / substeps.

    Why: the skid tip rolls through the sill contact's onset band, a couple of millimetres,
    within one or two 10 ms steps, and its C1 blends act on RK4 like kinks there. The error
    they leave changes as the exit slides along the step grid, a ripple of period one step in
    every metric after exit whose slope the derivative returned (docs/physics.md, section 12,
    "Gradient fidelity"). Sub-steps resolve that phase, a few tens of steps, in time.

    How: one loop of `substeps` iterations around one traced RK4 step (so the program holds
    the model once, as `step` does), of length dt / substeps when the phase is on, else of
    dt in the first iteration with the others skipped (`lax.cond`). The choice is each
    member's own, from its state at t, so a flight is the same alone or in any batch. Under
    `jax.vmap` with `axis_name`, an iteration runs where any member needs it, the others
    keeping their state (a select); without it every iteration runs for every member, which
    costs `substeps` steps a step. Gusts are interpolated linearly across the sub-steps."""
    if substeps == 1:
        return rk4_step(state, t, dt, initial_pos, scenario, gusts, axis_name, options)
    if gusts is None:
        z = jnp.zeros(3, dtype=state.vehicle.position_m.dtype)
        gusts = (z, z)
    g0, g1 = gusts
    vs = state.vehicle
    rot, omega_c = relative_frame(state, scenario)
    fine = contact.rail_end_on_sill(vs.position_m, rot, vs.velocity_mps, omega_c, scenario.vehicle,
                                    scenario.hold, dt)
    runs = jnp.where(fine, substeps, 1)                   # iterations that step
    frac = 1.0 / runs.astype(g0.dtype)

    def one(j, st):
        active = j < runs
        anyone = active if axis_name is None else jax.lax.pmax(active.astype(jnp.int32), axis_name) > 0
        a, b = j * frac, (j + 1) * frac
        h = jnp.where(active, dt * frac, 0.0)            # a member at rest here steps by zero

        def go(st_):
            new = rk4_step(st_, t + j * dt * frac, h, initial_pos, scenario,
                           (g0 + a * (g1 - g0), g0 + b * (g1 - g0)), axis_name, options)
            return jax.tree_util.tree_map(lambda n, o: jnp.where(active, n, o), new, st_)
        return jax.lax.cond(anyone, go, lambda st_: st_, st)
    return jax.lax.fori_loop(0, substeps, one, state)


def _renormalise(state):
    def fix(b):
        if b is None:
            return None
        return BodyState(b.position_m, quat_normalize(b.quaternion), b.velocity_mps, b.angular_velocity_radps)
    return State(fix(state.vehicle), fix(state.chute), state.carrier, state.riser, state.slosh)


def _wrap(a):
    return jnp.arctan2(jnp.sin(a), jnp.cos(a))


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Running:
    """Reductions carried through the scan (SI units, radians)."""
    t_s: jax.Array
    pitch_rad: jax.Array            # unwrapped
    pitch_rate_radps: jax.Array
    front_x_m: jax.Array
    exited: jax.Array
    exit_time_s: jax.Array
    ignited: jax.Array
    ignition_time_s: jax.Array
    ignition_pitch_rad: jax.Array
    ignition_pitch_rate_radps: jax.Array
    ignition_altitude_m: jax.Array
    ignition_separation_m: jax.Array
    altitude_m: jax.Array
    climb_rate_mps: jax.Array          # the last step's altitude and separation rates, for the
    separation_m: jax.Array            # cubic through the ignition step (`update_running`)
    separation_rate_mps: jax.Array
    max_pitch_rad: jax.Array
    max_pitch_rate_radps: jax.Array
    pitch_rate_before_radps: jax.Array  # the rate a step before the last, for the parabola through a peak
    min_ceiling_clearance_m: jax.Array
    clearance_m: jax.Array             # the last two steps' ceiling clearance, for the parabola
    clearance_before_m: jax.Array      # through a local minimum (`update_running`)
    max_penetration_ratio: jax.Array   # `physics.penetration.worst_ratio` over the steps
    finite: jax.Array


def start_running(obs: Observables) -> Running:
    f = jnp.zeros_like(obs.pitch_raw_rad)
    return Running(
        t_s=f, pitch_rad=obs.pitch_raw_rad, pitch_rate_radps=obs.pitch_rate_radps,
        front_x_m=obs.cradle_front_x_m, exited=jnp.array(False), exit_time_s=f + jnp.nan,
        ignited=jnp.array(False), ignition_time_s=f, ignition_pitch_rad=f,
        ignition_pitch_rate_radps=f, ignition_altitude_m=f, ignition_separation_m=f,
        altitude_m=obs.altitude_m, climb_rate_mps=obs.climb_rate_mps,
        separation_m=obs.separation_m, separation_rate_mps=obs.separation_rate_mps,
        max_pitch_rad=obs.pitch_raw_rad, max_pitch_rate_radps=obs.pitch_rate_radps,
        pitch_rate_before_radps=obs.pitch_rate_radps, min_ceiling_clearance_m=obs.ceiling_clearance_m, clearance_m=obs.ceiling_clearance_m,
        clearance_before_m=obs.ceiling_clearance_m, max_penetration_ratio=obs.penetration_ratio,
        finite=jnp.array(True))


def _lerp(a, b, frac):
    return a + frac * (b - a)


def hermite_peak(p0, p1, w0, w1, h):
    """Where in a step of length h the cubic Hermite interpolant of a quantity (values p0, p1,
    rates w0 > 0 >= w1 at its ends) peaks: (fraction s of the step, value there, and the
    cubic's rate there: zero up to rounding).

    The peak of the cubic, O(h^4) accurate, not that of the straight line between the ends:
    the line's peak lies a fraction of h^2 p'' below it, by an amount that changes as the peak
    moves along the step grid, which made every peak metric a ripple of period one step in any
    input (issue 26). The cubic's derivative a s^2 + b s + c (c = h w0 > 0, and a + b + c = h w1
    <= 0) has exactly one root in [0, 1], s = 2c / (-b + sqrt(b^2 - 4ac)), the form that stays
    exact as a -> 0 (Press et al., Numerical Recipes, 3rd ed., section 5.6)."""
    hw0, hw1, d = h * w0, h * w1, p1 - p0
    a = 3.0 * (hw0 + hw1) - 6.0 * d
    b = 6.0 * d - 4.0 * hw0 - 2.0 * hw1
    disc = b * b - 4.0 * a * hw0
    root = jnp.sqrt(jnp.where(disc > 0.0, disc, 1.0)) * (disc > 0.0)
    den = root - b
    s = jnp.clip(2.0 * hw0 / jnp.where(den > 0.0, den, 1.0), 0.0, 1.0)
    return s, hermite(p0, p1, hw0, hw1, s), ((a * s + b) * s + hw0) / h


def hermite(p0, p1, hw0, hw1, s):
    """The cubic Hermite interpolant at fraction s of a step, from the values p0, p1 at its ends
    and the rates times the step's length, hw0 and hw1 (e.g. Burden & Faires, Numerical
    Analysis, 9th ed., section 3.4). Exact for cubics, and C1 from one step to the next: a
    quantity read at an event inside a step (`update_running`) then has a continuous
    derivative as the event crosses a step's end, where the straight line between the ends
    breaks its slope by the quantity's second derivative times the step."""
    return (p0 * (1.0 + 2.0 * s) * (1.0 - s) ** 2 + hw0 * s * (1.0 - s) ** 2
            + p1 * s * s * (3.0 - 2.0 * s) - hw1 * s * s * (1.0 - s))


def parabola_minimum(f0, f1, f2):
    """The minimum of the parabola through three equally spaced samples whose middle one is
    the least: f1 - (f2 - f0)^2 / (8 (f0 - 2 f1 + f2)), never below f1 by more than an eighth
    of the curvature term (so it stays finite when the samples are flat)."""
    curv = f0 - 2.0 * f1 + f2
    return f1 - (f2 - f0) ** 2 / (8.0 * jnp.where(curv > 0.0, curv, 1.0)) * (curv > 0.0)


def update_running(r: Running, obs: Observables, t, state) -> Running:
    pitch = r.pitch_rad + _wrap(obs.pitch_raw_rad - r.pitch_rad)
    rate = obs.pitch_rate_radps
    dt = t - r.t_s
    # exit: the cradle's forward end passes the sill
    crossing = (r.front_x_m > 0.0) & (obs.cradle_front_x_m <= 0.0) & ~r.exited
    frac_e = r.front_x_m / jnp.where(crossing, r.front_x_m - obs.cradle_front_x_m, 1.0)
    exit_time = jnp.where(crossing, r.t_s + frac_e * dt, r.exit_time_s)
    exited = r.exited | crossing
    # ignition: first pitch peak after exit, pitch rate falling through zero; the peak located
    # on the cubic Hermite interpolant of the pitch through the step (`hermite_peak`)
    local_max = (r.pitch_rate_radps > 0.0) & (rate <= 0.0)
    peak = r.exited & local_max & ~r.ignited
    frac, peak_pitch, peak_rate = hermite_peak(r.pitch_rad, pitch, r.pitch_rate_radps, rate, dt)
    pick = lambda new, old: jnp.where(peak, new, old)
    # the least ceiling clearance: the samples, and the parabola through a local minimum
    c0, c1, c2 = r.clearance_before_m, r.clearance_m, obs.ceiling_clearance_m
    dip = jnp.where((c1 <= c0) & (c1 < c2), parabola_minimum(c0, c1, c2), c2)
    # the greatest pitch rate: the samples, and the parabola through a local maximum (as the
    # clearance: a sampled maximum's slope breaks each time the peak crosses a step)
    q0, q1 = r.pitch_rate_before_radps, r.pitch_rate_radps
    crest = jnp.where((q1 > q0) & (q1 >= rate), -parabola_minimum(-q0, -q1, -rate), rate)
    finite = r.finite & jnp.all(jnp.array([jnp.all(jnp.isfinite(x)) for x in jax.tree_util.tree_leaves(state)]))
    return Running(
        t_s=t, pitch_rad=pitch, pitch_rate_radps=rate, front_x_m=obs.cradle_front_x_m,
        exited=exited, exit_time_s=exit_time, ignited=r.ignited | peak,
        ignition_time_s=pick(_lerp(r.t_s, t, frac), r.ignition_time_s),
        ignition_pitch_rad=pick(peak_pitch, r.ignition_pitch_rad),
        ignition_pitch_rate_radps=pick(peak_rate, r.ignition_pitch_rate_radps),
        ignition_altitude_m=pick(hermite(r.altitude_m, obs.altitude_m, dt * r.climb_rate_mps,
                                         dt * obs.climb_rate_mps, frac), r.ignition_altitude_m),
        ignition_separation_m=pick(hermite(r.separation_m, obs.separation_m, dt * r.separation_rate_mps,
                                           dt * obs.separation_rate_mps, frac), r.ignition_separation_m),
        altitude_m=obs.altitude_m, climb_rate_mps=obs.climb_rate_mps,
        separation_m=obs.separation_m, separation_rate_mps=obs.separation_rate_mps,
        max_pitch_rad=jnp.maximum(r.max_pitch_rad, jnp.where(local_max, jnp.maximum(peak_pitch, pitch), pitch)),
        max_pitch_rate_radps=jnp.maximum(r.max_pitch_rate_radps, jnp.maximum(crest, rate)),
        pitch_rate_before_radps=q1,
        min_ceiling_clearance_m=jnp.minimum(r.min_ceiling_clearance_m, jnp.minimum(dip, c2)),
        clearance_m=c2, clearance_before_m=c1,
        max_penetration_ratio=jnp.maximum(r.max_penetration_ratio, obs.penetration_ratio),
        finite=finite)


def integrate(state0, scenario, n_samples, steps_per_sample, dt, gusts=None, remat=False, save=True,
              axis_name=None, options=None):
    """Run n_samples * steps_per_sample RK4 steps; return the final running reductions, the
    saved (state, observables, unwrapped pitch, tension) samples at t = dt * k * i, i >= 1,
    and the same at t = 0 (both None with save=False: metrics only).

    `gusts`: atmospheric gusts in carrier axes at every step's start and end, shape
    (n_samples * steps_per_sample + 1, 3), or None for calm air. remat: checkpoint each
    sample's scan (`jax.checkpoint`), so reverse mode recomputes its steps instead of storing
    them (n_samples ~ sqrt(steps) makes its memory grow as the square root of the steps).
    axis_name: the name of an enclosing `vmap` axis, for batch-wide contact gates (`step`).
    options: as in `step` (and `Options.step_unroll` for the step loop). Each step is an
    `advance`, with `scenario.sim.sill_substeps` sub-steps while a rail's end is on the sill.

    The equations of motion are traced once (inside `step`); the saved tension comes from the
    riser alone (`riser_tension`)."""
    opts = options_or_default(options)
    substeps = scenario.sim.sill_substeps
    initial_pos = state0.vehicle.position_m
    obs0 = observe(state0, initial_pos, scenario)
    run0 = start_running(obs0)
    if gusts is None:
        gusts = jnp.zeros((n_samples * steps_per_sample + 1, 3), dtype=initial_pos.dtype)
    # One gust series is scanned, the gust at each step's end; the one at its start is the
    # previous step's end, carried, not a second slice of the table (on an H100 the two slices
    # were 28.8 of 43.3 kB a sample; on the CPU the memory is the same either way:
    # benchmarks/RESULTS.md, "Smaller programs").
    g_end = gusts[1:].reshape((n_samples, steps_per_sample, 3))

    def one_step(carry, g1):
        state, run, _, i, g0 = carry
        t = i * dt
        state = advance(state, t, dt, initial_pos, scenario, (g0, g1), axis_name, opts, substeps)
        obs = observe(state, initial_pos, scenario)
        run = update_running(run, obs, (i + 1) * dt, state)
        return (state, run, obs, i + 1, g1), None

    def one_sample(carry, g):
        carry, _ = jax.lax.scan(one_step, carry, g, length=steps_per_sample, unroll=opts.step_unroll)
        if not save:
            return carry, None
        state, run, obs, i, g_last = carry   # obs: already computed for this state by the last step
        return carry, (state, obs, run.pitch_rad, riser_tension(state, i * dt, scenario, g_last))

    # every carry but the clock and the step count starts as a function of the inputs (`_exact_zero`)
    zero = _exact_zero((state0, scenario, gusts), initial_pos.dtype)
    state_r, run_r, obs_r, g_first = _like_inputs((state0, dataclasses.replace(run0, t_s=None), obs0,
                                                   gusts[0]), zero)
    carry0 = (state_r, dataclasses.replace(run_r, t_s=run0.t_s), obs_r, jnp.zeros((), dtype=jnp.int32),
              g_first)
    body = jax.checkpoint(one_sample) if remat else one_sample
    (state, run, _, _, _), samples = jax.lax.scan(body, carry0, g_end, length=n_samples)
    if not save:
        return run, None, None
    tension0 = riser_tension(state0, 0.0, scenario, gusts[0])
    return run, samples, (state0, obs0, run0.pitch_rad, tension0)
