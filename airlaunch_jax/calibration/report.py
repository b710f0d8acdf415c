"""What a calibration hands on: the posterior predictive, the calibrated scenario and the
posterior as a dispersion file, and the tables."""
import json
import os

import jax
import jax.numpy as jnp
import numpy as np

from ..crosscheck.mjcf import jax_float64
from ..model.dispersions import Dispersions, Normal, TruncatedNormal, dispersions_to_toml
from ..sim.metrics import NAMES, metrics_of_running
from . import model as _m


def predictive(cal, base, n=64, seed=0, prior=False):
    """The posterior predictive of every experiment: n flights at draws of the posterior (the
    prior's with prior=True) and one at the mode. Returns {"draws": Trajectory (n, E, ...),
    "mode": Trajectory (1, E, ...), "metrics_draws": {name: (n, E)}, "metrics_mode": {name: (E,)}}."""
    dists = [cal.priors.fields[p] for p in cal.paths]
    draws = (np.random.default_rng(seed).standard_normal((n, len(cal.paths))) if prior
             else cal.sample_u(n, seed))
    with jax_float64():
        layout, data = _m.split(cal.experiments, base, cal.paths, dists)
        over = jnp.asarray(data["overrides"], jnp.float64)
        us = jnp.asarray(np.vstack([cal.u[None], draws]), jnp.float64)
        trajs = _m.predict(us, base, over, layout)
        mets = jax.vmap(jax.vmap(metrics_of_running))(trajs.running)
    trajs = jax.tree_util.tree_map(np.asarray, trajs)
    mode = jax.tree_util.tree_map(lambda a: a[:1], trajs)
    draws = jax.tree_util.tree_map(lambda a: a[1:], trajs)
    md = {k: np.asarray(getattr(mets, k)) for k in NAMES}
    return {"draws": draws, "mode": mode, "metrics_draws": {k: v[1:] for k, v in md.items()},
            "metrics_mode": {k: v[0] for k, v in md.items()}}


def posterior_dispersions(cal):
    """The posterior's marginals as a `Dispersions`: a normal at each marginal's mean and std,
    truncated to the prior's support where that is bounded. The correlations are not carried
    (a `Dispersions` draws each field on its own): `posterior.json` holds them."""
    fields, sources = {}, {}
    for p in cal.paths:
        prior = cal.priors.fields[p]
        m, s = cal.mean[p], cal.std[p]
        if isinstance(prior, Normal):
            fields[p] = Normal(m, s)
        else:
            lo, hi = prior.support()
            fields[p] = TruncatedNormal(m, s, lo, hi)
        sources[p] = (f"posterior of airlaunch calibrate: {m:.6g} +- {s:.3g} (prior "
                      f"{_describe(prior)}; the marginal, without the correlations)")
    return Dispersions(fields, sources)


def _describe(dist):
    from ..model.dispersions import describe
    return describe(dist)


def posterior_json(cal):
    """The posterior's numbers as a JSON-ready dict."""
    lam, vec = cal.information
    return {"paths": list(cal.paths), "map": cal.values, "mean": cal.mean, "std": cal.std,
            "covariance": cal.covariance.tolist(), "correlation": cal.correlation.tolist(),
            "u": cal.u.tolist(), "mean_u": cal.centre_u.tolist(), "covariance_u": cal.covariance_u.tolist(),
            "prior_std": cal.prior_std, "std_ratio": cal.std_ratio, "identifiable": cal.identifiable,
            "information_eigenvalues": lam.tolist(), "information_directions": vec.tolist(),
            "converged": cal.converged, "steps": cal.steps, "cost": cal.cost, "seconds": cal.seconds,
            "history": cal.history}


def residual_table(cal):
    """Markdown: per experiment and observation, the count, rms and largest normalised residual."""
    rows = ["| experiment | observation | points | rms residual (std) | largest (std) |", "|---|---|---|---|---|"]
    for name, parts in cal.residuals.items():
        for label, r in parts.items():
            rows.append(f"| {name} | {label} | {r.size} | {np.sqrt(np.mean(r ** 2)):.3f} | "
                        f"{np.max(np.abs(r)):.3f} |")
    return "\n".join(rows)


def write(cal, base, out, n_draws=64, seed=0):
    """Write the calibration's files into `out`; returns their paths."""
    from ..io.scenario_toml import save_scenario
    from ..pictures.calibration import plot_pairs, plot_series
    os.makedirs(out, exist_ok=True)
    written = []
    path = os.path.join(out, "calibrated_scenario.toml")
    save_scenario(cal.scenario, path)
    written.append(path)
    path = os.path.join(out, "posterior_dispersions.toml")
    with open(path, "w") as fh:
        fh.write("# The calibration's posterior marginals (airlaunch calibrate); correlations in posterior.json\n\n")
        fh.write(dispersions_to_toml(posterior_dispersions(cal)))
    written.append(path)
    path = os.path.join(out, "posterior.json")
    with open(path, "w") as fh:
        json.dump(posterior_json(cal), fh, indent=1)
    written.append(path)
    pred = predictive(cal, base, n=n_draws, seed=seed)
    path = os.path.join(out, "calibration.md")
    with open(path, "w") as fh:
        fh.write(summary_markdown(cal, pred))
    written.append(path)
    written.append(plot_series(cal, pred, os.path.join(out, "calibration_series.png")))
    written.append(plot_pairs(cal, os.path.join(out, "calibration_pairs.png"), seed=seed))
    return written


def summary_markdown(cal, pred=None):
    lines = ["# Calibration", "",
             f"{len(cal.experiments)} experiment(s), {len(cal.paths)} field(s); "
             f"{'converged' if cal.converged else 'NOT converged: ' + cal.message} after {cal.steps} "
             f"steps ({len(cal.history)} evaluations, {cal.seconds:.1f} s); -log posterior {cal.cost:.6g}.", "",
             ("## Prior to posterior (Laplace's approximation at the mode)" if cal.method == "laplace" else
              f"## Prior to posterior (importance sampling: {cal.draws_u.shape[0]} prior draws, effective "
              f"sample size {cal.ess:.0f})"), "", cal.table(), "",
             "## What the data identify (eigen-directions of the data's information)", "",
             cal.information_table(), "", "## Residuals at the mode", "", residual_table(cal), ""]
    if pred is not None:
        lines += ["## Predicted metrics (posterior predictive, 5 % / 50 % / 95 %)", "",
                  "| experiment | metric | mode | 5 % | 50 % | 95 % |", "|---|---|---|---|---|---|"]
        for e, exp in enumerate(cal.experiments):
            for k in ("ignition_pitch_deg", "ignition_pitch_rate_dps", "max_pitch_deg", "exit_time_s"):
                d = pred["metrics_draws"][k][:, e]
                q = np.nanpercentile(d, [5, 50, 95]) if np.isfinite(d).any() else [np.nan] * 3
                lines.append(f"| {exp.name} | {k} | {pred['metrics_mode'][k][e]:.4g} | {q[0]:.4g} | "
                             f"{q[1]:.4g} | {q[2]:.4g} |")
        lines.append("")
    return "\n".join(lines)
