"""The nested Monte Carlo on a GPU, in one command: the 1,000 x 1,000 run timed, the designs
compared over fresh samples of both kinds, the value of knowing the CG checked by running
again with it fixed, and the held-back known answer at scale.

    python -m benchmarks.nested_round --out DIR [--budget-s 540] [--designs results/robust_designs.json]

Steps, in order, each skipped when the time left is under its estimate; DIR/nested_round.md
and DIR/nested_round.json are rewritten after each:
1. `time`: 1,000 epistemic draws x 1,000 flights of the default, seed 0 (the first call,
   with its compilation), then seed 1 in the same process; the band and what to measure next
   from the seed-0 run (1,000 draws), with its p-box and bar figures.
2. `designs`: each design of `--designs` (`studies.robust train`) over fresh samples, seed 1:
   10,000 flights at the epistemic mean and 200 draws x 1,000 flights.
3. `fixed`: the CG known, at the 10 / 50 / 90 % points of step 1's draws, the others drawn
   given it (`fix_epistemic`): 200 draws x 1,000 flights each, the band's 90 % width against
   the conditioning estimate of step 1.
4. `known`: the known answer of tests/test_nested.py at 50 draws x 2,000 flights: each draw's
   probability from bisection on the CG against its Wilson interval.
"""
import argparse
import json
import math
import os
import sys
import time

import numpy as np

STEP_ESTIMATE_S = {"time": 150, "designs": 150, "fixed": 120, "known": 130}
FULL = {"block": 524288, "small_block": 131072, "plain": 10_000, "draws": 200, "nested": 1000, "known": (50, 2000)}
SMALL = {"block": 16, "small_block": 16, "plain": 32, "draws": 4, "nested": 16, "known": (3, 32)}


def parser():
    """The command line of `python -m benchmarks.nested_round`."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--budget-s", type=float, default=540.0)
    ap.add_argument("--designs", default="results/robust_designs.json")
    ap.add_argument("--draws", type=int, default=1000)
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--small", action="store_true", help="a smoke run on the CPU: every size cut down")
    ap.add_argument("--steps", nargs="+", default=["time", "designs", "fixed", "known"],
                    choices=["time", "designs", "fixed", "known"], help="the steps to run (default: all)")
    return ap


def main(argv=None):
    args = parser().parse_args(argv)
    Z = SMALL if args.small else FULL
    if args.small:
        args.draws, args.n = 4, 16
        STEP_ESTIMATE_S.update({k: 0 for k in STEP_ESTIMATE_S})
    t_start = time.perf_counter()
    os.makedirs(args.out, exist_ok=True)
    import jax
    import airlaunch_jax as aj
    from airlaunch_jax.montecarlo import monte_carlo
    from airlaunch_jax.montecarlo.nested import band, fix_epistemic, value_of_knowing, value_table
    from airlaunch_jax.pictures.nested import plot_pbox, plot_value_of_knowing
    dev = jax.devices()[0]
    report = {"device": f"{dev.platform} {getattr(dev, 'device_kind', '')}", "jax": jax.__version__, "steps": {}}
    md = [f"# Nested Monte Carlo on {report['device']} (jax {jax.__version__})", ""]
    s, d, e = aj.default_scenario(), aj.default_dispersions(), aj.default_epistemic()
    CG = "vehicle.cg_from_nozzle_fraction"

    def left():
        return args.budget_s - (time.perf_counter() - t_start)

    def save():
        with open(os.path.join(args.out, "nested_round.json"), "w") as f:
            json.dump(report, f, indent=1, default=float)
        with open(os.path.join(args.out, "nested_round.md"), "w") as f:
            f.write("\n".join(md) + "\n")

    def say(line):
        print(line, flush=True)

    # 1. the 1,000 x 1,000 run, timed
    first = None
    if "time" in args.steps and left() > STEP_ESTIMATE_S["time"]:
        say(f"step time: {args.draws} x {args.n} nested, seed 0")
        t0 = time.perf_counter()
        first = monte_carlo(s, d, args.n, seed=0, epistemic=e, n_epistemic=args.draws, block_size=Z["block"],
                            progress=say)
        t_first = time.perf_counter() - t0
        t0 = time.perf_counter()
        second = monte_carlo(s, d, args.n, seed=1, epistemic=e, n_epistemic=args.draws, block_size=Z["block"],
                             progress=say)
        t_second = time.perf_counter() - t0
        b, b1 = band(first), band(second)
        knowing = value_of_knowing(first, e, {CG: 0.001})
        report["steps"]["time"] = {"rows": first.n, "first_call_s": t_first, "second_run_s": t_second,
                                   "flights_per_s": first.n / t_second, "band_seed0": b.table(),
                                   "band_seed1": b1.table(), "knowing": knowing,
                                   "p_seed0": b.p.tolist(), "p_seed1": b1.p.tolist(),
                                   "theta_seed0": {k: v.tolist() for k, v in first.draw_values().items()}}
        md += [f"## 1. {args.draws:,} x {args.n:,}, timed", "",
               f"{first.n:,} flights ({args.draws} epistemic draws x {args.n} flights, blocks of {Z['block']:,}): "
               f"{t_first:.1f} s with compilation (seed 0), {t_second:.1f} s compiled (seed 1): "
               f"{first.n / t_second:,.0f} flights/s.", "", "Seed 0:", "", b.table(), "", "Seed 1:", "", b1.table(), "",
               f"What to measure next ({args.draws:,} draws, seed 0; the CG measured to 0.001 of the length):", "",
               value_table(knowing), ""]
        rows = [("draws x flights", f"{b.n_draws} x {b.n_per_draw}"), ("median", f"{b.median:.3f}"),
                ("5 % point (95 % confidence)", f"{b.at_least:.3f}"), ("95 % point", f"{b.q95:.3f}"),
                ("mean (pooled)", f"{b.mean:.3f}"), ("inner noise (std)", f"{b.sampling_std:.3f}")]
        row = {"what": f"nested {args.draws} x {args.n}", "n": first.n, "block": Z["block"],
               "compile_plus_first_s": round(t_first, 2), "run_s": round(t_second, 4),
               "extractions_per_s": round(first.n / t_second, 1),
               "sample_steps_per_s": float(f"{first.n * round(s.sim.duration_s / s.sim.dt_s) / t_second:.3g}")}
        with open(os.path.join(args.out, "rows.jsonl"), "a") as f:      # a row of the GPU round's table
            f.write(json.dumps(row) + "\n")
        plot_pbox(b.p, b.lo, b.hi, os.path.join(args.out, "mc_pbox_1000.png"), at_least=b.at_least, table_rows=rows,
                  title=f"Default: success probability over {b.n_draws} epistemic draws ({report['device']})")
        plot_value_of_knowing(knowing, os.path.join(args.out, "mc_value_of_knowing_1000.png"))
        save()

    # 2. the designs over fresh samples of both kinds
    if "designs" in args.steps and os.path.exists(args.designs) and left() > STEP_ESTIMATE_S["designs"]:
        from airlaunch_jax.studies.robust import evaluate, table
        with open(args.designs) as f:
            designs = json.load(f)["designs"]
        say(f"step designs: {', '.join(designs)}")
        t0 = time.perf_counter()
        rows = evaluate(designs, n=Z["plain"], draws=Z["draws"], n_nested=Z["nested"], seed=1, progress=say)
        report["steps"]["designs"] = {"rows": rows, "seconds": time.perf_counter() - t0}
        md += ["## 2. Designs over fresh samples of both kinds", "", table(rows, Z["plain"], Z["draws"], Z["nested"]), ""]
        save()

    # 3. the CG known: the band by running again, against the conditioning estimate
    if "fixed" in args.steps and first is not None and left() > STEP_ESTIMATE_S["fixed"]:
        say("step fixed: the CG known")
        cgs = np.quantile(first.draw_values()[CG], [0.1, 0.5, 0.9])
        est = next(r for r in report["steps"]["time"]["knowing"] if r["path"] == CG)
        out = []
        for v in cgs:
            s2, d2, e2 = fix_epistemic(s, d, e, CG, float(v))
            r = monte_carlo(s2, d2, Z["nested"], seed=2, epistemic=e2, n_epistemic=Z["draws"],
                            block_size=Z["small_block"], progress=say)
            bb = band(r)
            out.append({"cg": float(v), "width": bb.q95 - bb.q05, "median": bb.median, "q05": bb.q05, "q95": bb.q95})
        report["steps"]["fixed"] = {"runs": out, "conditioning_width": est["width_known"], "width_now": est["width"]}
        md += ["## 3. The CG known: running again against conditioning", "",
               f"Conditioning the {args.draws:,} x {args.n:,} run on the CG: the band's 90 % width {est['width']:.3f} "
               f"becomes {est['width_known']:.3f} if the CG were known. Running again with the CG fixed "
               f"({Z['draws']} draws x {Z['nested']:,} flights each, the other parameters drawn given it, seed 2):", "",
               "| CG fixed at (its draws' point) | 5 % | median | 95 % | 90 % width |", "|---|---:|---:|---:|---:|"]
        for q, o in zip((10, 50, 90), out):
            md.append(f"| {o['cg']:.5f} ({q} %) | {o['q05']:.3f} | {o['median']:.3f} | {o['q95']:.3f} | {o['width']:.3f} |")
        md += ["", f"Mean width of the three: {np.mean([o['width'] for o in out]):.3f}.", ""]
        save()

    # 4. the known answer at scale
    if "known" in args.steps and left() > STEP_ESTIMATE_S["known"]:
        say("step known: bisection against 50 x 2,000")
        report["steps"]["known"] = known_answer(s, *Z["known"], Z["small_block"])
        k = report["steps"]["known"]
        md += [f"## 4. Held-back known answer, {k['draws']} draws x {k['rows'] // k['draws']:,} flights", "",
               "Only the CG scatters (normal, std 0.003 about an unknown CG, uniform 0.436-0.452) and the crossflow "
               "factor is unknown too (Jorgensen's 0.671 +- 0.035); no gusts. Each draw's success probability in "
               "closed form from the window's edges in CG, found by bisection on that one input:", "",
               f"- samples whose verdict differs from 'CG inside the draw's edges': {k['mismatches']} of {k['rows']}",
               f"- draws whose exact probability lies inside their 95 % Wilson interval: {k['inside']} of {k['draws']}",
               f"- largest |estimate - exact|: {k['max_abs_error']:.4f} (largest Wilson half-width {k['max_half']:.4f})",
               ""]
        save()
    report["seconds"] = time.perf_counter() - t_start
    save()
    say(f"done in {report['seconds']:.0f} s")


def known_answer(s, K, n, block):
    import jax
    import jax.numpy as jnp
    import airlaunch_jax as aj
    from airlaunch_jax.model.dispersions import Normal, TruncatedNormal, Uniform, set_path
    from airlaunch_jax.model.epistemic import Epistemic
    from airlaunch_jax.montecarlo import monte_carlo
    from airlaunch_jax.montecarlo.nested import band_of_counts
    from airlaunch_jax.montecarlo.program import batch_options
    from airlaunch_jax.sim.metrics import metrics_of_running
    from airlaunch_jax.sim.trajectory import run_to_end
    CG, ETA = "vehicle.cg_from_nozzle_fraction", "aero.crossflow_factor"
    disp = aj.Dispersions({CG: Normal(0.4428, 0.003)})
    epi = Epistemic({CG: Uniform(0.436, 0.452), ETA: TruncatedNormal(0.6714, 0.035, 0.5, 0.85)})
    r = monte_carlo(s, disp, n, seed=2, epistemic=epi, n_epistemic=K, block_size=block, progress=False)
    eta, theta = r.draw_values()[ETA], r.draw_values()[CG]
    opts = batch_options()

    def one(cg, e):
        sc = set_path(set_path(s, CG, cg), ETA, e)
        return metrics_of_running(run_to_end(sc, jax.random.key(0), options=opts)).ignition_pitch_deg
    pitch = jax.jit(jax.vmap(one))
    edges = np.array([75.0, 90.0])
    e2 = jnp.repeat(jnp.asarray(eta, jnp.float32), 2)
    lo, hi = np.full((K, 2), 0.41), np.full((K, 2), 0.48)
    f = lambda c: np.asarray(pitch(jnp.asarray(c.ravel(), jnp.float32), e2), float).reshape(K, 2) - edges
    f_lo, f_hi = f(lo), f(hi)
    assert np.all(np.sign(f_lo) != np.sign(f_hi)), "edges not bracketed"
    for _ in range(24):            # float32: the CG resolves to about 1e-8
        mid = 0.5 * (lo + hi)
        fm = f(mid)
        same = np.sign(fm) == np.sign(f_lo)
        lo, f_lo = np.where(same, mid, lo), np.where(same, fm, f_lo)
        hi = np.where(same, hi, mid)
    c = np.sort(0.5 * (lo + hi), axis=1)
    cg = np.asarray(r.inputs[CG], float).reshape(K, n)
    ok = np.asarray(r.success).reshape(K, n)
    inside = (cg > c[:, :1]) & (cg < c[:, 1:])
    near = np.min(np.abs(cg[..., None] - c[:, None, :]), axis=-1) < 1e-6
    phi = lambda z: 0.5 * (1.0 + math.erf(z / math.sqrt(2.0)))
    exact = np.array([phi((c[k, 1] - theta[k]) / 0.003) - phi((c[k, 0] - theta[k]) / 0.003) for k in range(K)])
    b = band_of_counts(*r.draw_counts())
    return {"rows": int(r.n), "draws": K, "mismatches": int(np.sum((ok != inside) & ~near)),
            "near_edges": int(near.sum()), "inside": int(np.sum((b.lo <= exact) & (exact <= b.hi))),
            "max_abs_error": float(np.max(np.abs(b.p - exact))), "max_half": float(np.max(0.5 * (b.hi - b.lo))),
            "exact": exact.tolist(), "estimates": b.p.tolist()}


if __name__ == "__main__":
    sys.exit(main())
