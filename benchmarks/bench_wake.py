"""Cost of the fitted CFD wake against the analytic one, side by side in one run.

For each wake: the first call of `simulate` on the default scenario (trace, compile, run)
and the median wall time of one 12 s flight after it, alternating the two wakes on every
repetition so that a busy machine slows both alike; then their ratio (acceptance: the
fitted wake at most 1.5x the analytic).

The pair is timed twice: in this process, free to use every core, and in a child process
held to one core (its CPU affinity set before it starts). The two differ because of how
XLA's CPU runtime runs a program: it executes a loop body's operations one after the other
only while every buffer they touch is small (at most 512 bytes, a fixed threshold of the
runtime, with no flag), and otherwise as a dependency graph whose independent operations it
hands to other threads. The analytic flight touches only small buffers; the fitted one reads
the spline's coefficient table (830 kB) inside the step, so its step becomes such a graph,
and on two cores the hand-offs cost more than they save. On one core the hand-offs are
nearly free and the spline's own cost is left (benchmarks/RESULTS.md).

    python -m benchmarks.bench_wake --reps 15 --out results/bench_wake.md
"""
import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time

import jax
import numpy as np

import airlaunch_jax as aj
from airlaunch_jax.wake.fit import load_fitted_wake, shipped_wake

from .bench_simulate import emit, machine_line


def _time(fn):
    t0 = time.perf_counter()
    jax.block_until_ready(fn())
    return time.perf_counter() - t0


def measure(reps, wake_path=None):
    """{wake: (first call s, median flight s)} and the ratio of the medians."""
    base = aj.default_scenario()
    fitted = shipped_wake() if wake_path is None else load_fitted_wake(wake_path)
    cases = {"analytic": base,
             "fitted CFD": dataclasses.replace(base, aero=dataclasses.replace(base.aero, wake=fitted))}
    first = {name: _time(lambda s=s: aj.simulate(s).pitch_deg) for name, s in cases.items()}
    runs = {name: [] for name in cases}
    for _ in range(reps):
        for name, s in cases.items():
            runs[name].append(_time(lambda s=s: aj.simulate(s).pitch_deg))
    med = {name: float(np.median(v)) for name, v in runs.items()}
    return dict(first=first, median=med, ratio=med["fitted CFD"] / med["analytic"])


def _child(reps, wake_path, one_core=False, loop_bytes=0):
    """`measure` in a child process: held to the first core this process may use (its affinity
    set before it imports JAX, so every thread it starts inherits it), or with small loops
    compiled as one function (`aj.cpu_loop_kernels(loop_bytes)`, before its first computation)."""
    child_args = ["--reps", str(reps), "--json"] + (["--wake", wake_path] if wake_path else [])
    pin = f"import os; os.sched_setaffinity(0, {{{min(os.sched_getaffinity(0))}}}); " if one_core else ""
    loops = (f"from airlaunch_jax.sim.cpu_loops import cpu_loop_kernels; cpu_loop_kernels({int(loop_bytes)}); "
             if loop_bytes else "")
    p = subprocess.run([sys.executable, "-c", pin + loops + f"from benchmarks.bench_wake import main; main({child_args!r})"],
                       capture_output=True, text=True, check=True,
                       cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    return json.loads(p.stdout.strip().splitlines()[-1])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reps", type=int, default=15)
    p.add_argument("--wake", default=None, help="fitted wake .npz (default: the shipped CFD fit)")
    p.add_argument("--out", default=None, help="Markdown table to write")
    p.add_argument("--json", action="store_true", help="print this process's measurement as JSON only")
    p.add_argument("--cpu-loop-kernels", type=int, default=0, metavar="BYTES",
                   help="also time the pair in a child process with small loops compiled as one function "
                        "(`aj.cpu_loop_kernels(BYTES)`; 0, the default: not timed)")
    args = p.parse_args(argv)
    if args.json:
        print(json.dumps(measure(args.reps, args.wake)))
        return None
    cores = len(os.sched_getaffinity(0))
    results = {f"{cores} cores (this process)": measure(args.reps, args.wake),
               "1 core (a child process held to it)": _child(args.reps, args.wake, one_core=True)}
    if args.cpu_loop_kernels:
        results[f"{cores} cores, loops of < {args.cpu_loop_kernels:,} B as one function (a child process)"] = _child(
            args.reps, args.wake, loop_bytes=args.cpu_loop_kernels)
    rows = "".join(f"| {where} | {name} | {r['first'][name]:.1f} | {1e3 * r['median'][name]:.0f} | "
                   f"{'**%.2fx**' % r['ratio'] if name != 'analytic' else ''} |\n"
                   for where, r in results.items() for name in r["median"])
    text = (f"{machine_line()}. One default simulation (12 s of flight at 10 ms), median of {args.reps} "
            f"alternating runs after the first call; `python -m benchmarks.bench_wake --reps {args.reps}"
            f"{f' --cpu-loop-kernels {args.cpu_loop_kernels}' if args.cpu_loop_kernels else ''}`.\n\n"
            "| cores | wake | first call (s) | one flight (ms) | fitted / analytic |\n|---|---|---:|---:|---:|\n"
            + rows + "\nLimit: 1.5x. Why the cores differ: the module's docstring; loops as one function: "
            "benchmarks/RESULTS.md, \"Small loops as one function\".\n")
    emit(text, args.out)
    return {k: r["ratio"] for k, r in results.items()}


if __name__ == "__main__":
    main()
