"""Statistics of a Monte Carlo table in bounded memory: Wilson intervals, streamed quantiles, and the run's
summary read from disk in blocks."""
from dataclasses import dataclass, field

import numpy as np

from ..sim.metrics import FLAGS, NAMES
from .criteria import SuccessCriteria
from .intervals import convergence_points, wilson_interval
from .result import MonteCarloResult
from .store import _TableReader

READ_ROWS = 65_536         # rows per read when a summary streams a table from disk

QUANTILE_LEVELS = (0.01, 0.05, 0.5, 0.95, 0.99)

CONVERGENCE_POINTS = 4000  # log-spaced n at which the running success estimate is kept

def _sortable_keys(x):
    """Unsigned integers whose order is the float order of x (IEEE 754 sign-magnitude flipped)."""
    x = np.ascontiguousarray(x)
    u = x.view(np.uint32 if x.dtype.itemsize == 4 else np.uint64)
    top = u.dtype.type(1) << u.dtype.type(8 * x.dtype.itemsize - 1)
    return np.where(u & top, ~u, u | top)

def _float_of_key(key, dtype):
    key = np.asarray(key, np.uint32 if np.dtype(dtype).itemsize == 4 else np.uint64)
    top = key.dtype.type(1) << key.dtype.type(8 * key.dtype.itemsize - 1)
    return np.where(key & top, key & ~top, ~key).view(dtype)

def _order_statistics(blocks, ks, dtype):
    """The k-th smallest finite values (0-based ks) of a column seen through `blocks()`, a
    callable that yields its pieces afresh on each call: one bisection per bit over the
    values' sortable integer keys, each a pass over the blocks, so the memory is one block."""
    dtype = np.dtype(dtype)
    bits = 8 * dtype.itemsize
    ks = np.asarray(ks, np.int64)
    lo = np.zeros(ks.size, np.uint64)
    hi = np.full(ks.size, np.iinfo(np.uint32 if bits == 32 else np.uint64).max, np.uint64)
    for _ in range(bits):
        mid = lo + (hi - lo) // np.uint64(2)
        below = np.zeros(ks.size, np.int64)
        for x in blocks():
            x = np.asarray(x, dtype)
            keys = _sortable_keys(x[np.isfinite(x)]).astype(np.uint64)
            below += np.count_nonzero(keys[None, :] <= mid[:, None], axis=1)
        enough = below >= ks + 1
        hi = np.where(enough, mid, hi)
        lo = np.where(enough, lo, mid + np.uint64(1))
    return _float_of_key(lo.astype(np.uint32 if bits == 32 else np.uint64), dtype)

def streamed_quantiles(blocks, count_finite, q, dtype):
    """np.quantile (linear, over the finite values, in float64) of a column too large to hold:
    the two order statistics around each level by `_order_statistics`, then NumPy's own
    interpolation between them, so the result equals np.quantile of the whole column."""
    q = np.asarray(q, float)
    if count_finite == 0:
        return np.full(q.size, np.nan)
    h = (count_finite - 1) * q
    k0 = np.floor(h).astype(np.int64)
    k1 = np.minimum(k0 + 1, count_finite - 1)
    stats = _order_statistics(blocks, np.r_[k0, k1], dtype).astype(float)
    a, b = stats[: q.size], stats[q.size:]
    return np.array([np.quantile(np.array([a[j], b[j]]), h[j] - k0[j]) for j in range(q.size)])

@dataclass(frozen=True)
class RunSummary:
    """What a report says of a run, gathered in one bounded pass per statistic: counts of
    successes and failures by criterion, quantiles of each metric, the running success
    estimate at log-spaced n. The same for a table in memory or one of any size on disk."""
    n: int
    seed: int
    criteria: SuccessCriteria
    successes: int
    failing: dict                     # {criterion: samples failing it}
    non_finite: int
    quantile_levels: tuple
    quantiles: dict                   # {metric: array of quantiles over the finite samples}
    convergence_n: np.ndarray = field(repr=False)          # sample counts (1-based)
    convergence_successes: np.ndarray = field(repr=False)  # successes among the first n

    @property
    def success_probability(self):
        return self.successes / self.n if self.n else float("nan")

    @property
    def success_interval(self):
        lo, hi = wilson_interval(self.successes, self.n)
        return float(lo), float(hi)

def _summarise(blocks, n, seed, criteria, float_dtype, q=QUANTILE_LEVELS):
    """RunSummary of the rows that `blocks(columns)` yields (dicts of those columns, in index
    order, afresh on each call)."""
    at = convergence_points(n, CONVERGENCE_POINTS) if n else np.zeros(0, np.int64)
    cum_at = np.zeros(at.size, np.int64)
    successes, non_finite, seen = 0, 0, 0
    failing = None
    counts = {name: 0 for name in NAMES}
    names = [f"metric.{m}" for m in NAMES] + [f"flag.{f}" for f in FLAGS]
    for t in blocks(names):
        vals = {m: t[f"metric.{m}"] for m in NAMES}
        vals.update({f: t[f"flag.{f}"] for f in FLAGS})
        passes = criteria.passes(vals)
        ok = criteria.success(vals)
        if failing is None:
            failing = {name: 0 for name in passes}
        for name, p in passes.items():
            failing[name] += int(np.count_nonzero(~p))
        k = ok.size
        inside = (at >= seen) & (at < seen + k)
        cum_at[inside] = successes + np.cumsum(ok)[at[inside] - seen]
        successes += int(np.count_nonzero(ok))
        non_finite += int(np.count_nonzero(~np.asarray(vals["finite"], bool)))
        for m in NAMES:
            counts[m] += int(np.count_nonzero(np.isfinite(vals[m])))
        seen += k
    quantiles = {}
    for m in NAMES:
        col = lambda m=m: (t[f"metric.{m}"] for t in blocks([f"metric.{m}"]))
        quantiles[m] = streamed_quantiles(col, counts[m], q, float_dtype)
    return RunSummary(n=n, seed=seed, criteria=criteria, successes=successes, failing=failing or {},
                      non_finite=non_finite, quantile_levels=tuple(q), quantiles=quantiles,
                      convergence_n=at + 1, convergence_successes=cum_at)

def summarise(result: MonteCarloResult, rows_per_read=READ_ROWS) -> RunSummary:
    """RunSummary of a result. A run kept on disk (`result.out`) is read back in blocks of
    `rows_per_read` rows by plain file reads, never held whole: the memory this takes does
    not depend on n."""
    n = result.n
    if result.out is not None:
        table = _TableReader(result.out)
        ranges = table.finished_ranges()

        def blocks(names):
            for lo, hi in ranges:
                for a in range(lo, hi, rows_per_read):
                    b = min(hi, a + rows_per_read)
                    yield {c: table.read(c, a, b) for c in names}
        dtype = table.dtypes["metric." + NAMES[0]]
    else:
        cols = {f"metric.{m}": np.asarray(getattr(result.metrics, m)) for m in NAMES}
        cols.update({f"flag.{f}": np.asarray(getattr(result.metrics, f)) for f in FLAGS})

        def blocks(names):
            for a in range(0, n, rows_per_read):
                yield {c: cols[c][a:a + rows_per_read] for c in names}
        dtype = cols["metric." + NAMES[0]].dtype
    return _summarise(blocks, n, result.seed, result.criteria, dtype)
