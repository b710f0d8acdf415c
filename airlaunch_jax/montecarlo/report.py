"""The Monte Carlo report: a markdown summary of a run, and the folder of tables and figures."""
import os

import numpy as np

from ..model.dispersions import describe
from ..sim.metrics import unit_of
from .stats import RunSummary, summarise
from .store import _head


def report_markdown(result, dispersions, drivers=None, title="Monte Carlo") -> str:
    """The run's summary: success with its interval, failures by criterion, quantiles of every
    metric, the dispersions and (if given) the drivers of failure. `result`: a RunSummary, or
    a MonteCarloResult to summarise."""
    if not isinstance(result, RunSummary):
        result = summarise(result)
    c = result.criteria
    lo, hi = result.success_interval
    n_ok = result.successes
    lines = [f"# {title}", "",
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
    lines += ["", "| dispersed input | distribution | source |", "|---|---|---|"]
    for path, dist in dispersions.fields.items():
        lines.append(f"| `{path}` | {describe(dist)} | {dispersions.sources.get(path, '')} |")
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


def write_report(result, scenario, dispersions, out_dir, drivers=None, title="Monte Carlo", summary=None):
    """summary.md and the four figures (`mc_plots`) in out_dir; returns their paths.

    The counts, quantiles and convergence curve cover every sample (`summarise`, streamed
    from disk for a run kept there); the scatter plots and histograms draw the first
    `FIGURE_SAMPLES` samples of a larger run (`load_head`), so the memory stays bounded."""
    from ..pictures.montecarlo import plot_monte_carlo
    summary = summarise(result) if summary is None else summary
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, "summary.md")
    with open(path, "w") as f:
        f.write(report_markdown(summary, dispersions, drivers, title))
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
    return [path] + list(pngs)
