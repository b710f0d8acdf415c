"""The result of a Monte Carlo run: the inputs drawn and the metrics of each sample, with its flags."""
import functools
from dataclasses import dataclass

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


def _result_from_table(table, seed, criteria, out):
    values = {name: table[f"metric.{name}"] for name in NAMES}
    values.update({name: table[f"flag.{name}"] for name in FLAGS})
    inputs = {c[len("input."):]: v for c, v in table.items() if c.startswith("input.")}
    return MonteCarloResult(index=table["index"], inputs=inputs, metrics=Metrics(**values),
                            seed=seed, criteria=criteria, out=out)
