"""Nominal against robust designs, over both kinds of uncertainty: each optimum's success
probability over fresh samples, flight to flight and over what we do not know.

Three designs of carrier pitch and drag area, around the default scenario:
- nominal: the loss of the one default flight;
- robust (aleatory): the mean loss over `n_train` flights of the shipped dispersions, with the
  chance constraint on their smooth failure probability (seed 0);
- robust (both): the mean loss over `k_train` epistemic draws x `n_train` flights each, with
  the chance constraint on the worst `tail` of the draws (`optimise(..., epistemic=)`).
Each is then run twice with fresh samples (seed 1, disjoint from the training draws): a plain
Monte Carlo of `n` flights at the epistemic mean (the default scenario), and a nested run of
`draws` x `n_nested`, whose 5 % point of the draws' success probability is the stated
criterion (with its order-statistic interval).

    python -m airlaunch_jax.studies.robust train --out results/robust_designs.json
    python -m airlaunch_jax.studies.robust evaluate --designs results/robust_designs.json \\
        --n 10000 --draws 100 --n-nested 1000 --out results/optimise_robust.md
"""
import argparse
import json
import time

from .. import default_dispersions, default_scenario, monte_carlo
from ..design.optimise import dispersions_about, optimise
from ..model.dispersions import set_path
from ..model.epistemic import default_epistemic

VARIABLES = {"carrier.pitch_deg": (3.0, 8.0), "chute.drag_area_m2": (1.0, 6.0)}


def train(n_train=32, k_train=8, n_train_nested=8, steps=15, nominal_steps=60, tail=0.1):
    """{design: {"values", "converged", "loss", "seconds", "steps"}} for the three designs."""
    s, d, e = default_scenario(), default_dispersions(), default_epistemic()
    out = {}
    for name, kwargs in (("nominal", dict(steps=nominal_steps)),
                         ("robust (aleatory)", dict(dispersions=d, n_samples=n_train, steps=steps)),
                         ("robust (both)", dict(dispersions=d, n_samples=n_train_nested, steps=steps, epistemic=e,
                                                n_epistemic=k_train, tail=tail))):
        t0 = time.perf_counter()
        opt = optimise(s, VARIABLES, **kwargs)
        out[name] = {"values": opt.values, "converged": opt.converged, "loss": opt.loss,
                     "seconds": time.perf_counter() - t0, "steps": len(opt.history),
                     "training": {k: v for k, v in kwargs.items() if k in ("n_samples", "steps", "n_epistemic", "tail")}}
    return out


def evaluate(designs, n=10_000, draws=100, n_nested=1000, seed=1, progress=True):
    """Rows of the comparison, one per design, over fresh samples of both kinds."""
    from ..montecarlo.nested import band
    s, d, e = default_scenario(), default_dispersions(), default_epistemic()
    rows = []
    for name, info in designs.items():
        values = info["values"]
        scen = s
        for p, v in values.items():
            scen = set_path(scen, p, float(v))
        disp = dispersions_about(d, values)
        t0 = time.perf_counter()
        plain = monte_carlo(scen, disp, n, seed=seed, progress=progress)
        nested = monte_carlo(scen, disp, n_nested, seed=seed, epistemic=e, n_epistemic=draws, progress=progress)
        b = band(nested)
        rows.append({"design": name, "values": values, "converged": info.get("converged"),
                     "plain_p": plain.success_probability, "plain_interval": plain.success_interval,
                     "q05": b.q05, "q05_interval": b.at_least_interval, "median": b.median, "mean": b.mean,
                     "q95": b.q95, "seconds": time.perf_counter() - t0})
    return rows


def table(rows, n, draws, n_nested):
    lines = [f"Fresh samples (seed 1) around each design: {n:,} flights at the epistemic mean (aleatory only) "
             f"and a nested run of {draws} epistemic draws x {n_nested:,} flights. The stated criterion is the "
             "5 % point of the draws' success probability (at least this with 95 % confidence over what we "
             "do not know), with its order-statistic 95 % interval.", "",
             "| design | carrier pitch (deg) | drag area (m^2) | converged | aleatory only: success [95 % Wilson] | "
             "5 % point over the draws [95 % interval] | median | mean | 95 % point |",
             "|---|---:|---:|---|---|---|---:|---:|---:|"]
    for r in rows:
        v = r["values"]
        lo, hi = r["plain_interval"]
        qlo, qhi = r["q05_interval"]
        lines.append(f"| {r['design']} | {v['carrier.pitch_deg']:.3f} | {v['chute.drag_area_m2']:.3f} | "
                     f"{r['converged']} | {r['plain_p']:.4f} [{lo:.4f}, {hi:.4f}] | {r['q05']:.3f} "
                     f"[{qlo:.3f}, {qhi:.3f}] | {r['median']:.3f} | {r['mean']:.3f} | {r['q95']:.3f} |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="what", required=True)
    t = sub.add_parser("train", help="optimise the three designs; write their values as JSON")
    t.add_argument("--n-train", type=int, default=32, help="flights in the aleatory robust loss")
    t.add_argument("--k-train", type=int, default=8, help="epistemic draws in the robust-both loss")
    t.add_argument("--n-train-nested", type=int, default=8, help="flights per draw in the robust-both loss")
    t.add_argument("--steps", type=int, default=15, help="robust optimiser steps")
    t.add_argument("--nominal-steps", type=int, default=60)
    t.add_argument("--tail", type=float, default=0.1, help="the worst fraction of draws the constraint holds on")
    t.add_argument("--out", default="results/robust_designs.json")
    ev = sub.add_parser("evaluate", help="fresh samples of both kinds around each design; a markdown table")
    ev.add_argument("--designs", default="results/robust_designs.json")
    ev.add_argument("--n", type=int, default=10_000)
    ev.add_argument("--draws", type=int, default=100)
    ev.add_argument("--n-nested", type=int, default=1000)
    ev.add_argument("--out", default="results/optimise_robust.md")
    args = p.parse_args(argv)
    if args.what == "train":
        t0 = time.perf_counter()
        designs = train(args.n_train, args.k_train, args.n_train_nested, args.steps, args.nominal_steps, args.tail)
        with open(args.out, "w") as f:
            json.dump({"designs": designs, "seconds": time.perf_counter() - t0}, f, indent=1)
        print(json.dumps(designs, indent=1))
        return
    with open(args.designs) as f:
        designs = json.load(f)["designs"]
    rows = evaluate(designs, args.n, args.draws, args.n_nested)
    text = table(rows, args.n, args.draws, args.n_nested)
    print(text)
    with open(args.out, "w") as f:
        f.write(text)


if __name__ == "__main__":
    main()
