"""Success criteria of an extraction: the pass or fail of each sample, and a smooth margin for gradients."""
import math
from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from ..physics.smooth import smooth_min


class MonteCarloError(ValueError):
    """A Monte Carlo request that cannot be run as asked (bad n, chunk size or output folder)."""


@dataclass(frozen=True)
class SuccessCriteria:
    """What counts as a successful extraction (all must hold)."""
    pitch_min_deg: float = 75.0          # paper: ignition at 75-90 deg pitch
    pitch_max_deg: float = 90.0
    max_ignition_rate_dps: float = 5.0   # [est] at the pitch peak the rate is ~0; this catches
                                         # runs whose 'ignition' is the end of the span
    min_clearance_m: float = 0.1         # [est] vehicle-ceiling gap kept on the way out
    min_separation_m: float = 50.0       # [est] CG to sill at ignition: 2.5 vehicle lengths
    clearance_scale_m: float = 0.5       # [est] scale of the clearance term in the smooth margin

    def check(self):
        for name in ("pitch_min_deg", "pitch_max_deg", "max_ignition_rate_dps", "min_clearance_m",
                     "min_separation_m", "clearance_scale_m"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise MonteCarloError(f"criteria.{name} = {v!r}: expected a finite number")
        if not self.pitch_min_deg < self.pitch_max_deg:
            raise MonteCarloError(f"criteria.pitch_min_deg = {self.pitch_min_deg!r} must be below "
                                  f"criteria.pitch_max_deg = {self.pitch_max_deg!r}")
        for name in ("max_ignition_rate_dps", "clearance_scale_m", "min_separation_m"):
            if not getattr(self, name) > 0.0:
                raise MonteCarloError(f"criteria.{name} = {getattr(self, name)!r} must be > 0")

    def passes(self, m):
        """{criterion: bool array} for metrics given as a dict of NumPy arrays."""
        p = np.asarray(m["ignition_pitch_deg"])
        with np.errstate(invalid="ignore"):
            return {
                "finite": np.asarray(m["finite"], bool),
                "contact held": np.asarray(m["contact_held"], bool),
                "ignition found": np.asarray(m["ignition_found"], bool),
                "pitch in window": (p >= self.pitch_min_deg) & (p <= self.pitch_max_deg),
                "pitch rate at ignition": np.abs(np.asarray(m["ignition_pitch_rate_dps"]))
                <= self.max_ignition_rate_dps,
                "ceiling clearance": np.asarray(m["min_ceiling_clearance_m"]) >= self.min_clearance_m,
                "separation at ignition": np.asarray(m["ignition_separation_m"]) >= self.min_separation_m,
            }

    def success(self, m):
        out = None
        for ok in self.passes(m).values():
            out = ok if out is None else out & ok
        return out

    def margin(self, m):
        """Smooth success margin (jnp, differentiable): > 0 only where every threshold holds.

        Each criterion gives a term that is 0 at its threshold, positive inside and linear in
        the distance from it, so that far-off samples do not swamp the average gradient: the
        pitch 1 - |p - mid| / half, the rate 1 - |rate| / limit (|x| smoothed as
        sqrt(x^2 + 0.01^2)), the clearance (c - margin) / scale, the separation
        (s - min) / min. Their smooth minimum (exact where the two smallest differ by more
        than 0.05) is never above the true minimum."""
        mid = 0.5 * (self.pitch_min_deg + self.pitch_max_deg)
        half = 0.5 * (self.pitch_max_deg - self.pitch_min_deg)
        smooth_abs = lambda x: jnp.sqrt(x * x + 1.0e-4)
        terms = [1.0 - smooth_abs((m.ignition_pitch_deg - mid) / half),
                 1.0 - smooth_abs(m.ignition_pitch_rate_dps / self.max_ignition_rate_dps),
                 # a vehicle that passed through a surface has no clearance (NaN): it fails by a
                 # fixed unit, and no slope is read from it
                 jnp.where(m.contact_held, (m.min_ceiling_clearance_m - self.min_clearance_m)
                           / self.clearance_scale_m, -1.0),
                 (m.ignition_separation_m - self.min_separation_m) / self.min_separation_m]
        out = terms[0]
        for t in terms[1:]:
            out = smooth_min(out, t, 0.05)
        return out


# The paper's ignition window (75-90 deg pitch, rate near zero: the source paper, section 3.2),
# from the criteria's defaults: the one place it is written; figures, studies and the
# optimiser's objective read it here.
IGNITION_WINDOW_DEG = (SuccessCriteria.pitch_min_deg, SuccessCriteria.pitch_max_deg)
