"""First and second calls in one process: `optimise` (nominal and robust) and `failure_drivers`,
the second with another start point, bounds, design or spread. The second call reuses the
programs the first compiled (`optimise._program`, `montecarlo._drivers_fn`), so the ratio of
the two is what a later call in a notebook or a study saves.

    python -m benchmarks.bench_reuse [--out results/bench_reuse.md]
"""
import argparse
import dataclasses
import time

import airlaunch_jax as aj
from airlaunch_jax.design.optimise import dispersions_about


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=2, help="optimiser steps per call")
    p.add_argument("--samples", type=int, default=8, help="robust samples; Monte Carlo runs take 64")
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    base, disp = aj.default_scenario(), aj.default_dispersions()
    v1 = {"carrier.pitch_deg": (3.0, 8.0), "chute.drag_area_m2": (1.0, 6.0)}
    v2 = {"carrier.pitch_deg": (3.0, 7.0), "chute.drag_area_m2": (2.0, 6.0)}
    other = dataclasses.replace(base, chute=dataclasses.replace(base.chute, drag_area_m2=4.0))
    around = dispersions_about(disp, {"chute.drag_area_m2": 4.0})
    rows = []

    def pair(what, first, second):
        t1, _ = _timed(first)
        t2, _ = _timed(second)
        rows.append((what, t1, t2))
        print(f"{what}: first {t1:.1f} s, second {t2:.1f} s", flush=True)

    pair("optimise, 2 variables (second: another start point and bounds)",
         lambda: aj.optimise(base, v1, steps=args.steps, progress=False),
         lambda: aj.optimise(other, v2, steps=args.steps, progress=False))
    pair(f"robust optimise, {args.samples} samples (second: another start, dispersions recentred on it)",
         lambda: aj.optimise(base, v1, dispersions=disp, n_samples=args.samples, steps=args.steps, progress=False),
         lambda: aj.optimise(other, v2, dispersions=around, n_samples=args.samples, steps=args.steps,
                             progress=False))
    r1 = aj.monte_carlo(base, disp, 64, seed=1, progress=False)
    r2 = aj.monte_carlo(other, around, 64, seed=2, progress=False)
    pair("failure_drivers, 8 gradients (second: another design, spread and run)",
         lambda: aj.failure_drivers(base, disp, r1, n_grad=8, chunk_size=8),
         lambda: aj.failure_drivers(other, around, r2, n_grad=8, chunk_size=8))
    from .bench_simulate import emit, machine_line
    lines = [machine_line(), "", "| call | first (s) | second (s) | first / second |", "|---|---:|---:|---:|"]
    lines += [f"| {w} | {a:.1f} | {b:.1f} | {a / b:.0f}x |" for w, a, b in rows]
    emit("\n".join(lines) + "\n", args.out)


if __name__ == "__main__":
    main()
