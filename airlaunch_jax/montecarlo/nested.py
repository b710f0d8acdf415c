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
known. By conditioning the nested run: p_k is regressed on a quadratic in the parameter's
standard coordinate (least squares over the K draws), and what the regression leaves, the
spread of p given the parameter, is the band's width if it were known exactly; the share of
var(p) the regression explains (adjusted for its three coefficients) is its first-order
variance share, the Sobol index (Saltelli et al., Global Sensitivity Analysis: The Primer,
2008, ch. 4), whose estimate from K draws is noisy (about +-2/sqrt(K)). Known to a tolerance
sigma_m (a measurement's standard error, in the field's units), the parameter's standard
coordinate keeps the variance s^2 t^2 / (s^2 + t^2) (s^2 its current variance, t = sigma_m /
(dx/du)), and the band adds the regression's slope squared times that. `fix_epistemic` sets up
the check by running again: the scenario with the parameter at a value, the others drawn from
their conditional distribution.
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


def _quadratic_fit(u, p):
    X = np.stack([np.ones_like(u), u, u * u], axis=1)
    coef, *_ = np.linalg.lstsq(X, p, rcond=None)
    return coef, p - X @ coef


def value_of_knowing(result, epistemic, tolerances=None):
    """Rows, one per epistemic path, most valuable first: the band's 90 % width now, the width
    if the path were known exactly (by conditioning, see the module docstring), the share of
    var(p) it explains, and with `tolerances` ({path: a measurement's standard error}) the
    width if it were measured to that. Each row: {"path", "width", "width_known", "narrower",
    "variance_share", "width_tolerance" (or None), "tolerance"}."""
    b = band(result)
    values = result.draw_values()
    p = b.p
    K = p.size
    width = b.q95 - b.q05
    var = float(np.var(p))
    mean_u, cov_u = epistemic.moments_u()
    rows = []
    for j, path in enumerate(epistemic.paths):
        u = epistemic.to_standard(path, values[path])
        coef, resid = _quadratic_fit(u, p)
        r_lo, r_hi = np.quantile(resid, [0.05, 0.95])
        width_known = float(r_hi - r_lo)
        share = 1.0 - np.var(resid) / var if var > 0 else 0.0
        share_adj = 1.0 - (1.0 - share) * (K - 1) / (K - 3) if K > 3 else share
        row = {"path": path, "width": width, "width_known": width_known,
               "narrower": 1.0 - width_known / width if width > 0 else 0.0,
               "variance_share": float(share_adj), "width_tolerance": None, "tolerance": None}
        tol = (tolerances or {}).get(path)
        if tol is not None and var > 0:
            s2 = cov_u[j, j]
            # dx/du at the draws' centre, by a central difference through the marginal
            from ..model.standard import from_standard
            m = mean_u[j]
            d = epistemic.marginals[path]
            dxdu = float((from_standard(d, m + 1e-3) - from_standard(d, m - 1e-3)) / 2e-3)
            t2 = (tol / dxdu) ** 2
            kept = s2 * t2 / (s2 + t2)
            slope = coef[1] + 2 * coef[2] * m
            var_tol = float(np.var(resid) + slope ** 2 * kept)
            # the residual band's width scaled by the standard deviations
            row["width_tolerance"] = width_known * math.sqrt(var_tol / max(float(np.var(resid)), 1e-300))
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
