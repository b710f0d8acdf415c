"""What each option of the paper's future work costs a flight, side by side with the default
in the same run (one process, the same machine, the same float precision).

    python -m benchmarks.bench_options [--reps 5] [--out results/bench_options.md]

Each variant is the default scenario with one option switched on. A flight is timed after its
compilation (the median of `reps` runs of `simulate`), and so is its compilation. The riser with
mass needs a shorter step (its line's stiffest mode), so its flight holds more steps. The table
gives the cost of a flight, which is what an engineer pays, and the cost of a step, which is what
the option adds to the equations.
"""
import argparse
import dataclasses
import time

import jax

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
        ("chute.riser_segments = 2", with_line(base, 2, 0.1)),
        ("chute.riser_segments = 4", with_line(base, 4, 0.1)),
        ("chute.riser_segments = 8", with_line(base, 8, 0.1)),
    ]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    rows = []
    for name, sc in variants():
        t0 = time.perf_counter()
        jax.block_until_ready(aj.simulate(sc))
        first = time.perf_counter() - t0
        run = _median_time(lambda: aj.simulate(sc), a.reps)
        steps = int(round(sc.sim.duration_s / sc.sim.dt_s))
        rows.append((name, sc.sim.dt_s, steps, first, run, run / steps))
        print(f"{name}: {run * 1e3:.1f} ms a flight ({steps} steps), first call {first:.1f} s", flush=True)
    base_run, base_step = rows[0][4], rows[0][5]
    lines = ["# What each option costs a flight", "",
             f"`python -m benchmarks.bench_options --reps {a.reps}`. {machine_line()}, float32, one flight "
             "(`simulate`), the median of the runs after the first; the first call includes compilation.", "",
             "| variant | step (ms) | steps | first call (s) | a flight (ms) | x default | a step (us) | x default |",
             "|---|---|---|---|---|---|---|---|"]
    for name, dt, steps, first, run, per_step in rows:
        lines.append(f"| {name} | {dt * 1e3:.3g} | {steps} | {first:.1f} | {run * 1e3:.1f} | {run / base_run:.2f} "
                     f"| {per_step * 1e6:.1f} | {per_step / base_step:.2f} |")
    emit("\n".join(lines) + "\n", a.out)


if __name__ == "__main__":
    main()
