"""Binomial confidence intervals and the sample counts of a convergence curve (numpy only: no jax,
no matplotlib, so that figures and results can both use them)."""
import numpy as np

Z_95 = 1.959963984540054             # two-sided 95 % normal quantile


def wilson_interval(successes, n, z=Z_95):
    """Wilson score interval of a binomial proportion, vectorised over numpy arrays.

    successes, n: counts (broadcast together; 0 <= successes <= n). z: normal quantile
    (the default gives a two-sided 95 % interval). Returns (lo, hi), clipped to [0, 1];
    lo is exactly 0 where successes == 0 and hi exactly 1 where successes == n. Where
    n == 0 there is no information and the interval is (0, 1).
        centre = (s + z^2/2) / (n + z^2)
        half   = z / (n + z^2) * sqrt(s (n - s) / n + z^2 / 4)
    """
    s, m = np.broadcast_arrays(np.asarray(successes, dtype=float), np.asarray(n, dtype=float))
    if np.any(~np.isfinite(s)) or np.any(~np.isfinite(m)):
        raise ValueError("wilson_interval: counts must be finite")
    if np.any(m < 0) or np.any(s < 0) or np.any(s > m):
        raise ValueError("wilson_interval: need 0 <= successes <= n")
    z2 = float(z) ** 2
    empty = m == 0
    safe_m = np.where(empty, 1.0, m)
    centre = (s + 0.5 * z2) / (safe_m + z2)
    half = float(z) / (safe_m + z2) * np.sqrt(s * (safe_m - s) / safe_m + 0.25 * z2)
    lo = np.where(s == 0, 0.0, np.clip(centre - half, 0.0, 1.0))
    hi = np.where(s == m, 1.0, np.clip(centre + half, 0.0, 1.0))
    lo = np.where(empty, 0.0, lo)
    hi = np.where(empty, 1.0, hi)
    return lo[()], hi[()]


def convergence_points(n, points=4000):
    """0-based positions of `points` log-spaced sample counts up to n, with the last."""
    return np.unique(np.r_[np.geomspace(1, max(n, 1), points).astype(np.int64) - 1, n - 1])
