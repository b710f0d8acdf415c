"""What drives failure: the pathwise gradient of each sample's success margin with respect to its
dispersed inputs, and rank correlations."""
import math

import jax
import jax.numpy as jnp
import numpy as np

from ..model.dispersions import Dispersions, Fixed
from ..sim.options import options_or_default
from ..sim.programs import ProgramCache
from .program import BATCH_AXIS, _float_dtype, run_sample, sample_key
from .criteria import MonteCarloError
from .result import MonteCarloResult
from .store import _head


_DRIVERS = ProgramCache("failure drivers", size=8)


def _drivers_fn(structure, paths, criteria, options=None):
    """The pathwise gradient program of `failure_drivers`: d(margin)/d(inputs at `paths`) of
    each sample, vmapped; called as fn(idx, x, fixed, seed, base). Cached per (dispersions'
    structure, paths, criteria, options, float precision): the base scenario, the seed and
    the fixed inputs are arguments, as in `_batch_fn`, so a later call for another run, design
    or spread reuses it. "auto" stages are the loop here: differentiated, unrolled stages
    compile slowly."""
    opts = options_or_default(options).resolved(batched_forward=False)

    def build():
        def margin(x, key, fixed, base):
            values = dict(fixed)
            values.update({p: x[j] for j, p in enumerate(paths)})
            # `apply` reads only the paths of `values`
            return criteria.margin(run_sample(base, Dispersions({}), values, key, BATCH_AXIS, opts))

        def grad_one(i, x, fixed, seed, base):
            return jax.jacfwd(margin)(x, sample_key(seed, i), fixed, base)

        return jax.jit(jax.vmap(grad_one, in_axes=(0, 0, None, None, None), axis_name=BATCH_AXIS))
    return _DRIVERS.get((structure, paths, criteria, opts, jnp.dtype(_float_dtype()).name), build)


def failure_drivers(scenario, dispersions, result: MonteCarloResult, n_grad=128, chunk_size=64, options=None):
    """Which dispersed inputs move the success margin, two ways.

    Pathwise: d(margin)/d(input) by forward-mode differentiation of the simulator, averaged
    over the first n_grad samples (finite ones) and scaled by the input's spread, i.e. the
    mean change of the margin for a one-standard-deviation change of that input. Rank: the
    Spearman correlation of the input with the margin over the first `FIGURE_SAMPLES`
    samples (all of a smaller run; `load_head`). Rows sorted by the size of the pathwise
    effect; fixed inputs are left out. options: an `Options` for the gradient program (None:
    the default)."""
    for name, value, least in (("n_grad", n_grad, 0), ("chunk_size", chunk_size, 1)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least:
            raise MonteCarloError(f"{name} = {value!r}: expected an integer >= {least}")
    result = _head(result)
    criteria = result.criteria
    paths = [p for p, d in dispersions.fields.items() if not isinstance(d, Fixed)]
    spreads = dispersions.spreads()
    n_grad = int(min(n_grad, result.n))
    if not paths or n_grad == 0:
        return []

    # a chunk no larger than the gradients asked for: a smaller request computes no padding
    chunk_size = min(int(chunk_size), n_grad)
    g_fn = _drivers_fn(dispersions.structure, tuple(paths), criteria, options)
    fixed = {p: jnp.asarray(d.value, _float_dtype()) for p, d in dispersions.fields.items()
             if isinstance(d, Fixed)}
    seed = np.asarray(result.seed, np.uint32)
    grads = []
    for lo in range(0, n_grad, chunk_size):
        hi = min(n_grad, lo + chunk_size)
        pad = chunk_size - (hi - lo)
        idx = np.concatenate([result.index[lo:hi], np.repeat(result.index[hi - 1:hi], pad)])
        x = np.stack([np.concatenate([result.inputs[p][lo:hi], np.repeat(result.inputs[p][hi - 1:hi], pad)])
                      for p in paths], axis=1)
        grads.append(np.asarray(g_fn(jnp.asarray(idx, jnp.int32), jnp.asarray(x), fixed, seed, scenario))[: hi - lo])
    grads = np.concatenate(grads)
    m_all = np.asarray(criteria.margin(result.metrics), float)
    rows = []
    for j, p in enumerate(paths):
        g = grads[:, j]
        ok = np.isfinite(g)
        mean_g = float(np.mean(g[ok])) if ok.any() else float("nan")
        rows.append({"path": p, "spread": spreads[p], "mean_gradient": mean_g,
                     "effect_per_std": mean_g * spreads[p], "n_gradients": int(ok.sum()),
                     "rank_correlation": spearman(result.inputs[p], m_all), "n_ranked": result.n})
    rows.sort(key=lambda r: -abs(r["effect_per_std"]) if math.isfinite(r["effect_per_std"]) else 0.0)
    return rows


def _ranks(x):
    """Average ranks (ties share their mean rank)."""
    x = np.asarray(x, float)
    order = np.argsort(x, kind="mergesort")
    ranks = np.empty(x.size)
    ranks[order] = np.arange(x.size, dtype=float)
    xs = x[order]
    starts = np.flatnonzero(np.r_[True, xs[1:] != xs[:-1]])
    ends = np.r_[starts[1:], x.size]
    for s, e in zip(starts, ends):
        if e - s > 1:
            ranks[order[s:e]] = 0.5 * (s + e - 1)
    return ranks


def spearman(x, y):
    """Spearman's rank correlation over the pairs where both are finite (NaN if < 3 or constant)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3:
        return float("nan")
    rx, ry = _ranks(x[ok]), _ranks(y[ok])
    sx, sy = rx.std(), ry.std()
    if sx == 0.0 or sy == 0.0:
        return float("nan")
    return float(np.mean((rx - rx.mean()) * (ry - ry.mean())) / (sx * sy))
