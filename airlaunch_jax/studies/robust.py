"""Nominal against robust design: each optimum's success probability over fresh dispersed runs.

Optimises carrier pitch and drag area of the default scenario twice, nominally and over
`n_train` dispersed samples (the shipped dispersions, seed 0), then runs a Monte Carlo of
`n` fresh samples (seed 1, disjoint from the training draws) around each optimum, its
dispersed design variables centred on it, and writes the comparison with Wilson intervals.

    python -m airlaunch_jax.studies.robust --n 10000 --n-train 32 --steps 15 --out results/optimise_robust.md
"""
import argparse
import time

from .. import default_dispersions, default_scenario, monte_carlo
from ..design.optimise import dispersions_about, optimise

VARIABLES = {"carrier.pitch_deg": (3.0, 8.0), "chute.drag_area_m2": (1.0, 6.0)}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=10_000, help="fresh Monte Carlo samples per design")
    p.add_argument("--n-train", type=int, default=32, help="dispersed samples in the robust loss")
    p.add_argument("--steps", type=int, default=15, help="robust optimiser steps")
    p.add_argument("--nominal-steps", type=int, default=60, help="nominal optimiser steps")
    p.add_argument("--out", default="results/optimise_robust.md")
    args = p.parse_args(argv)
    s, d = default_scenario(), default_dispersions()
    t0 = time.perf_counter()
    designs = {"nominal": optimise(s, VARIABLES, steps=args.nominal_steps),
               "robust": optimise(s, VARIABLES, dispersions=d, n_samples=args.n_train, steps=args.steps)}
    rows = []
    for name, opt in designs.items():
        r = monte_carlo(opt.scenario, dispersions_about(d, opt.values), args.n, seed=1)
        lo, hi = r.success_interval
        fails = {k: int((~v).sum()) for k, v in r.passes.items()}
        rows.append((name, opt, r.success_probability, lo, hi, fails))
    lines = [f"Nominal and robust optima of carrier pitch (3-8 deg) and drag area (1-6 m^2), default "
             f"scenario; robust loss over {args.n_train} dispersed samples (seed 0, {args.steps} steps); each optimum then run "
             f"{args.n} times with fresh draws (seed 1) of the shipped dispersions centred on it. "
             f"{time.perf_counter() - t0:.0f} s in all.", "",
             "| design | carrier pitch (deg) | drag area (m^2) | nominal ignition pitch (deg) | converged | "
             "success probability | 95 % Wilson interval | misses window | no peak in span |",
             "|---|---:|---:|---:|---|---:|---|---:|---:|"]
    for name, opt, p_hat, lo, hi, fails in rows:
        lines.append(f"| {name} | {opt.values['carrier.pitch_deg']:.3f} | {opt.values['chute.drag_area_m2']:.3f} | "
                     f"{float(opt.metrics.ignition_pitch_deg):.2f} | {opt.converged} | {p_hat:.4f} | "
                     f"[{lo:.4f}, {hi:.4f}] | {fails['pitch in window']} | {fails['ignition found']} |")
    text = "\n".join(lines) + "\n"
    print(text)
    with open(args.out, "w") as f:
        f.write(text)


if __name__ == "__main__":
    main()
