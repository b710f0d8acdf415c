"""The result of a Monte Carlo run: the inputs drawn and the metrics of each sample, with its flags."""
import functools
from dataclasses import dataclass, field

import numpy as np

from ..sim.metrics import FLAGS, NAMES, Metrics
from .criteria import SuccessCriteria
from .intervals import wilson_interval


@dataclass(frozen=True)
class MonteCarloResult:
    """Per-sample inputs, metrics and verdicts of a Monte Carlo run (NumPy arrays, index order)."""
    index: np.ndarray
    inputs: dict
    metrics: Metrics
    seed: int
    criteria: SuccessCriteria
    out: str | None = None
    draw: np.ndarray | None = None      # a nested run: each row's epistemic draw (0..n_epistemic-1)
    epistemic: dict = field(default_factory=dict)   # a nested run: {path: each row's epistemic value}
    n_epistemic: int = 1                # a nested run's epistemic draws (1: a plain run)

    @property
    def n(self):
        return int(self.index.shape[0])

    @functools.cached_property
    def passes(self):
        """{criterion: bool array}, computed on first use (a table on disk is not read before)."""
        return self.criteria.passes(self.metrics_dict())

    @functools.cached_property
    def success(self):
        """Bool array: every criterion met."""
        return self.criteria.success(self.metrics_dict())

    @property
    def success_probability(self):
        return float(np.mean(self.success)) if self.n else float("nan")

    @property
    def success_interval(self):
        lo, hi = wilson_interval(int(np.sum(self.success)), self.n)
        return float(lo), float(hi)

    @property
    def nested(self):
        return self.draw is not None

    def draw_counts(self):
        """(successes (K,), samples (K,)) per epistemic draw of a nested run (K = 1 for a plain run)."""
        ok = np.asarray(self.success)
        if self.draw is None:
            return np.array([int(ok.sum())]), np.array([ok.size])
        d = np.asarray(self.draw)
        return (np.bincount(d, weights=ok, minlength=self.n_epistemic).astype(np.int64),
                np.bincount(d, minlength=self.n_epistemic).astype(np.int64))

    def draw_values(self):
        """{path: (K,) epistemic value of each draw} of a nested run (rows of a draw share it)."""
        if self.draw is None:
            return {}
        ks, first = np.unique(np.asarray(self.draw), return_index=True)
        out = {}
        for p, v in self.epistemic.items():
            x = np.full(self.n_epistemic, np.nan)
            x[ks] = np.asarray(v)[first]
            out[p] = x
        return out

    def metrics_dict(self):
        return {name: np.asarray(getattr(self.metrics, name)) for name in NAMES + FLAGS}

    def quantiles(self, q=(0.01, 0.05, 0.5, 0.95, 0.99)):
        """{metric: array of quantiles over the finite samples} (NaN where none is finite)."""
        out = {}
        for name in NAMES:
            x = np.asarray(getattr(self.metrics, name), float)
            x = x[np.isfinite(x)]
            out[name] = np.quantile(x, q) if x.size else np.full(len(q), np.nan)
        return out


def _result_from_table(table, seed, criteria, out, n_epistemic=1):
    values = {name: table[f"metric.{name}"] for name in NAMES}
    values.update({name: table[f"flag.{name}"] for name in FLAGS})
    inputs = {c[len("input."):]: v for c, v in table.items() if c.startswith("input.")}
    epistemic = {c[len("epistemic."):]: v for c, v in table.items() if c.startswith("epistemic.")}
    return MonteCarloResult(index=table["index"], inputs=inputs, metrics=Metrics(**values),
                            seed=seed, criteria=criteria, out=out, draw=table.get("draw"), epistemic=epistemic,
                            n_epistemic=int(n_epistemic))
