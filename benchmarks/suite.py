"""The speed suite: one command, a table on stdout and every figure in JSON.

    python -m benchmarks.suite --out DIR [--sizes 1 100 10000] [--dtypes float32 float64]
                               [--robust 4096] [--mjx 1000] [--probe FOLDER]

Sections (each row names what it measured; the machine heads the table):
- accuracy: every metric at the default step against a reference at one eighth of it, for
  five cases (default, carrier pitch 3 and 8 deg, drag area 2 and 4 m^2); the tolerances are
  0.2 deg on angles and 1 % on the others, absolute for quantities of large scale (below);
- single: trace + compile time of `simulate`, and its median run time after compilation;
- batch N: N default-dispersion extractions (12 s, metrics only) through the Monte Carlo
  program, in chunks: extractions/s and sample-steps/s;
- forward: `jit(jacfwd)` of the ignition pitch in two variables (carrier pitch, drag area);
  reverse: `jit(grad)` of it in 20 scenario fields, without and with square-root
  checkpointing; compile and run times, and XLA's memory for the program (arguments,
  outputs and temporaries);
- robust N: `jit(jacfwd)` of the mean squared distance of the ignition pitch from 82.5 deg
  over N dispersed samples, 2 variables;
- flops: XLA's operation count of one step (with and without contact), the share of steps
  that evaluate contact in a default flight, and the FLOP/s that the batch rows reach;
- mjx N: MuJoCo MJX (`airlaunch_jax.crosscheck.mjx`, MuJoCo's mechanics with the simulator's loads,
  1 ms steps) at batch N, simulated seconds per wall second against the project's;
- probe: an outside baseline script run as a subprocess in the same invocation (--probe).

Ratios between rows of one run hold on a noisy machine; absolute times only from the GPU.
"""
import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import airlaunch_jax as aj
from airlaunch_jax import montecarlo as mc
from airlaunch_jax.design.value import lane_jvps
from airlaunch_jax.montecarlo.program import _batch_fn, _float_dtype
from airlaunch_jax.physics.contact import Gate
from airlaunch_jax.sim.dynamics import derivatives
from airlaunch_jax.sim.integrate import step
from airlaunch_jax.sim.metrics import NAMES, metrics_of_running
from airlaunch_jax.sim.state import initial_state
from airlaunch_jax.sim.trajectory import for_flight, run_to_end

from .bench_simulate import _median_time as _time, machine

# FP32 (non-tensor) peak of the cards this may run on, from the makers' data sheets (TFLOP/s)
FP32_PEAK_TFLOPS = {"H100": 66.9, "H200": 66.9, "A100": 19.5}

# accuracy-matched timing: a metric passes if |value - reference| <= the tolerance
ANGLE_TOL_DEG = 0.2
REL_TOL = 0.01
ABS_TOL = {"ignition_pitch_rate_dps": 0.28,  # 1 % of the default's 28 deg/s peak (zero at a found peak)
           "ignition_altitude_m": 2.0,       # 1 % of the ~200 m the vehicle falls before ignition
           "ignition_separation_m": 2.5,     # 1 % of the ~250 m separation at ignition
           "min_ceiling_clearance_m": 0.013}  # 1 % of the default's 1.3 m


_ROWS_FILE = []     # DIR/rows.jsonl once --out is given: every row is kept as it is measured


def _log(row):
    print(json.dumps(row), flush=True)
    for path in _ROWS_FILE:
        with open(path, "a") as f:
            f.write(json.dumps(row, default=float) + "\n")
    return row


# The program options of this run (`--stages`, `--contact-branches`, `--vector-form`,
# `--step-unroll`): every program the suite builds takes them.
OPTIONS = [aj.Options()]


def options():
    return OPTIONS[0]


def options_from_args(a):
    """An `Options` from the parsed `add_options_args` flags."""
    return aj.Options(stages=a.stages, contact_branches=a.contact_branches, vector_form=a.vector_form,
                      step_unroll=a.step_unroll)


def add_options_args(ap):
    d = aj.Options()
    ap.add_argument("--stages", choices=["auto", "loop", "unrolled"], default=d.stages,
                    help="Options.stages of every program built (default: %(default)s)")
    ap.add_argument("--contact-branches", choices=["groups", "step", "none"], default=d.contact_branches)
    ap.add_argument("--vector-form", choices=["stack", "sum"], default=d.vector_form)
    ap.add_argument("--step-unroll", type=int, default=d.step_unroll)


def program_forms():
    """What changes the compiled programs but not their results (the options, as the Monte
    Carlo block resolves them, and XLA's flags), so that rows of variants run side by side say
    which is which."""
    return dict(options=options().as_dict(), mc_options=mc.batch_options(options()).as_dict(),
                xla_flags=os.environ.get("XLA_FLAGS", ""))


def _compiled(fn, *args):
    """(compiled, trace+compile seconds)."""
    t0 = time.perf_counter()
    c = jax.jit(fn).lower(*args).compile()
    return c, time.perf_counter() - t0


def _memory_mb(compiled):
    m = compiled.memory_analysis()
    if m is None:
        return None
    total = m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes - m.alias_size_in_bytes
    return round(total / 1e6, 1)


def _cost(compiled):
    ca = compiled.cost_analysis()
    ca = ca[0] if isinstance(ca, (list, tuple)) else ca
    return float(ca.get("flops", 0.0)), float(ca.get("transcendentals", 0.0))


def _steps(s):
    return int(round(s.sim.duration_s / s.sim.dt_s))


def _case(s, pitch=None, ca=None):
    if pitch is not None:
        s = dataclasses.replace(s, carrier=dataclasses.replace(s.carrier, pitch_deg=pitch))
    if ca is not None:
        s = dataclasses.replace(s, chute=dataclasses.replace(s.chute, drag_area_m2=ca))
    return s


# ------------------------------------------------------------------ accuracy

def tolerance(name, reference):
    """The allowed difference of a metric from its reference value."""
    if name.endswith("_deg"):
        return ANGLE_TOL_DEG
    if name in ABS_TOL:
        return ABS_TOL[name]
    return REL_TOL * abs(reference)


def compare(run, reference, labels):
    """(worst error as a fraction of its tolerance, rows) over cases of {metric: value} dicts.
    NaN in both passes (a metric that does not exist in either run); NaN in one fails."""
    worst, rows = 0.0, []
    for label, a, r in zip(labels, run, reference):
        for n in NAMES:
            tol = tolerance(n, r[n])
            err = abs(a[n] - r[n])
            if np.isnan(err):
                frac = 0.0 if (np.isnan(a[n]) and np.isnan(r[n])) else np.inf
            else:
                frac = err / tol if tol > 0 else (0.0 if err == 0 else np.inf)
            worst = max(worst, frac)
            rows.append(dict(case=label, metric=n, value=a[n], reference=r[n], error=err, tolerance=tol))
    return worst, rows


def bench_accuracy(dtype):
    base = aj.default_scenario()
    cases = [("default", base), ("pitch 3", _case(base, pitch=3.0)), ("pitch 8", _case(base, pitch=8.0)),
             ("CA 2", _case(base, ca=2.0)), ("CA 4", _case(base, ca=4.0))]

    def at(dt_factor):
        out = []
        for _, s in cases:
            s = dataclasses.replace(s, sim=dataclasses.replace(s.sim, dt_s=s.sim.dt_s * dt_factor))
            m = metrics_of_running(jax.jit(lambda sc: run_to_end(sc, jax.random.key(0), options=options()))(s))
            out.append({n: float(getattr(m, n)) for n in NAMES})
        return out
    worst, rows = compare(run=at(1.0), reference=at(1.0 / 8.0), labels=[c[0] for c in cases])
    return _log(dict(what="accuracy", dtype=dtype, dt_s=base.sim.dt_s, reference_dt_s=base.sim.dt_s / 8,
                     worst_fraction_of_tolerance=round(worst, 3), passed=bool(worst <= 1.0), details=rows))


# ------------------------------------------------------------------ single flight

def bench_single(dtype, reps):
    s = aj.default_scenario()
    key = jax.random.key(0)
    from airlaunch_jax.sim.trajectory import _calm, _simulate
    calm = _calm(s)         # as `simulate` compiles it: calm air without the gust generator
    c, compile_s = _compiled(lambda sc, k: _simulate(sc, k, None, calm, options()), s, key)
    run_s = _time(lambda: c(s, key), reps)
    return _log(dict(what="single", dtype=dtype, compile_s=round(compile_s, 3), run_ms=round(1e3 * run_s, 2),
                     steps=_steps(s), steps_per_s=round(_steps(s) / run_s)))


# ------------------------------------------------------------------ batches (Monte Carlo path)

def bench_batch(n, dtype, block=None, reps=1):
    """n default-dispersion samples through the Monte Carlo device program, in chunks."""
    base, disp = aj.default_scenario(), aj.default_dispersions()
    block = min(mc.default_block_size() if block is None else block, n)
    per_chunk = min(n, block * max(1, 65536 // block))
    per_chunk -= per_chunk % block
    fn = _batch_fn(disp, block, options())
    numbers = disp.numbers(_float_dtype())
    seed = 0

    def run_all(first=False):
        outs, t_first = [], None
        for lo in range(0, n, per_chunk):
            m = min(per_chunk, n - lo)
            m_pad = -(-m // block) * block
            idx = jnp.arange(lo, lo + m_pad, dtype=jnp.int32)
            _, met = fn(idx, seed, base, numbers, m_pad // block)
            outs.append(np.asarray(met.ignition_pitch_deg)[:m])
            if first and t_first is None:
                t_first = time.perf_counter()
        return np.concatenate(outs), t_first
    t0 = time.perf_counter()
    pitch, t_first = run_all(first=True)
    first_s = time.perf_counter() - t0
    if n <= per_chunk:
        run_s = _time(lambda: run_all()[0], reps) if reps else first_s
    else:
        t0 = time.perf_counter()
        pitch, _ = run_all()
        run_s = time.perf_counter() - t0
    steps = _steps(base)
    return _log(dict(what=f"batch {n} block {block}", n=n, dtype=dtype, block=block, chunk=per_chunk,
                     compile_plus_first_s=round(first_s, 3), run_s=round(run_s, 4),
                     extractions_per_s=round(n / run_s, 1), sample_steps_per_s=float(f"{n * steps / run_s:.3g}"),
                     finite_fraction=float(np.isfinite(pitch).mean())))


# ------------------------------------------------------------------ gradients

REVERSE_FIELDS = (("carrier", "pitch_deg"), ("carrier", "speed_mps"), ("carrier", "altitude_m"),
                  ("vehicle", "mass_kg"), ("vehicle", "length_m"), ("vehicle", "diameter_m"),
                  ("vehicle", "cg_from_nozzle_fraction"), ("vehicle", "nose_length_m"),
                  ("vehicle", "cradle_height_m"), ("vehicle", "nozzle_to_sill_m"),
                  ("hold", "friction_coefficient"), ("hold", "floor_stiffness_npm2"),
                  ("hold", "sill_radius_m"), ("hold", "release_delay_s"),
                  ("aero", "axial_coefficient"), ("aero", "hold_shield_factor"),
                  ("chute", "drag_area_m2"), ("chute", "drag_coefficient"), ("chute", "riser_length_m"),
                  ("chute", "mass_kg"))


def _set(s, x, fields):
    parts = {}
    for j, (part, name) in enumerate(fields):
        obj = parts.get(part, getattr(s, part))
        parts[part] = dataclasses.replace(obj, **{name: x[j]})
    return dataclasses.replace(s, **parts)


def _x0(s, fields, dtype):
    return jnp.asarray([float(getattr(getattr(s, p), n)) for p, n in fields], dtype)


def bench_gradients(dtype, reps):
    s = aj.default_scenario()
    dt = jnp.dtype(dtype)
    rows = []
    two = REVERSE_FIELDS[0:1] + (("chute", "drag_area_m2"),)

    def pitch_of(fields, segments=None):
        return lambda x: metrics_of_running(run_to_end(_set(s, x, fields), jax.random.key(0),
                                                       segments=segments, options=options())).ignition_pitch_deg
    x2 = _x0(s, two, dt)
    c, comp = _compiled(jax.jacfwd(pitch_of(two)), x2)
    rows.append(_log(dict(what="forward 2", dtype=dtype, compile_s=round(comp, 2),
                          run_s=round(_time(lambda: c(x2), reps), 4), memory_mb=_memory_mb(c))))
    x20 = _x0(s, REVERSE_FIELDS, dt)
    for seg in (None, "sqrt"):
        c, comp = _compiled(jax.grad(pitch_of(REVERSE_FIELDS, seg)), x20)
        g = c(x20)
        rows.append(_log(dict(what=f"reverse 20{' sqrt-checkpointed' if seg else ''}", dtype=dtype,
                              compile_s=round(comp, 2), run_s=round(_time(lambda: c(x20), reps), 4),
                              memory_mb=_memory_mb(c), finite=bool(np.all(np.isfinite(np.asarray(g)))))))
    return rows


ROBUST_MODES = ("jacfwd", "lanes", "reverse")


def robust_program(n, dtype, mode="jacfwd"):
    """(the gradient of the mean squared distance of the ignition pitch from 82.5 deg over n
    samples, its argument): the robust gradient's program, uncompiled, in one of three forms:
    - "jacfwd": `jax.jacfwd`, the two tangents carried beside one primal per sample (the
      primal batched over samples, the tangents over samples and directions);
    - "lanes": one tangent per lane, 2 n lanes of (sample, direction), each with its own
      primal: twice the arithmetic, one batch axis throughout, so no layout changes between
      the primal's and the tangents' batching;
    - "reverse": `jax.grad` of the mean, through checkpointed segments (`segments="sqrt"`).
    All three are the same derivative."""
    if mode not in ROBUST_MODES:
        raise ValueError(f"mode = {mode!r}: expected one of {ROBUST_MODES}")
    base, disp = aj.default_scenario(), aj.default_dispersions()
    fields = (("carrier", "pitch_deg"), ("chute", "drag_area_m2"))
    dt = jnp.dtype(dtype)
    idx = jnp.arange(n, dtype=jnp.int32)
    keys = jax.vmap(lambda i: mc.sample_key(0, i))(idx)
    values = jax.vmap(lambda k: disp.sample(k, dt))(keys)
    segments = "sqrt" if mode == "reverse" else None

    def miss(x, vals, key):
        sc = _set(disp.apply(base, vals), x, fields)
        m = metrics_of_running(run_to_end(sc, jax.random.fold_in(key, mc.TURBULENCE_SALT), segments=segments,
                                          axis_name="s", options=options()))
        return (m.ignition_pitch_deg - 82.5) ** 2

    def objective(x):
        return jnp.mean(jax.vmap(lambda v, k: miss(x, v, k), axis_name="s")(values, keys))
    x0 = _x0(base, fields, dt)
    if mode == "jacfwd":
        return jax.jacfwd(objective), x0
    if mode == "reverse":
        return jax.grad(objective), x0

    def lanes(x):
        _, per_direction = lane_jvps(miss, x, values, keys, "s")
        return jnp.mean(per_direction, axis=1)
    return lanes, x0


def bench_robust(n, dtype, reps, mode="jacfwd"):
    """The gradient of the mean squared distance of the ignition pitch from 82.5 deg over n
    samples, in the form `mode` (`robust_program`); the gradient is kept in the row, so that
    the forms can be compared."""
    jac, x = robust_program(n, dtype, mode)
    c, comp = _compiled(jac, x)
    g = np.asarray(c(x))
    return _log(dict(what=f"robust {n} {mode}", dtype=dtype, compile_s=round(comp, 2),
                     run_s=round(_time(lambda: c(x), reps), 4), memory_mb=_memory_mb(c),
                     gradient=[float(v) for v in g]))


# ------------------------------------------------------------------ FLOPs

def bench_flops(dtype, n=1024):
    """XLA's count of one step at batch n, with the cradle's contact (as on the floor; the
    skin group is off there) and clear of the hold, per sample."""
    s = for_flight(aj.default_scenario())
    x0 = initial_state(s)
    ip = x0.vehicle.position_m
    out = {}
    xs = jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, (n,) + a.shape), x0)
    for label, gate in (("contact", Gate(True, False)), ("clear", Gate(False, False))):
        # XLA counts a loop's body once: the step (its stage loop inside, so this one counts the
        # loop form whatever the options say; the unrolled form is the same arithmetic) plus
        # three more stages
        loop = dataclasses.replace(options(), stages="loop")
        f = jax.vmap(lambda y, g=gate: step(y, 0.0, s.sim.dt_s, ip, s, contact_gate=g, options=loop)[0])
        d = jax.vmap(lambda y, g=gate: derivatives(y, 0.0, ip, s, None, g)[0])
        (fs, ts), (fd, td) = _cost(_compiled(f, xs)[0]), _cost(_compiled(d, xs)[0])
        out[label] = dict(flops=(fs + 3 * fd) / n, transcendentals=(ts + 3 * td) / n)
    # share of steps with contact in the default flight
    def body(y, i):
        y, info = step(y, i * s.sim.dt_s, s.sim.dt_s, ip, s)
        return y, info.gate.cradle | info.gate.skin
    _, on = jax.jit(lambda y: jax.lax.scan(body, y, jnp.arange(_steps(s))))(x0)
    share = float(np.mean(np.asarray(on)))
    per_step = share * out["contact"]["flops"] + (1 - share) * out["clear"]["flops"]
    return _log(dict(what="flops", dtype=dtype, flops_per_step_contact=round(out["contact"]["flops"]),
                     flops_per_step_clear=round(out["clear"]["flops"]),
                     transcendentals_per_step_contact=round(out["contact"]["transcendentals"]),
                     contact_share=round(share, 3), flops_per_step_mean=round(per_step)))


def fp32_peak():
    kind = str(getattr(jax.devices()[0], "device_kind", ""))
    for k, v in FP32_PEAK_TFLOPS.items():
        if k in kind:
            return k, v
    return kind, None


# ------------------------------------------------------------------ MJX and the probe

def bench_mjx(n, duration_s, project_rate):
    """MJX at batch n over a shorter span (its cost per simulated second is what is compared)."""
    from airlaunch_jax.crosscheck.mjx import MJX_TIMESTEP_S, batched_mjx_metrics
    s = aj.default_scenario()
    s = dataclasses.replace(s, sim=dataclasses.replace(s.sim, duration_s=duration_s))
    rng = np.random.default_rng(0)
    p, ca = jnp.asarray(rng.uniform(3, 8, n)), jnp.asarray(rng.uniform(2, 4, n))
    t0 = time.perf_counter()
    jax.block_until_ready(batched_mjx_metrics(s, p, ca))
    first = time.perf_counter() - t0
    run_s = _time(lambda: batched_mjx_metrics(s, p, ca), 1)
    sim_s_per_s = n * duration_s / run_s
    return _log(dict(what=f"mjx {n}", span_s=duration_s, compile_plus_first_s=round(first, 2), run_s=round(run_s, 3),
                     sample_steps_per_s=float(f"{n * duration_s / MJX_TIMESTEP_S / run_s:.3g}"),
                     simulated_s_per_s=float(f"{sim_s_per_s:.3g}"),
                     project_over_mjx=None if project_rate is None else round(project_rate / sim_s_per_s, 1)))


def run_probe(folder, sizes):
    script = os.path.join(folder, "naive_probe.py")
    out = subprocess.run([sys.executable, script, *map(str, sizes)], capture_output=True, text=True)
    rows = []
    for line in out.stdout.splitlines():
        if line.startswith("{"):
            r = json.loads(line)
            rows.append(_log(dict(what=f"probe {r['n']}", run_s=r["median_s"],
                                  sample_steps_per_s=float(f"{r['sample_steps_per_s']:.3g}"),
                                  simulated_s_per_s=float(f"{r['n'] * r['steps'] * 1e-3 / r['median_s']:.3g}"))))
        elif "flops" in line:
            print(line.strip(), flush=True)
    if not rows:
        print(out.stderr[-2000:], flush=True)
    return rows


# ------------------------------------------------------------------ table

COLUMNS = ("what", "dtype", "compile_s", "compile_plus_first_s", "run_ms", "run_s", "extractions_per_s",
           "sample_steps_per_s", "simulated_s_per_s", "memory_mb", "achieved_tflops", "note")


def table(info, rows):
    lines = [f"Machine: {info['device']} ({info['backend']}), host {info['cpu']} ({info['cores']} cores), "
             f"jax {info['jax']}.", "", "| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for r in rows:
        if r["what"] == "accuracy":
            r = dict(r, note=f"worst metric at {r['worst_fraction_of_tolerance']:.2f} of its tolerance "
                             f"vs dt/8: {'PASS' if r['passed'] else 'FAIL'}")
        if r["what"] == "flops":
            r = dict(r, note=f"{r['flops_per_step_mean']} FLOP/step mean ({r['flops_per_step_contact']} with "
                             f"contact, {r['flops_per_step_clear']} clear; contact in {r['contact_share']:.0%})")
        lines.append("| " + " | ".join("" if r.get(c) is None else str(r.get(c)) for c in COLUMNS) + " |")
    return "\n".join(lines) + "\n"


def parser():
    """The command line of `python -m benchmarks`."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="folder for results.json and table.md")
    ap.add_argument("--sizes", type=int, nargs="*", default=[1, 64, 1024])
    ap.add_argument("--dtypes", nargs="*", default=["float32"], choices=["float32", "float64"])
    ap.add_argument("--blocks", type=int, nargs="*", default=[],
                    help="samples per vmap block (default: the Monte Carlo default for the device)")
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--robust", type=int, default=0, help="samples of the robust gradient (0: skip)")
    ap.add_argument("--robust-mode", default="jacfwd", choices=ROBUST_MODES,
                    help="the robust gradient's form (`robust_program`)")
    ap.add_argument("--no-gradients", action="store_true")
    ap.add_argument("--no-accuracy", action="store_true")
    ap.add_argument("--mjx", type=int, nargs="*", default=[], help="MJX batch sizes")
    ap.add_argument("--mjx-span", type=float, default=2.0, help="seconds simulated in the MJX rows")
    ap.add_argument("--probe", default=None, help="folder holding the baseline naive_probe.py")
    ap.add_argument("--probe-sizes", type=int, nargs="*", default=[1000, 10000])
    ap.add_argument("--skip", nargs="*", default=[], choices=["single", "flops"],
                    help="sections to leave out (e.g. in a second run on the same machine)")
    ap.add_argument("--project-rate", type=float, default=None,
                    help="the project's simulated s/s at the MJX batch, from an earlier run (with --sizes none)")
    add_options_args(ap)
    return ap


def main(argv=None):
    args = parser().parse_args(argv)
    OPTIONS[0] = options_from_args(args)
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        _ROWS_FILE[:] = [os.path.join(args.out, "rows.jsonl")]
    dev = jax.devices()[0]
    info = dict(machine(), device=str(getattr(dev, "device_kind", dev.platform)))
    _log(dict(machine=info, forms=program_forms()))
    rows = []
    for dtype in args.dtypes:
        jax.config.update("jax_enable_x64", dtype == "float64")
        if not args.no_accuracy:
            rows.append(bench_accuracy(dtype))
        if "single" not in args.skip:
            rows.append(bench_single(dtype, args.reps))
        fl = None if "flops" in args.skip else bench_flops(dtype)
        if fl is not None:
            rows.append(fl)
        card, peak = fp32_peak()
        default_block = mc.default_block_size()
        runs = sorted({(n, min(n, b)) for n in args.sizes for b in (args.blocks or [default_block])})
        for n, block in runs:
            r = bench_batch(n, dtype, block=block, reps=1 if n >= 100000 else 3)
            rows.append(r)
            if fl is None:
                continue
            tflops = r["sample_steps_per_s"] * fl["flops_per_step_mean"] / 1e12
            r["achieved_tflops"] = round(tflops, 3)
            if peak and dtype == "float32":
                r["note"] = f"{100 * tflops / peak:.1f} % of the {card}'s {peak} TFLOP/s FP32 peak"
        if not args.no_gradients:
            rows += bench_gradients(dtype, max(1, args.reps // 2))
        if args.robust:
            rows.append(bench_robust(args.robust, dtype, 3, args.robust_mode))
    jax.config.update("jax_enable_x64", False)
    project_rate = args.project_rate
    for r in rows:
        if r["what"].startswith("batch") and r.get("dtype") == "float32":
            rate = r["extractions_per_s"] * aj.default_scenario().sim.duration_s
            project_rate = rate if project_rate is None else max(project_rate, rate)
    for n in args.mjx:
        match = [r["extractions_per_s"] for r in rows if r["what"].startswith("batch") and r.get("n") == n
                 and r.get("dtype") == "float32"]
        rate = max(match) * aj.default_scenario().sim.duration_s if match else project_rate
        rows.append(bench_mjx(n, args.mjx_span, rate))
    if args.probe:
        rows += run_probe(args.probe, args.probe_sizes)
    for r in rows:
        if r["what"].startswith("batch"):
            r["simulated_s_per_s"] = float(f"{r['extractions_per_s'] * aj.default_scenario().sim.duration_s:.3g}")
    text = table(info, rows)
    print(text)
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        with open(os.path.join(args.out, "results.json"), "w") as f:
            json.dump(dict(machine=info, rows=rows), f, indent=1, default=float)
        with open(os.path.join(args.out, "table.md"), "w") as f:
            f.write(text)


if __name__ == "__main__":
    main()
