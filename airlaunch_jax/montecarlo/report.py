"""The Monte Carlo report: a markdown summary of a run, and the folder of tables and figures."""
import os

import numpy as np

from ..model.dispersions import describe
from ..sim.metrics import unit_of
from .stats import RunSummary, summarise
from .store import _head


def report_markdown(result, dispersions, drivers=None, title="Monte Carlo", epistemic=None, band=None,
                    knowing=None) -> str:
    """The run's summary: success with its interval, failures by criterion, quantiles of every
    metric, the dispersions and (if given) the drivers of failure. `result`: a RunSummary, or
    a MonteCarloResult to summarise. A nested run's report adds its epistemic distribution,
    the band (`nested.band`) and, if given, what to measure next (`nested.value_of_knowing`)."""
    if not isinstance(result, RunSummary):
        result = summarise(result)
    c = result.criteria
    lo, hi = result.success_interval
    n_ok = result.successes
    if band is not None:
        lines = [f"# {title}", "",
                 f"Nested run: {band.n_draws} epistemic draws (what we do not know, the same on every "
                 f"flight) x {band.n_per_draw} flights each (what scatters from flight to flight), "
                 f"{result.n} in all, seed {result.seed}.", "",
                 f"**{band.statement()[0].upper() + band.statement()[1:]}.**", "",
                 "![p-box](mc_pbox.png)", "", band.table(), "",
                 "The pooled figures below mix both kinds (every flight of every draw counted alike); "
                 "the band above keeps them apart.", ""]
        if knowing:
            from .nested import default_bins as knowing_bins, value_table
            lines += ["## What to measure next", "",
                      "The band's 90 % width (5 % to 95 % point of the draws' success probability) if one "
                      "parameter were known exactly, by conditioning the nested run on it (the draws binned "
                      f"by its value in {knowing_bins(band.n_draws)} bins of equal count, the width within a bin "
                      "averaged; variance share: the between-bins share of the variance, the first-order "
                      f"Sobol index, +-{2 / band.n_draws ** 0.5:.2f} from the draws' number alone); most "
                      "valuable first.", "",
                      "![what to measure next](mc_value_of_knowing.png)", "", value_table(knowing), ""]
    else:
        lines = []
    lines += ([] if band is not None else [f"# {title}", ""]) + [
             f"{result.n} samples, seed {result.seed}. Success: run finite, every contact held (no "
             f"pass through a surface), ignition found, ignition "
             f"pitch in [{c.pitch_min_deg:g}, {c.pitch_max_deg:g}] deg, |pitch rate at ignition| <= "
             f"{c.max_ignition_rate_dps:g} deg/s, minimum ceiling clearance >= {c.min_clearance_m:g} m, "
             f"separation at ignition >= {c.min_separation_m:g} m.", "",
             f"**Success probability: {result.success_probability:.4f}** ({n_ok} of {result.n}; "
             f"95 % Wilson interval [{lo:.4f}, {hi:.4f}])", "",
             "| criterion | samples failing it | fraction |", "|---|---:|---:|"]
    for name, bad in result.failing.items():
        lines.append(f"| {name} | {bad} | {bad / result.n:.4f} |")
    heads = " | ".join("median" if q == 0.5 else f"{100 * q:g} %" for q in result.quantile_levels)
    lines += ["", f"| metric | unit | {heads} |", "|---|---|" + "---:|" * len(result.quantile_levels)]
    for name, vals in result.quantiles.items():
        lines.append(f"| {name} | {unit_of(name)} | " + " | ".join(f"{v:.4g}" for v in vals) + " |")
    lines += ["", "| dispersed input (flight to flight) | distribution | source |", "|---|---|---|"]
    for path, dist in dispersions.fields.items():
        lines.append(f"| `{path}` | {describe(dist)} | {dispersions.sources.get(path, '')} |")
    if epistemic is not None:
        mom = epistemic.marginal_moments()
        lines += ["", "| epistemic parameter (unknown, fixed per vehicle) | marginal | drawn mean +- std | source |",
                  "|---|---|---|---|"]
        for path, dist in epistemic.marginals.items():
            m, sd = mom[path]
            lines.append(f"| `{path}` | {describe(dist)} | {m:.4g} +- {sd:.3g} | {epistemic.sources.get(path, '')} |")
        for j in epistemic.joints:
            lines += ["", f"Correlated in standard coordinates ({len(j.paths)} paths): {j.source}."]
        both = [p for p in epistemic.paths if p in dispersions.fields]
        if both:
            lines += ["", "Where a path is in both (" + ", ".join(f"`{p}`" for p in both) + "), its flight-to-flight "
                      "scatter is centred on each epistemic draw."]
    if drivers:
        n_g = max(r["n_gradients"] for r in drivers)
        n_r = max(r.get("n_ranked", result.n) for r in drivers)
        over = f"all {n_r}" if n_r >= result.n else f"the first {n_r} (a random subsample: samples are i.i.d. by index)"
        lines += ["", f"Drivers of failure: the pathwise derivative of the smooth success margin "
                  f"(`SuccessCriteria.margin`; 0 at the thresholds, 1 = comfortable) times the input's "
                  f"standard deviation, averaged over {n_g} samples, and Spearman's rank correlation of "
                  f"the input with the margin over {over}.", "",
                  "| rank | input | std | margin change per std | rank correlation |",
                  "|---:|---|---:|---:|---:|"]
        for k, r in enumerate(drivers, 1):
            lines.append(f"| {k} | `{r['path']}` | {r['spread']:.4g} | {r['effect_per_std']:+.4f} | "
                         f"{r['rank_correlation']:+.3f} |")
    return "\n".join(lines) + "\n"


def write_report(result, scenario, dispersions, out_dir, drivers=None, title="Monte Carlo", summary=None,
                 epistemic=None, tolerances=None):
    """summary.md and the four figures (`mc_plots`) in out_dir; returns their paths. A nested
    run (with its `epistemic` distribution) adds the p-box (mc_pbox.png) and, with more than 3
    draws, what to measure next (mc_value_of_knowing.png; `tolerances`: {path: a
    measurement's standard error}).

    The counts, quantiles and convergence curve cover every sample (`summarise`, streamed
    from disk for a run kept there); the scatter plots and histograms draw the first
    `FIGURE_SAMPLES` samples of a larger run (`load_head`), so the memory stays bounded."""
    from ..pictures.montecarlo import plot_monte_carlo
    summary = summarise(result) if summary is None else summary
    os.makedirs(out_dir, exist_ok=True)
    extra, b, knowing = [], None, None
    if result.nested:
        from ..pictures.nested import plot_pbox, plot_value_of_knowing
        from .nested import band, value_of_knowing
        b = band(result)
        rows = [("draws x flights", f"{b.n_draws} x {b.n_per_draw}"), ("median", f"{b.median:.3f}"),
                ("5 % point (95 % confidence)", f"{b.at_least:.3f}"), ("95 % point", f"{b.q95:.3f}"),
                ("mean (pooled)", f"{b.mean:.3f}"), ("inner noise (std)", f"{b.sampling_std:.3f}")]
        extra.append(plot_pbox(b.p, b.lo, b.hi, os.path.join(out_dir, "mc_pbox.png"), at_least=b.at_least,
                               table_rows=rows,
                               title=f"{title}: success probability over {b.n_draws} epistemic draws"))
        if epistemic is not None and b.n_draws > 3 and np.var(b.p) > 0:
            knowing = value_of_knowing(result, epistemic, tolerances)
            extra.append(plot_value_of_knowing(knowing, os.path.join(out_dir, "mc_value_of_knowing.png")))
    path = os.path.join(out_dir, "summary.md")
    with open(path, "w") as f:
        f.write(report_markdown(summary, dispersions, drivers, title, epistemic, b, knowing))
    head = _head(result)
    if head.n < summary.n:
        title = f"{title} (first {head.n:,} of {summary.n:,} samples)".strip()
    inputs = {p: np.asarray(v) for p, v in head.inputs.items()}
    alt = inputs.get("carrier.altitude_m", float(scenario.carrier.altitude_m))
    pngs = plot_monte_carlo({k: np.asarray(v) for k, v in head.metrics_dict().items()}, np.asarray(head.success),
                            inputs, out_dir,
                            window_deg=(result.criteria.pitch_min_deg, result.criteria.pitch_max_deg),
                            clearance_margin_m=result.criteria.min_clearance_m,
                            carrier_altitude_m=alt, title=title,
                            convergence=(summary.convergence_n, summary.convergence_successes))
    return [path] + list(pngs) + extra
