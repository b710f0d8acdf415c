"""What each option of the paper's future work costs a flight, side by side with the default
in the same run (one process, the same machine, the same float precision).

    python -m benchmarks.bench_options [--reps 5] [--out results/bench_options.md]

Each variant is the default scenario with one option switched on. A flight is timed after its
compilation (the median of `reps` runs of `simulate`, the variants taken in turn each round),
and so is its compilation. An option that changes the flight changes what it costs too: the
moving carrier's vehicle leaves the hold sooner, and a step clear of the hold skips contact. The riser with
mass needs a shorter step (its line's stiffest mode), so its flight holds more steps. The table
gives the cost of a flight, which is what an engineer pays, and the cost of a step, which is what
the option adds to the equations.
"""
import argparse
import dataclasses
import time

import jax
import numpy as np

import airlaunch_jax as aj
from airlaunch_jax.studies.future import with_line

from .bench_simulate import _median_time, emit, machine_line


def variants():
    base = aj.default_scenario()
    return [
        ("default (all options off)", base),
        ("carrier_motion = CarrierMotion()", dataclasses.replace(base, carrier_motion=aj.CarrierMotion())),
        ("chute.in_wake = true (analytic wake)", dataclasses.replace(
            base, chute=dataclasses.replace(base.chute, in_wake=True))),
        ("slosh = Slosh() (two tanks)", dataclasses.replace(base, slosh=aj.Slosh())),
        ("chute.riser_segments = 2", with_line(base, 2, 0.1)),
        ("chute.riser_segments = 4", with_line(base, 4, 0.1)),
        ("chute.riser_segments = 8", with_line(base, 8, 0.1)),
    ]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=15)
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    cases = variants()
    first = []
    for name, sc in cases:
        t0 = time.perf_counter()
        jax.block_until_ready(aj.simulate(sc))
        first.append(time.perf_counter() - t0)
    # round robin: every variant once a round, so that the machine's drift falls on all alike
    times = [[] for _ in cases]
    for _ in range(a.reps):
        for k, (_, sc) in enumerate(cases):
            times[k].append(_median_time(lambda: aj.simulate(sc), 1))
    rows = []
    for (name, sc), f, ts in zip(cases, first, times):
        run = float(np.median(ts))
        steps = int(round(sc.sim.duration_s / sc.sim.dt_s))
        rows.append((name, sc.sim.dt_s, steps, f, run, run / steps))
        print(f"{name}: {run * 1e3:.1f} ms a flight ({steps} steps), first call {f:.1f} s", flush=True)
    base_run, base_step = rows[0][4], rows[0][5]
    lines = ["# What each option costs a flight", "",
             f"`python -m benchmarks.bench_options --reps {a.reps}`. {machine_line()}, float32, one flight "
             "(`simulate`), the median of the runs after the first, the variants in turn; the first call "
             "includes compilation.", "",
             "| variant | step (ms) | steps | first call (s) | a flight (ms) | x default | a step (us) | x default |",
             "|---|---|---|---|---|---|---|---|"]
    for name, dt, steps, first, run, per_step in rows:
        lines.append(f"| {name} | {dt * 1e3:.3g} | {steps} | {first:.1f} | {run * 1e3:.1f} | {run / base_run:.2f} "
                     f"| {per_step * 1e6:.1f} | {per_step / base_step:.2f} |")
    emit("\n".join(lines) + "\n", a.out)


if __name__ == "__main__":
    main()
