"""What a nested run says: the band of the success probability over what we do not know, and
which unknown narrows it most if measured.

A nested run (`monte_carlo(..., epistemic=E, n_epistemic=K)`) gives, for each of K draws of
the epistemic parameters, n flights and so a success probability p_k with its Wilson
interval. Their distribution over k is what the success probability is, given what we know:
`band` reports its median, 5 % and 95 % points and the statement "at least X with 95 %
confidence" (X the 5 % point), with a distribution-free interval on X from the order
statistics of K draws (David and Nagaraja, Order Statistics, 3rd ed., 2003, sec. 7.1). The
p-box (`pictures.montecarlo.plot_pbox`) draws the empirical CDF of p_k between the CDFs of
the draws' Wilson bounds (Ferson et al., "Constructing probability boxes and Dempster-Shafer
structures", SAND2002-4015).

The spread of p_k holds the inner sampling noise too, p(1 - p) / n per draw: the report gives
its size beside the band. Every draw uses the same flight-to-flight samples (common random
numbers: sample i of every draw has the same aleatory draw and gusts), so the noise moves the
draws' estimates together more than apart.

What to measure next (`value_of_knowing`): for each epistemic parameter, the band if it were
known. By conditioning the nested run: the K draws are binned by the parameter's value, and the
band's width within a bin (5 % to 95 % point of the p_k in it), averaged over the bins, is its
width once the parameter is known (scaled by the band's width over that average for random
bins, since a bin's few draws read a narrower 5-95 % range than all K); the between-bins share of var(p) is its first-order
variance share, the Sobol index (Saltelli et al., Global Sensitivity Analysis: The Primer,
2008, ch. 4), whose estimate from K draws is noisy (about +-2/sqrt(K)). Bins, not a fitted
curve: p_k against one parameter is a plateau with a cliff on each side (the window's two
edges), which a low polynomial does not follow. Known to a tolerance (a measurement's standard
error), the same with the draws binned by a simulated measurement of the parameter. Success is
a window on the pitch, failed on both sides: a parameter that sets much of the pitch's spread
over the draws can still leave, with the others, enough of it to reach both edges, and then
knowing it narrows the band little. `fix_epistemic` sets up the check by running again: the
scenario with the parameter at a value, the others drawn from their conditional distribution.
"""
import math
from dataclasses import dataclass

import numpy as np

from ..model.dispersions import set_path
from .intervals import wilson_interval


@dataclass(frozen=True)
class Band:
    """The success probability over the epistemic draws of a nested run."""
    n_draws: int
    n_per_draw: int
    p: np.ndarray               # (K,) each draw's success probability
    lo: np.ndarray              # (K,) its 95 % Wilson interval
    hi: np.ndarray
    median: float
    q05: float
    q95: float
    mean: float                 # = the pooled success probability over all K n flights
    at_least: float             # the 5 % point: at least this with 95 % confidence
    at_least_interval: tuple    # distribution-free 95 % interval on the 5 % point (order statistics)
    sampling_std: float         # the inner noise: rms over draws of sqrt(p (1 - p) / n)
    pooled_interval: tuple      # Wilson interval of the pooled probability (as if all flights were independent)

    def table(self):
        lo, hi = self.at_least_interval
        rows = ["| statistic over the epistemic draws | success probability |", "|---|---:|",
                f"| draws x flights per draw | {self.n_draws} x {self.n_per_draw} |",
                f"| median | {self.median:.4f} |",
                f"| 5 % point | {self.q05:.4f} |",
                f"| 95 % point | {self.q95:.4f} |",
                f"| mean (pooled over every flight) | {self.mean:.4f} |",
                f"| draws with p >= 0.9 | {np.mean(self.p >= 0.9):.2f} |",
                f"| draws with p < 0.5 | {np.mean(self.p < 0.5):.2f} |",
                f"| inner sampling noise, rms std of one draw's p | {self.sampling_std:.4f} |",
                f"| at least, with 95 % confidence (the 5 % point) | {self.at_least:.4f} "
                f"(order-statistic 95 % interval [{lo:.4f}, {hi:.4f}]) |"]
        return "\n".join(rows)

    def statement(self):
        return (f"success probability at least {self.at_least:.3f} with 95 % confidence over what we do not "
                f"know (median {self.median:.3f}, 90 % band [{self.q05:.3f}, {self.q95:.3f}], "
                f"{self.n_draws} epistemic draws x {self.n_per_draw} flights)")


def quantile_interval(sorted_x, q, confidence=0.95):
    """Distribution-free interval [x_(r), x_(s)] on the q-quantile from sorted draws: the ranks
    whose binomial(K, q) coverage is at least `confidence`, as even on both sides as can be."""
    from math import comb
    K = len(sorted_x)
    cdf = np.cumsum([comb(K, j) * q ** j * (1 - q) ** (K - j) for j in range(K + 1)])
    tail = 0.5 * (1.0 - confidence)
    r = int(np.searchsorted(cdf, tail, side="right"))          # P(B < r) <= tail
    s = int(np.searchsorted(cdf, 1.0 - tail, side="left")) + 1  # P(B < s) >= 1 - tail
    r = min(max(r, 1), K)
    s = min(max(s, r), K)
    return float(sorted_x[r - 1]), float(sorted_x[s - 1])


def band(result) -> Band:
    """The band of a nested run's result (a `MonteCarloResult` with `n_epistemic` draws)."""
    succ, cnt = result.draw_counts()
    if np.any(cnt == 0):
        raise ValueError(f"{int(np.sum(cnt == 0))} epistemic draws have no finished samples")
    return band_of_counts(succ, cnt)


def band_of_counts(successes, counts) -> Band:
    successes, counts = np.asarray(successes, np.int64), np.asarray(counts, np.int64)
    p = successes / counts
    lo, hi = wilson_interval(successes, counts)
    q05, median, q95 = (float(v) for v in np.quantile(p, [0.05, 0.5, 0.95]))
    ps = np.sort(p)
    pooled = wilson_interval(int(successes.sum()), int(counts.sum()))
    return Band(n_draws=p.size, n_per_draw=int(np.round(np.mean(counts))), p=p, lo=np.asarray(lo, float),
                hi=np.asarray(hi, float), median=median, q05=q05, q95=q95,
                mean=float(successes.sum() / counts.sum()), at_least=q05,
                at_least_interval=quantile_interval(ps, 0.05),
                sampling_std=float(np.sqrt(np.mean(p * (1 - p) / counts))),
                pooled_interval=(float(pooled[0]), float(pooled[1])))


def _group_width(p_ordered, bins):
    return float(np.mean([np.quantile(g, 0.95) - np.quantile(g, 0.05) for g in np.array_split(p_ordered, bins)]))


def _null_width(p, bins, rng, repeats=200):
    """The mean within-bin 90 % width of draws binned at random: what binning alone does to the
    estimate (a small group's 5-95 % range is narrower than the whole's), the reference that
    an informative parameter's bins are compared with."""
    return float(np.mean([_group_width(rng.permutation(p), bins) for _ in range(repeats)]))


def _binned(x, p, bins):
    """(mean 90 % width within bins of x, the between-bins share of var(p) adjusted for the
    bins' number): the draws split into `bins` groups of equal count by x."""
    order = np.argsort(x, kind="stable")
    groups = np.array_split(p[order], bins)
    widths = [np.quantile(g, 0.95) - np.quantile(g, 0.05) for g in groups]
    K = p.size
    sst = float(np.sum((p - p.mean()) ** 2))
    ssw = float(sum(np.sum((g - g.mean()) ** 2) for g in groups))
    share = 1.0 - (K - 1) / (K - bins) * ssw / sst if sst > 0 and K > bins else 0.0
    return float(np.mean(widths)), float(share)


def default_bins(K):
    """Bins for conditioning K draws: about sqrt(K) / 2 (5 of 20 draws at K = 100, 15 of 66 at
    K = 1,000), at least 2: enough draws in each to read its 5 % and 95 % points."""
    return max(2, int(round(math.sqrt(K) / 2)))


def value_of_knowing(result, epistemic, tolerances=None, bins=None, seed=0):
    """Rows, one per epistemic path, most valuable first: the band's 90 % width now, the width
    if the path were known exactly, the share of var(p) it explains, and with `tolerances`
    ({path: a measurement's standard error, in the field's units}) the width if it were
    measured to that. By conditioning the nested run (module docstring): the draws are binned
    by the parameter's value (`bins` of equal count, default `default_bins`), and the band's
    width within a bin, averaged over the bins and scaled by the band's width over the same
    average for random bins (`_null_width`: a bin's few draws read a narrower 5-95 % range), is
    its width once the parameter is known; the
    between-bins share of the variance, adjusted for the number of bins, is the first-order
    variance share (the correlation ratio; Saltelli et al. 2008, ch. 4). Measured to a
    tolerance: the same, binned by a simulated measurement, the value plus a normal error of
    that standard deviation (seeded by `seed`). Each row: {"path", "width", "width_known",
    "narrower", "variance_share", "width_tolerance" (or None), "tolerance"}."""
    b = band(result)
    values = result.draw_values()
    p = b.p
    K = p.size
    bins = default_bins(K) if bins is None else int(bins)
    if not 2 <= bins <= K // 2:
        raise ValueError(f"bins = {bins}: expected 2 to {K // 2} for {K} draws")
    width = b.q95 - b.q05
    rng = np.random.default_rng(seed)
    # a bin's 5-95 % range from K / bins draws reads narrower than the whole's from K: the
    # widths are scaled by width / (the same estimate over random bins), so that a parameter
    # with no effect reads the band as it is
    null = _null_width(p, bins, rng)
    scale = width / null if null > 0 else 1.0
    rows = []
    for path in epistemic.paths:
        x = np.asarray(values[path], float)
        width_known, share = _binned(x, p, bins)
        width_known *= scale
        row = {"path": path, "width": width, "width_known": width_known,
               "narrower": 1.0 - width_known / width if width > 0 else 0.0,
               "variance_share": share, "width_tolerance": None, "tolerance": None}
        tol = (tolerances or {}).get(path)
        if tol is not None:
            measured = x + float(tol) * rng.standard_normal(K)
            row["width_tolerance"] = _binned(measured, p, bins)[0] * scale
            row["tolerance"] = float(tol)
        rows.append(row)
    rows.sort(key=lambda r: r["width_known"])
    return rows


def value_table(rows):
    tol = any(r["tolerance"] is not None for r in rows)
    head = "| rank | epistemic parameter | 90 % band now | if known exactly | narrower by | variance share |"
    sep = "|---:|---|---:|---:|---:|---:|"
    if tol:
        head += " measured to (std) | band then |"
        sep += "---:|---:|"
    lines = [head, sep]
    for k, r in enumerate(rows, 1):
        line = (f"| {k} | `{r['path']}` | {r['width']:.3f} | {r['width_known']:.3f} | "
                f"{100 * r['narrower']:.0f} % | {r['variance_share']:+.2f} |")
        if tol:
            line += (f" {r['tolerance']:.4g} | {r['width_tolerance']:.3f} |" if r["tolerance"] is not None
                     else " | |")
        lines.append(line)
    return "\n".join(lines)


def fix_epistemic(scenario, dispersions, epistemic, path, value):
    """(scenario, dispersions, epistemic) with one epistemic path known: the scenario's field set
    to `value`, its aleatory scatter (if any) centred on it, and the other paths drawn from
    their distribution conditioned on it (`Epistemic.fixed`; None if none is left)."""
    rest, _ = epistemic.fixed(path, value)
    scenario = set_path(scenario, path, float(value))
    if path in dispersions.fields:
        d = dispersions.fields[path]
        from ..model.dispersions import Dispersions
        fields = dict(dispersions.fields)
        fields[path] = d.moved(float(value) - d.location())
        dispersions = Dispersions(fields, dispersions.sources)
    return scenario, dispersions, rest
