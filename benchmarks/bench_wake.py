"""Cost of the fitted CFD wake against the analytic one, side by side in one run.

For each wake: the first call of `simulate` on the default scenario (trace, compile, run)
and the median wall time of one 12 s flight after it, alternating the two wakes on every
repetition so that a busy machine slows both alike; then their ratio (acceptance: the
fitted wake at most 1.5x the analytic).

    python -m benchmarks.bench_wake --reps 15 --out results/bench_wake.md
"""
import argparse
import dataclasses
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


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reps", type=int, default=15)
    p.add_argument("--wake", default=None, help="fitted wake .npz (default: the shipped CFD fit)")
    p.add_argument("--out", default=None, help="Markdown table to write")
    args = p.parse_args(argv)
    base = aj.default_scenario()
    fitted = shipped_wake() if args.wake is None else load_fitted_wake(args.wake)
    cases = {"analytic": base,
             "fitted CFD": dataclasses.replace(base, aero=dataclasses.replace(base.aero, wake=fitted))}
    first = {name: _time(lambda s=s: aj.simulate(s).pitch_deg) for name, s in cases.items()}
    runs = {name: [] for name in cases}
    for _ in range(args.reps):
        for name, s in cases.items():
            runs[name].append(_time(lambda s=s: aj.simulate(s).pitch_deg))
    med = {name: float(np.median(v)) for name, v in runs.items()}
    ratio = med["fitted CFD"] / med["analytic"]
    rows = "".join(f"| {name} | {first[name]:.1f} | {1e3 * med[name]:.0f} |\n" for name in cases)
    text = (f"{machine_line()}. One default simulation (12 s of flight at 10 ms), median of {args.reps} "
            "alternating runs after the first call.\n\n"
            "| wake | first call (s) | one flight (ms) |\n|---|---:|---:|\n" + rows +
            f"\nFitted / analytic: **{ratio:.2f}x** (limit 1.5x).\n")
    emit(text, args.out)
    return ratio


if __name__ == "__main__":
    main()
