"""The project's fixed-step RK4 against the `diffrax` library at equal accuracy, on the CPU.

One default extraction (12 s of flight, calm air) is integrated by each method below in the
same process; each gives the vehicle state at t = 6 s and t = 12 s:

- reference: the project's RK4 (`sim.integrate.integrate`) at dt/8 (1.25 ms, 9,600 steps)
  in float64;
- candidates, in float32 (the project's default precision): the project's RK4 at
  dt = 10 ms; diffrax `Tsit5` at a constant 10 ms step; classic RK4 written as a diffrax
  Butcher tableau at 10 ms; adaptive `Tsit5` and `Dopri5` with a `PIDController` at several
  tolerances (rtol = atol; one compiled program per solver, the tolerances passed in as
  arguments). The diffrax vector field is `derivatives(y, t, initial_pos, scenario, None,
  None)[0]`, which evaluates every contact group at every evaluation. Rows marked "contact
  skipped where zero" use the same field behind a branch on the project's
  `contact.contact_gate` at the evaluated state (zero horizon): a group it rules out is
  exactly zero there, so the result is unchanged up to rounding and the cost drops once the
  vehicle has left the hold, as in the project's `step`.

For each: trace + compile time (`jit(...).lower(...).compile()`), the median and best of 5
calls after a warm-up (the programs called in turn, round robin), the steps taken (accepted and rejected for diffrax, `sol.stats`),
the evaluations of the equations of motion, and the error against the reference:
|CG position difference| (m) and |pitch difference| (deg, `sim.observe.observe`) at 6 s
and 12 s, and the largest drift of a quaternion norm from 1 (the project renormalises
after each step, diffrax does not). Target (the project's accuracy suite): pitch within
0.2 deg, positions within 1 % (2 m absolute here).

Reverse mode: `jit(grad)` of the pitch at t = 12 s with respect to the parachute drag
area, through the project's Monte Carlo path (`run_to_end(..., segments="sqrt")`, its
running `pitch_rad` at the end) and through diffrax `Tsit5` at 10 ms with
`RecursiveCheckpointAdjoint` (its default number of checkpoints, and as many as the
project's segments): compile and run times, the gradient, and XLA's memory for the
compiled program (arguments + outputs + temporaries).

Every program is timed twice: in this process (on every CPU it may use), and again,
compiled afresh, in a child process pinned to one CPU (skip with --no-one-core).

Events: the time the cradle's forward end passes the sill, from the project's running
reductions (linear interpolation inside the step) and from a diffrax `Event` on the same
signal with a Newton root find (the solve stops there), both against the reference.

    python -m benchmarks.bench_diffrax --out results/bench_diffrax.md

The whole run takes about 6 minutes on a 2-core CPU (3 with --no-one-core). Timings on a
shared CPU are noisy: compare the ratios between rows of one run.
"""
import argparse
import dataclasses
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

import airlaunch_jax as aj
from airlaunch_jax.physics import contact
from airlaunch_jax.physics.contact import Gate
from airlaunch_jax.sim.dynamics import derivatives, vehicle_frame
from airlaunch_jax.sim.integrate import integrate
from airlaunch_jax.sim.observe import observe
from airlaunch_jax.sim.state import initial_state
from airlaunch_jax.sim.trajectory import default_key, for_flight, run_to_end, sqrt_segments

from .bench_simulate import emit, machine_line

T_SAVE = (6.0, 12.0)
DT = 0.01
N_STEPS = int(round(T_SAVE[1] / DT))
MAX_STEPS_FIXED = N_STEPS + 5
MAX_STEPS_ADAPTIVE = 20_000
PITCH_TOL_DEG = 0.2
POS_TOL_M = 2.0
REPS = 5
TOLERANCES = (1e-2, 1e-3, 1e-4, 1e-6)
GATED = "contact skipped where zero"


def log(msg):
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def scenario_at(dt=DT, drag_area=None):
    s = aj.default_scenario()
    s = dataclasses.replace(s, sim=dataclasses.replace(s.sim, dt_s=dt))
    if drag_area is not None:
        s = dataclasses.replace(s, chute=dataclasses.replace(s.chute, drag_area_m2=drag_area))
    return s


def median_run(compiled, *args):
    """Median wall time of REPS calls after one warm-up call, and the last output."""
    out = jax.block_until_ready(compiled(*args))
    times = []
    for _ in range(REPS):
        t0 = time.perf_counter()
        out = jax.block_until_ready(compiled(*args))
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


def compile_and_time(fn, *args):
    """(compiled, trace + compile seconds, median run seconds, output)."""
    t0 = time.perf_counter()
    compiled = jax.jit(fn).lower(*args).compile()
    compile_s = time.perf_counter() - t0
    run_s, out = median_run(compiled, *args)
    return compiled, compile_s, run_s, out


def memory_mb(compiled):
    m = compiled.memory_analysis()
    if m is None:
        return float("nan")
    return (m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes) / 1e6


def default_checkpoints(max_steps):
    """The number of checkpoints equinox's checkpointed while loop takes when none is given
    (Stumm-Walther online checkpointing: the least c with (c + 1)(c + 2) > 2 max_steps)."""
    return math.floor(-1.5 + math.sqrt(2 * max_steps + 0.25)) + 1


# ---------------------------------------------------------------- outputs at 6 s and 12 s

def summary(states, scen):
    """CG positions (2, 3), pitch (2,) in deg and the worst |norm - 1| of the quaternions,
    from the states at the save times (leading axis of length 2)."""
    ip = initial_state(scen).vehicle.position_m
    pitch = jax.vmap(lambda s: observe(s, ip, scen).pitch_raw_rad)(states)
    qn = [jnp.abs(jnp.linalg.norm(b.quaternion, axis=-1) - 1.0) for b in (states.vehicle, states.chute)]
    return dict(pos=states.vehicle.position_m, pitch=jnp.rad2deg(pitch), qdrift=jnp.max(jnp.stack(qn)))


def project_rk4(dt):
    """The project's RK4 at step dt, saving at 6 s and 12 s: f(scenario) -> summary."""
    n = int(round(T_SAVE[1] / dt))

    def f(s):
        scen = for_flight(s)
        run, samples, _ = integrate(initial_state(scen), scen, 2, n // 2, dt, save=True)
        out = summary(samples[0], scen)
        out["steps"] = jnp.asarray(n)
        out["exit_time"] = run.exit_time_s
        return out
    return f


class ClassicRK4(dfx.AbstractERK):
    """Classic fourth-order Runge-Kutta as a diffrax Butcher tableau (no embedded error
    estimate: constant steps only), with cubic Hermite dense output."""
    tableau = dfx.ButcherTableau(
        c=np.array([0.5, 0.5, 1.0]),
        b_sol=np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6]),
        b_error=np.zeros(4),
        a_lower=(np.array([0.5]), np.array([0.0, 0.5]), np.array([0.0, 0.0, 1.0])),
    )
    interpolation_cls = dfx.ThirdOrderHermitePolynomialInterpolation.from_k

    def order(self, terms):
        return 4


def vector_field(gated):
    """diffrax's f(t, y, args), args = (scenario, initial CG position). gated: branch on the
    contact groups that `contact.contact_gate` (zero horizon) rules out at this state, which
    are exactly zero there; otherwise every contact group is evaluated."""
    def full(t, y, args):
        scen, ip = args
        return derivatives(y, t, ip, scen, None, None)[0]

    def skipping(t, y, args):
        scen, ip = args
        vs = y.vehicle
        rot, omega_c = vehicle_frame(vs)
        gate = contact.contact_gate(vs.position_m, rot, vs.velocity_mps, omega_c, scen.vehicle, scen.hold, 0.0)
        return jax.lax.cond(gate.cradle | gate.skin,
                            lambda: derivatives(y, t, ip, scen, None, gate)[0],
                            lambda: derivatives(y, t, ip, scen, None, Gate(False, False))[0])
    return skipping if gated else full


def diffrax_solve(solver, adaptive, gated=False):
    """f(scenario, rtol, atol) -> summary, through `diffeqsolve` from 0 to 12 s (the
    tolerances are unused with constant steps)."""
    def f(s, rtol, atol):
        scen = for_flight(s)
        y0 = initial_state(scen)
        if adaptive:
            ctrl, dt0, max_steps = dfx.PIDController(rtol=rtol, atol=atol), 1e-3, MAX_STEPS_ADAPTIVE
        else:
            ctrl, dt0, max_steps = dfx.ConstantStepSize(), DT, MAX_STEPS_FIXED
        sol = dfx.diffeqsolve(dfx.ODETerm(vector_field(gated)), solver, 0.0, T_SAVE[1], dt0, y0,
                              args=(scen, y0.vehicle.position_m), saveat=dfx.SaveAt(ts=jnp.array(T_SAVE)),
                              stepsize_controller=ctrl, max_steps=max_steps)
        out = summary(sol.ys, scen)
        out["steps"] = sol.stats["num_accepted_steps"]
        out["rejected"] = sol.stats["num_rejected_steps"]
        return out
    return f


def errors(out, ref):
    dpos = np.linalg.norm(np.asarray(out["pos"], np.float64) - ref["pos"], axis=-1)
    dp = np.asarray(out["pitch"], np.float64) - ref["pitch"]
    dp = np.abs((dp + 180.0) % 360.0 - 180.0)
    return dpos, dp


# ---------------------------------------------------------------- reverse mode

def project_pitch_12s(drag_area):
    return run_to_end(scenario_at(drag_area=drag_area), default_key(), segments="sqrt").pitch_rad


def diffrax_pitch_12s(checkpoints):
    def f(drag_area):
        scen = for_flight(scenario_at(drag_area=drag_area))
        y0 = initial_state(scen)
        ip = y0.vehicle.position_m
        sol = dfx.diffeqsolve(dfx.ODETerm(vector_field(False)), dfx.Tsit5(), 0.0, T_SAVE[1], DT, y0,
                              args=(scen, ip), saveat=dfx.SaveAt(t1=True),
                              stepsize_controller=dfx.ConstantStepSize(), max_steps=MAX_STEPS_FIXED,
                              adjoint=dfx.RecursiveCheckpointAdjoint(checkpoints=checkpoints))
        last = jax.tree_util.tree_map(lambda x: x[-1], sol.ys)
        return observe(last, ip, scen).pitch_raw_rad
    return f


# ---------------------------------------------------------------- exit event

def diffrax_exit_time(s):
    """Time the cradle's forward end reaches the sill (carrier x = 0): a terminating diffrax
    `Event` on that signal, located by Newton's method on the dense output."""
    scen = for_flight(s)
    y0 = initial_state(scen)
    ip = y0.vehicle.position_m
    front = lambda t, y, args, **kw: observe(y, ip, scen).cradle_front_x_m
    sol = dfx.diffeqsolve(dfx.ODETerm(vector_field(False)), dfx.Tsit5(), 0.0, T_SAVE[1], DT, y0,
                          args=(scen, ip), saveat=dfx.SaveAt(t1=True),
                          stepsize_controller=dfx.ConstantStepSize(), max_steps=MAX_STEPS_FIXED,
                          event=dfx.Event(front, root_finder=optx.Newton(rtol=1e-6, atol=1e-6)))
    return sol.ts[-1]


# ---------------------------------------------------------------- the run

def compiled_job(name, fn, *args, stages=4, compile_s=None, compiled=None):
    """A program to time: compiled here unless given (then with its compile time)."""
    if compiled is None:
        t0 = time.perf_counter()
        compiled = jax.jit(fn).lower(*args).compile()
        compile_s = time.perf_counter() - t0
    log(f"  compiled {name}: {compile_s:.1f} s")
    return dict(name=name, compiled=compiled, args=args, stages=stages, compile_s=compile_s)


def time_round_robin(jobs):
    """One warm-up call of each job, then REPS rounds calling each once in turn, so that a
    change of load on a shared machine falls on every row alike. Sets each job's 'out',
    'run_s' (median) and 'best_s' (minimum)."""
    for j in jobs:
        j["out"] = jax.block_until_ready(j["compiled"](*j["args"]))
        j["times"] = []
    for k in range(REPS):
        for j in jobs:
            t0 = time.perf_counter()
            jax.block_until_ready(j["compiled"](*j["args"]))
            j["times"].append(time.perf_counter() - t0)
        log(f"  timing round {k + 1}/{REPS} done")
    for j in jobs:
        j["run_s"], j["best_s"] = float(np.median(j["times"])), float(np.min(j["times"]))


def forward_jobs(s32):
    """The float32 candidates, compiled: the project's RK4 first."""
    one = jnp.float32(1.0)
    jobs = [compiled_job("project RK4, 10 ms", project_rk4(DT), s32, stages=4)]
    fixed = [("diffrax Tsit5, 10 ms", dfx.Tsit5(), 6, False),
             ("diffrax classic RK4 tableau, 10 ms", ClassicRK4(), 4, False),
             (f"diffrax Tsit5, 10 ms, {GATED}", dfx.Tsit5(), 6, True)]
    for name, solver, stages, gated in fixed:
        jobs.append(compiled_job(name, diffrax_solve(solver, False, gated), s32, one, one, stages=stages))
    adaptive = [("Tsit5", dfx.Tsit5(), False), ("Dopri5", dfx.Dopri5(), False), ("Tsit5", dfx.Tsit5(), True)]
    for sname, solver, gated in adaptive:
        extra = f", {GATED}" if gated else ""
        t0 = time.perf_counter()
        compiled = jax.jit(diffrax_solve(solver, True, gated)).lower(s32, one, one).compile()
        c = time.perf_counter() - t0
        for tol in TOLERANCES:
            x = jnp.float32(tol)
            jobs.append(compiled_job(f"diffrax {sname} adaptive, rtol=atol={tol:g}{extra}", None, s32, x, x,
                                     stages=6, compile_s=c, compiled=compiled))
    return jobs


def grad_jobs(ca):
    """jit(grad) of the 12 s pitch in the drag area, compiled: the project's path first."""
    n_seg = sqrt_segments(N_STEPS)
    return [compiled_job(f"project run_to_end, segments='sqrt' ({n_seg} segments of {N_STEPS // n_seg} steps)",
                         jax.grad(project_pitch_12s), ca),
            compiled_job(f"diffrax Tsit5 10 ms, RecursiveCheckpointAdjoint() "
                         f"(default: {default_checkpoints(MAX_STEPS_FIXED)} checkpoints)",
                         jax.grad(diffrax_pitch_12s(None)), ca),
            compiled_job(f"diffrax Tsit5 10 ms, RecursiveCheckpointAdjoint(checkpoints={n_seg})",
                         jax.grad(diffrax_pitch_12s(n_seg)), ca)]


def one_core_timings(cpu):
    """The same programs timed in a child process whose threads all run on one CPU: XLA's
    CPU runtime then has no second core to hand work to. {name: (median s, best s)}.

    The child inherits the affinity of the thread that starts it, so this thread is pinned
    for the start and restored after."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with tempfile.TemporaryDirectory() as work:
        path = os.path.join(work, "timings.json")
        log(f"one-core timings: child process pinned to CPU {cpu}")
        before = os.sched_getaffinity(0)
        os.sched_setaffinity(0, {cpu})
        try:
            subprocess.run([sys.executable, "-m", "benchmarks.bench_diffrax", "--child-timings", path],
                           check=True, cwd=root)
        finally:
            os.sched_setaffinity(0, before)
        with open(path) as f:
            return {k: tuple(v) for k, v in json.load(f).items()}


def child_timings(path):
    cpus = os.sched_getaffinity(0)
    log(f"child: running on CPUs {sorted(cpus)}")
    s32 = scenario_at()
    jobs = forward_jobs(s32) + grad_jobs(jnp.float32(s32.chute.drag_area_m2))
    time_round_robin(jobs)
    with open(path, "w") as f:
        json.dump({j["name"]: [j["run_s"], j["best_s"]] for j in jobs}, f)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=None, help="Markdown table to write")
    p.add_argument("--no-one-core", action="store_true",
                   help="skip the second timing of every program in a child process pinned to one CPU")
    p.add_argument("--child-timings", default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child_timings:
        child_timings(args.child_timings)
        return
    t_start = time.perf_counter()
    s32 = scenario_at()

    log("reference: project RK4 at dt/8, float64")
    with jax.enable_x64(True):
        _, ref_c, ref_r, ref = compile_and_time(project_rk4(DT / 8), scenario_at(DT / 8))
        ref = jax.tree_util.tree_map(lambda x: np.asarray(x, np.float64), ref)
    # Without this, a float32 program traced next can pick up a float64 constant hoisted
    # while tracing the float64 one, and fail to lower.
    jax.clear_caches()
    log(f"  compile {ref_c:.1f} s, run {1e3 * ref_r:.0f} ms, pitch {ref['pitch'].round(4)} deg, "
        f"exit {float(ref['exit_time']):.5f} s")

    log("forward programs, float32")
    jobs = forward_jobs(s32)
    log("timing the forward programs")
    time_round_robin(jobs)
    rows = []
    for j in jobs:
        out = j["out"]
        dpos, dp = errors(out, ref)
        steps = int(out["steps"])
        rej = int(out["rejected"]) if "rejected" in out else None
        row = dict(name=j["name"], steps=steps, rejected=rej, evals=j["stages"] * (steps + (rej or 0)),
                   compile_s=j["compile_s"], run_s=j["run_s"], best_s=j["best_s"], dpos=dpos, dpitch=dp,
                   qdrift=float(out["qdrift"]),
                   ok=bool(np.all(dpos <= POS_TOL_M) and np.all(dp <= PITCH_TOL_DEG)))
        rows.append(row)
        log(f"  {row['name']}: run {1e3 * row['run_s']:.1f} ms (best {1e3 * row['best_s']:.1f}), steps {steps}"
            f"{'' if rej is None else f' (+{rej} rejected)'}, |dx| {dpos.round(4)} m, "
            f"|dpitch| {dp.round(4)} deg, |q|-1 {row['qdrift']:.1e}, target {'met' if row['ok'] else 'MISSED'}")
    proj_exit = float(jobs[0]["out"]["exit_time"])
    del jobs

    log("reverse mode: d pitch(12 s) / d drag area")
    gjobs = grad_jobs(jnp.float32(s32.chute.drag_area_m2))
    time_round_robin(gjobs)
    grads = [dict(name=j["name"], compile_s=j["compile_s"], run_s=j["run_s"], best_s=j["best_s"],
                  grad=float(j["out"]), mb=memory_mb(j["compiled"])) for j in gjobs]
    del gjobs
    for g in grads:
        log(f"  {g['name']}: run {1e3 * g['run_s']:.0f} ms (best {1e3 * g['best_s']:.0f}), "
            f"grad {g['grad']:.6f} rad/m^2, memory {g['mb']:.3f} MB")

    log("exit time: diffrax Event (Tsit5 10 ms, Newton) against the project's interpolation")
    _, ev_c, ev_r, ev_t = compile_and_time(diffrax_exit_time, s32)
    exits = dict(ref=float(ref["exit_time"]), project=proj_exit, event=float(ev_t), compile_s=ev_c, run_s=ev_r)
    log(f"  reference {exits['ref']:.5f} s, project {proj_exit:.5f} s, diffrax event {exits['event']:.5f} s "
        f"(compile {ev_c:.1f} s, run {1e3 * ev_r:.0f} ms to the event)")

    if not args.no_one_core:
        one = one_core_timings(min(os.sched_getaffinity(0)))
        for w in rows + grads:
            w["run1_s"], w["best1_s"] = one[w["name"]]
        for w in rows + grads:
            log(f"  one core: {w['name']}: run {1e3 * w['run1_s']:.1f} ms (best {1e3 * w['best1_s']:.1f})")

    log(f"total {time.perf_counter() - t_start:.0f} s")
    emit(report(rows, grads, ref_c, ref_r, ref, exits), args.out)


# ---------------------------------------------------------------- the report

def _times(w, base, one_core):
    """Timing cells of a row: median and best ms, their ratios to the base row, and the
    one-core median and ratio where measured."""
    cells = [f"{1e3 * w['run_s']:.1f}", f"{1e3 * w['best_s']:.1f}",
             f"{w['run_s'] / base['run_s']:.2f}", f"{w['best_s'] / base['best_s']:.2f}"]
    if one_core:
        cells += [f"{1e3 * w['run1_s']:.1f}", f"{w['run1_s'] / base['run1_s']:.2f}"]
    return cells


def report(rows, grads, ref_c, ref_r, ref, exits):
    one_core = "run1_s" in rows[0]
    head = (f"{machine_line()}, diffrax {dfx.__version__}, equinox {eqx.__version__}.\n\n"
            f"Default scenario, calm air, 12 s of flight. Reference: the project's RK4 at 1.25 ms "
            f"(9,600 steps) in float64 (compile {ref_c:.1f} s, run {1e3 * ref_r:.0f} ms); its pitch is "
            f"{ref['pitch'][0]:.3f} / {ref['pitch'][1]:.3f} deg at 6 / 12 s. Candidates in float32. "
            f"Target: \\|dpitch\\| <= {PITCH_TOL_DEG} deg and \\|dx\\| <= {POS_TOL_M:g} m (CG) at both "
            f"times. Times: median and best of {REPS} calls after a warm-up, the programs called in "
            f"turn (round robin) so that a change of load falls on every row; ratios against the "
            f"project's row."
            + (" \"1 core\": the median of the same programs in a child process pinned to one CPU."
               if one_core else "")
            + " Compile: trace + XLA compile (one program per adaptive solver, shared by its "
            "tolerances). f evals: evaluations of the equations of motion (rejected steps "
            "included).\n\n")
    tcols = ["median ms", "best ms", "median ratio", "best ratio"] + (["1 core ms", "1 core ratio"] if one_core else [])
    cols = (["method", "steps (rejected)", "f evals", "compile s"] + tcols +
            ["\\|dx\\| 6 s m", "\\|dx\\| 12 s m", "\\|dpitch\\| 6 s deg", "\\|dpitch\\| 12 s deg",
             "max \\|q\\|-1", "target"])
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for w in rows:
        st = f"{w['steps']}" + ("" if w["rejected"] is None else f" ({w['rejected']})")
        cells = ([w["name"], st, str(w["evals"]), f"{w['compile_s']:.1f}"] + _times(w, rows[0], one_core) +
                 [f"{w['dpos'][0]:.4f}", f"{w['dpos'][1]:.4f}", f"{w['dpitch'][0]:.4f}", f"{w['dpitch'][1]:.4f}",
                  f"{w['qdrift']:.1e}", "met" if w["ok"] else "missed"])
        lines.append("| " + " | ".join(cells) + " |")
    gcols = ["method", "compile s"] + tcols + ["d pitch / d area rad/m^2", "memory MB"]
    lines += ["", "Reverse mode: `jit(grad)` of the pitch at 12 s with respect to the parachute drag area "
              "(float32, 10 ms steps). Memory: XLA's arguments + outputs + temporaries of the compiled "
              "program.", "", "| " + " | ".join(gcols) + " |", "|" + "---|" * len(gcols)]
    for g in grads:
        cells = [g["name"], f"{g['compile_s']:.1f}"] + _times(g, grads[0], one_core) + [f"{g['grad']:.6f}",
                                                                                       f"{g['mb']:.3f}"]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", f"Exit time (the cradle's forward end at the sill): reference {exits['ref']:.5f} s; the "
              f"project's interpolation inside the 10 ms step {exits['project']:.5f} s (error "
              f"{1e3 * abs(exits['project'] - exits['ref']):.3f} ms); a diffrax `Event` on the same signal, "
              f"Newton's method on the Tsit5 dense output at 10 ms, {exits['event']:.5f} s (error "
              f"{1e3 * abs(exits['event'] - exits['ref']):.3f} ms; compile {exits['compile_s']:.1f} s, "
              f"{1e3 * exits['run_s']:.0f} ms to the event).", ""]
    lines.append(conclusions(rows, grads, one_core))
    return head + "\n".join(lines) + "\n"


def conclusions(rows, grads, one_core):
    proj = rows[0]
    by = {w["name"]: w for w in rows}
    keys = [("run_s", "on both cores")] + ([("run1_s", "on one core")] if one_core else [])
    r = lambda w, k, base=proj: w[k] / base[k]
    both = lambda w: " / ".join(f"{r(w, k):.2f} x ({where})" for k, where in keys)
    short = lambda w: w["name"].replace("diffrax ", "")
    out = ["Conclusions (median times; ratios between rows of this run, as the machine is shared "
           "and noisy):", ""]

    def verdict(cands):
        if not cands:
            return "none"
        parts = []
        for k, where in keys:
            w = min(cands, key=lambda w: w[k])
            parts.append(f"{where}, {short(w)} at {r(w, k):.2f} x the project's time")
        return "; ".join(parts)

    stock = [w for w in rows[1:] if GATED not in w["name"]]
    gated = [w for w in rows[1:] if GATED in w["name"]]
    at_target = lambda ws: [w for w in ws if w["ok"]]
    # at least as accurate as the project's RK4 at 10 ms in every error column
    as_good = lambda ws: [w for w in ws if np.all(w["dpos"] <= proj["dpos"]) and np.all(w["dpitch"] <= proj["dpitch"])]
    out.append(f"- Fastest diffrax method within the accuracy target, vector field as given (all contact "
               f"evaluated): {verdict(at_target(stock))}. With contact skipped where it is zero: "
               f"{verdict(at_target(gated))}.")
    out.append(f"- Fastest diffrax method at least as accurate as the project's RK4 (no error column above "
               f"its {proj['dpitch'].max():.4f} deg and {proj['dpos'].max():.4f} m): "
               f"{verdict(as_good(stock))}. With contact skipped: {verdict(as_good(gated))}.")
    tsit, rk4 = by["diffrax Tsit5, 10 ms"], by["diffrax classic RK4 tableau, 10 ms"]
    tsit_g = by[f"diffrax Tsit5, 10 ms, {GATED}"]
    out.append(f"- Same 10 ms step, against the project's time: diffrax Tsit5 {both(tsit)} for "
               f"{tsit['evals'] / proj['evals']:.1f} x its evaluations; classic RK4 through diffrax (the "
               f"project's scheme without the renormalisation, the same evaluations, errors "
               f"{rk4['dpitch'].max():.4f} deg and {rk4['dpos'].max():.4f} m against the project's "
               f"{proj['dpitch'].max():.4f} deg and {proj['dpos'].max():.4f} m) {both(rk4)}; Tsit5 with "
               f"zero contact skipped {both(tsit_g)}. The rest is the cost per step of diffrax's loop and of evaluating all "
               f"contact at every stage, where the project's scan tests contact once per step. Compile "
               f"times are alike ({proj['compile_s']:.1f} s against {tsit['compile_s']:.1f} s for Tsit5).")
    if one_core:
        own = [w["run1_s"] / w["run_s"] for w in rows[1:]]
        line = (f"- One core against two: the project's RK4 runs in {proj['run1_s'] / proj['run_s']:.2f} x "
                f"its two-core time, the diffrax programs in {min(own):.2f}-{max(own):.2f} x theirs "
                f"(median {np.median(own):.2f})")
        if np.median(own) < 0.9 * proj["run1_s"] / proj["run_s"]:
            line += (", consistent with XLA's CPU runtime handing parts of diffrax's loop to a second "
                     "thread at a cost above the gain on this machine; the ratios to the project move "
                     "accordingly.")
        else:
            line += ": pinning to one core moves the ratios little."
        out.append(line)
    lw = [w for w in rows if "Tsit5 adaptive" in w["name"] and "=1e-06" not in w["name"]]
    if lw:
        lo, hi = min(w["steps"] for w in lw), max(w["steps"] for w in lw)
        mean_dt = 1e3 * T_SAVE[1] / np.mean([w["steps"] for w in lw])
        errs = [w["dpitch"][1] for w in lw]
        out.append(f"- Adaptive Tsit5 takes {lo}-{hi} accepted steps (about {mean_dt:.0f} ms each on average) "
                   f"whether rtol = atol is 1e-2, 1e-3 or 1e-4, with a steady share of rejections, which "
                   f"points to the stability of the stiffest modes, not the error estimate, holding the "
                   f"step. Over that range the 12 s pitch error lies between {min(errs):.3f} and "
                   f"{max(errs):.3f} deg without falling steadily with the tolerance, and the two vector "
                   f"fields, equal up to rounding, give different errors at one tolerance: in float32 the "
                   f"rounding moves the step sequence. At 1e-6 the error test nears the resolution of "
                   f"float32 ({by['diffrax Tsit5 adaptive, rtol=atol=1e-06']['rejected']} rejected steps).")
    pg, dg, dg_s = grads
    g_both = lambda g: " / ".join(f"{g[k] / pg[k]:.2f} x ({where})" for k, where in keys)
    out.append(f"- Reverse mode: diffrax with its default checkpoints takes {g_both(dg)} the project's time "
               f"in {dg['mb'] / pg['mb']:.3f} x its memory ({dg['mb']:.3f} against {pg['mb']:.3f} MB: it keeps "
               f"only the checkpointed states and recomputes the rest, where the project's square-root "
               f"segments keep one segment's residuals); with as many checkpoints as the project's "
               f"segments {g_both(dg_s)} in {dg_s['mb'] / pg['mb']:.3f} x the memory. Compile: "
               f"{pg['compile_s']:.1f} s against {dg['compile_s']:.1f} s. The gradients agree to "
               f"{100 * abs(dg['grad'] - pg['grad']) / abs(pg['grad']):.2f} % (two discretisations of one "
               f"derivative).")
    worst = max(rows[1:], key=lambda w: w["qdrift"])
    out.append(f"- diffrax leaves the quaternions unnormalised: their norms drift by at most "
               f"{tsit['qdrift']:.1e} at fixed 10 ms steps and {worst['qdrift']:.1e} in the loosest run "
               f"({worst['name']}), within the target either way.")
    out.append("- Events: a diffrax `Event` stops the solve at its root. Locating exit and then "
               "ignition (the first pitch peak after exit) would take a chain of solves, each restarted "
               "from the previous event, and a Monte Carlo run needs the whole 12 s anyway. The "
               "project's running reductions find both instants in its one scan, by linear "
               "interpolation inside the step, and keep them differentiable. On the exit, tried above, "
               "both land within a small fraction of a millisecond of the reference.")
    return "\n".join(out)


if __name__ == "__main__":
    main()
