"""Speed of one extraction and of batches, with the machine named.

Prints one JSON line per measurement and, with --out, writes a Markdown table.
- compile: first call of `simulate` on the default scenario (trace + XLA compile + run);
- single: median wall time of one default simulation (12 s of flight) after compilation;
- batch N: `jax.vmap` over N scenarios (carrier pitch 3-8 deg, drag area 2-4 m^2),
  metrics only, median wall time and scenario-steps per second.
With --mjx, the same single run and batches in MuJoCo MJX (`airlaunch_jax.crosscheck.mjx`: MJX's
mechanics with the simulator's loads, 1 ms steps), rows "mjx single" and "mjx batch N": the
MuJoCo row, on whatever device JAX runs on. With --probe DIR, a baseline script found there (a minimal 6-DOF body with penalty
contact and a point-mass parachute) is run in the same invocation as a subprocess, so the
ratio between the two holds on a noisy machine.

    python -m benchmarks.bench_simulate --batch 64 1024 --out results/benchmark_cpu.md
"""
import argparse
import dataclasses
import json
import os
import platform
import subprocess
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import airlaunch_jax as aj


def machine():
    dev = jax.devices()[0]
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            names = [l.split(":", 1)[1].strip() for l in f if l.startswith("model name")]
        cpu = names[0] if names else cpu
    except OSError:
        pass
    return dict(backend=dev.platform, device=str(getattr(dev, "device_kind", dev)), cpu=cpu,
                cores=os.cpu_count(), jax=jax.__version__)


def machine_line():
    """'Machine: <cpu> (<cores> cores), backend <b>, jax <v>' for a table's heading."""
    m = machine()
    return f"Machine: {m['cpu']} ({m['cores']} cores), backend {m['backend']}, jax {m['jax']}"


def emit(text, path=None):
    """Print a finished table and, with a path, write it there."""
    print(text)
    if path:
        with open(path, "w") as f:
            f.write(text)


def _median_time(fn, reps):
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def bench_single(reps):
    s = aj.default_scenario()
    t0 = time.perf_counter()
    jax.block_until_ready(aj.simulate(s))
    compile_s = time.perf_counter() - t0
    run_s = _median_time(lambda: aj.simulate(s), reps)
    steps = int(round(s.sim.duration_s / s.sim.dt_s))
    return dict(what="single", compile_plus_first_s=round(compile_s, 3), median_s=round(run_s, 4),
                steps=steps, steps_per_s=round(steps / run_s))


def batch_scenarios(n, seed=0):
    rng = np.random.default_rng(seed)
    return jnp.asarray(rng.uniform(3.0, 8.0, n)), jnp.asarray(rng.uniform(2.0, 4.0, n))


def metrics_of(pitch_deg, drag_area_m2):
    s = aj.default_scenario()
    s = dataclasses.replace(s, carrier=dataclasses.replace(s.carrier, pitch_deg=pitch_deg),
                            chute=dataclasses.replace(s.chute, drag_area_m2=drag_area_m2))
    return aj.metrics(aj.simulate(s, axis_name="batch"))


def bench_batch(n, reps):
    pitch, ca = batch_scenarios(n)
    f = jax.jit(jax.vmap(metrics_of, axis_name="batch"))
    t0 = time.perf_counter()
    jax.block_until_ready(f(pitch, ca))
    compile_s = time.perf_counter() - t0
    run_s = _median_time(lambda: f(pitch, ca), reps)
    steps = int(round(aj.default_scenario().sim.duration_s / aj.default_scenario().sim.dt_s))
    return dict(what=f"batch {n}", compile_plus_first_s=round(compile_s, 3), median_s=round(run_s, 4),
                per_scenario_ms=round(1e3 * run_s / n, 3), scenario_steps_per_s=round(n * steps / run_s))


def bench_mjx_single(reps):
    from airlaunch_jax.crosscheck.mjx import MJX_TIMESTEP_S, mjx_simulate
    s = aj.default_scenario()
    t0 = time.perf_counter()
    jax.block_until_ready(mjx_simulate(s))
    compile_s = time.perf_counter() - t0
    run_s = _median_time(lambda: mjx_simulate(s), reps)
    steps = int(round(s.sim.duration_s / MJX_TIMESTEP_S))
    return dict(what="mjx single", compile_plus_first_s=round(compile_s, 3), median_s=round(run_s, 4),
                steps=steps, steps_per_s=round(steps / run_s))


def bench_mjx_batch(n, reps):
    """`batched_mjx_metrics`: jit(vmap) of MJX rollouts over the same batch as `bench_batch`."""
    from airlaunch_jax.crosscheck.mjx import MJX_TIMESTEP_S, batched_mjx_metrics
    s = aj.default_scenario()
    pitch, ca = batch_scenarios(n)
    t0 = time.perf_counter()
    jax.block_until_ready(batched_mjx_metrics(s, pitch, ca))
    compile_s = time.perf_counter() - t0
    run_s = _median_time(lambda: batched_mjx_metrics(s, pitch, ca), reps)
    steps = int(round(s.sim.duration_s / MJX_TIMESTEP_S))
    return dict(what=f"mjx batch {n}", compile_plus_first_s=round(compile_s, 3), median_s=round(run_s, 4),
                per_scenario_ms=round(1e3 * run_s / n, 3), scenario_steps_per_s=round(n * steps / run_s))


def run_probe(probe_dir, sizes):
    script = os.path.join(probe_dir, "naive_probe.py")
    if not os.path.exists(script):
        return []
    out = subprocess.run([sys.executable, script, *map(str, sizes)], capture_output=True, text=True)
    rows = []
    for line in out.stdout.splitlines():
        if line.startswith("{"):
            r = json.loads(line)
            rows.append(dict(what=f"baseline probe n={r['n']}", median_s=r["median_s"],
                             scenario_steps_per_s=round(r["sample_steps_per_s"])))
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, nargs="*", default=[64, 1024])
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--probe", default=None, help="folder with the baseline probe script")
    ap.add_argument("--mjx", action="store_true", help="also time MuJoCo MJX (single and the same batches)")
    ap.add_argument("--mjx-batch", type=int, nargs="*", default=None,
                    help="batch sizes for MJX (default: those of --batch)")
    ap.add_argument("--out", default=None, help="Markdown file for the table")
    args = ap.parse_args(argv)
    info = machine()
    print(json.dumps(dict(machine=info)), flush=True)
    rows = [bench_single(args.reps)]
    print(json.dumps(rows[-1]), flush=True)
    for n in args.batch:
        rows.append(bench_batch(n, max(1, args.reps // 2)))
        print(json.dumps(rows[-1]), flush=True)
    if args.mjx:
        rows.append(bench_mjx_single(max(1, args.reps // 2)))
        print(json.dumps(rows[-1]), flush=True)
        for n in (args.batch if args.mjx_batch is None else args.mjx_batch):
            rows.append(bench_mjx_batch(n, 1))
            print(json.dumps(rows[-1]), flush=True)
    if args.probe:
        probe = run_probe(args.probe, [1] + list(args.batch))
        for r in probe:
            print(json.dumps(r), flush=True)
        rows += probe
    if args.out:
        cols = ["what", "compile_plus_first_s", "median_s", "per_scenario_ms", "steps_per_s",
                "scenario_steps_per_s"]
        lines = [f"Machine: {info['cpu']} ({info['cores']} cores), backend {info['backend']}, "
                 f"jax {info['jax']}.", "", "| " + " | ".join(cols) + " |",
                 "|" + "---|" * len(cols)]
        for r in rows:
            lines.append("| " + " | ".join(str(r.get(c, "")) for c in cols) + " |")
        os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
        with open(args.out, "w") as f:
            f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
