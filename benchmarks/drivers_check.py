"""Do the Monte Carlo's failure drivers read the slope of the mean? The pathwise mean gradient of
the success margin (`failure_drivers`, first 128 samples) against the central finite difference
of the mean margin over every sample, each sample's input moved by +-delta with its gust
realisation kept (common random numbers).

    python -m benchmarks.drivers_check --n 10000 --out results/drivers_check.md [--result DIR]

Both estimate d E[margin] / d(shift of the input), the first only where the margin is
differentiable sample by sample (a sample whose ignition peak appears or vanishes jumps, and
contributes to the difference but not to the derivative). Their standard errors: the
per-sample gradients' spread over sqrt(128); the per-sample differences' spread over
2 delta sqrt(n). z = difference / the two errors combined.
"""
import argparse
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import airlaunch_jax as aj
from airlaunch_jax.model.dispersions import Dispersions, Fixed
from airlaunch_jax.montecarlo import load_result
from airlaunch_jax.montecarlo.drivers import _drivers_fn
from airlaunch_jax.montecarlo.program import BATCH_AXIS, _float_dtype, run_sample, sample_key

PATHS = ("vehicle.cg_from_nozzle_fraction", "chute.drag_area_m2")


def _margin_fn(paths, criteria):
    def margin(i, x, fixed, seed, base):
        values = dict(fixed)
        values.update({p: x[j] for j, p in enumerate(paths)})
        return criteria.margin(run_sample(base, Dispersions({}), values, sample_key(seed, i), BATCH_AXIS))
    return jax.jit(jax.vmap(margin, in_axes=(0, 0, None, None, None), axis_name=BATCH_AXIS))


def _blocks(fn, idx, x, fixed, seed, base, block, progress=None, label=""):
    out = []
    for lo in range(0, len(idx), block):
        hi = min(len(idx), lo + block)
        pad = block - (hi - lo)
        i = np.concatenate([idx[lo:hi], np.repeat(idx[hi - 1:hi], pad)])
        xb = np.concatenate([x[lo:hi], np.repeat(x[hi - 1:hi], pad, 0)])
        out.append(np.asarray(fn(jnp.asarray(i, jnp.int32), jnp.asarray(xb), fixed, seed, base))[: hi - lo])
        if progress and (lo // block) % 20 == 0:
            progress(f"{label}: {hi} of {len(idx)}")
    return np.concatenate(out)


def check(result, dispersions, paths=PATHS, delta_std=0.25, n_grad=128, block=64, progress=None):
    base = aj.default_scenario()
    criteria = result.criteria
    all_paths = [p for p, d in dispersions.fields.items() if not isinstance(d, Fixed)]
    fixed = {p: jnp.asarray(d.value, _float_dtype()) for p, d in dispersions.fields.items() if isinstance(d, Fixed)}
    seed = np.asarray(result.seed, np.uint32)
    x_all = np.stack([np.asarray(result.inputs[p]) for p in all_paths], 1)
    idx = np.asarray(result.index)
    g_fn = _drivers_fn(dispersions.structure, tuple(all_paths), criteria)
    grads = _blocks(g_fn, idx[:n_grad], x_all[:n_grad], fixed, seed, base, block)
    m_fn = _margin_fn(tuple(all_paths), criteria)
    spreads = dispersions.spreads()
    rows = []
    for p in paths:
        j = all_paths.index(p)
        delta = delta_std * spreads[p]
        sides = []
        for sign in (1.0, -1.0):
            x = x_all.copy()
            x[:, j] += sign * delta
            sides.append(_blocks(m_fn, idx, x, fixed, seed, base, block, progress, f"{p} {sign:+g} delta"))
        diff = (sides[0] - sides[1]) / (2.0 * delta)
        ok = np.isfinite(diff)
        g = grads[:, j][np.isfinite(grads[:, j])]
        fd, fd_se = float(np.mean(diff[ok])), float(np.std(diff[ok], ddof=1) / np.sqrt(ok.sum()))
        pw, pw_se = float(np.mean(g)), float(np.std(g, ddof=1) / np.sqrt(len(g)))
        rows.append(dict(path=p, delta=delta, pathwise=pw, pathwise_se=pw_se, n_pathwise=len(g), fd=fd, fd_se=fd_se,
                         n_fd=int(ok.sum()), z=(pw - fd) / np.hypot(pw_se, fd_se)))
    return rows


def report(rows, n, seconds):
    lines = ["# Failure drivers against the finite difference of the mean margin", "",
             f"`python -m benchmarks.drivers_check --n {n}` ({seconds:.0f} s on "
             f"{jax.devices()[0].device_kind or jax.default_backend()}, jax {jax.__version__}); the default "
             "scenario and dispersions, seed 0.", "",
             "| input | delta | pathwise (128 samples) | its s.e. | finite difference (all samples) | its s.e. | z |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| `{r['path']}` | {r['delta']:.4g} | {r['pathwise']:+.4g} | {r['pathwise_se']:.2g} | "
                     f"{r['fd']:+.4g} | {r['fd_se']:.2g} | {r['z']:+.2f} |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--result", default=None, help="a stored Monte Carlo run of the default (else one is run)")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    say = lambda line: print(line, file=sys.stderr, flush=True)
    dispersions = aj.default_dispersions()
    result = load_result(a.result) if a.result else aj.monte_carlo(aj.default_scenario(), dispersions, n=a.n, seed=0)
    rows = check(result, dispersions, progress=say)
    text = report(rows, result.n, time.perf_counter() - t0)
    print(text)
    if a.out:
        with open(a.out, "w") as f:
            f.write(text)


if __name__ == "__main__":
    main()
