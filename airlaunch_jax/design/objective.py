"""What the optimiser minimises: the loss of one run's metrics, with each weight and target and
its reason, and the error of a problem that cannot be posed."""
import dataclasses
import math
from dataclasses import dataclass

import jax.numpy as jnp

from ..model.validation import ScenarioError
from ..montecarlo.criteria import IGNITION_WINDOW_DEG
from ..physics.smooth import ramp


class OptimiseError(ScenarioError):
    """A design problem that cannot be posed: unknown variable, bad bounds, bad objective."""


@dataclass(frozen=True)
class Objective:
    """The loss of one run (lower is better); each weight and target with its reason."""
    target_pitch_deg: float = sum(IGNITION_WINDOW_DEG) / 2      # the window's centre, 82.5 deg
    pitch_scale_deg: float = (IGNITION_WINDOW_DEG[1] - IGNITION_WINDOW_DEG[0]) / 2   # half the
                                        # window, 7.5 deg: the pitch term is 1 at its edges
    min_clearance_m: float = 0.1        # [est] as SuccessCriteria: a margin to the ceiling
    clearance_scale_m: float = 0.1      # [est] the penalty is ((margin - c) / scale)^2 below it
    clearance_weight: float = 10.0      # [est] a strike weighs like ten window half-widths
    min_separation_m: float = 50.0      # [est] as SuccessCriteria: 2.5 vehicle lengths
    separation_weight: float = 1.0      # [est] ((min - d) / min)^2 below the minimum
    altitude_weight: float = 0.01       # [est] a tie-breaker: 0.01 per 100 m of height lost
    altitude_scale_m: float = 100.0
    no_ignition_penalty: float = 1.0    # [est] when no pitch peak is found in the span: this
    rate_scale_dps: float = 10.0        # times |rate at the end| / scale, graded so that the
                                        # optimiser can climb out toward a peak, and zero where a
                                        # peak reaches the span's end: the loss stays continuous

    def check(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise OptimiseError(f"objective.{f.name} = {v!r}: expected a finite number")
        if not 0.0 <= self.target_pitch_deg <= 180.0:
            raise OptimiseError(f"objective.target_pitch_deg = {self.target_pitch_deg!r} is outside "
                                "the allowed range [0, 180]")
        for name in ("pitch_scale_deg", "clearance_scale_m", "min_separation_m", "altitude_scale_m",
                     "rate_scale_dps"):
            if not getattr(self, name) > 0.0:
                raise OptimiseError(f"objective.{name} = {getattr(self, name)!r} must be > 0")
        for name in ("clearance_weight", "separation_weight", "altitude_weight", "no_ignition_penalty"):
            if getattr(self, name) < 0.0:
                raise OptimiseError(f"objective.{name} = {getattr(self, name)!r} must be >= 0")


def loss(metrics, objective: Objective, carrier_altitude_m=None):
    """Smooth loss of one run's metrics; finite for every run (a non-finite run, or one that passed
    through a surface, gets 100).

    pitch: ((p - target) / scale)^2 at the first pitch peak after exit; clearance and
    separation: squared shortfalls below their minimums, weighted; altitude: height lost
    below the carrier at ignition, weighted; no peak in the span: the same terms at the end
    of the span plus penalty * |rate| / rate scale, which vanishes as the peak reaches the
    end of the span, so the loss is continuous where a peak enters or leaves the span."""
    o = objective
    ok = metrics.finite & metrics.contact_held       # a run through a surface is no extraction either
    safe = lambda x, v: jnp.where(ok, x, v)          # keep NaN out of both branches' gradients
    p = safe(metrics.ignition_pitch_deg, o.target_pitch_deg)
    rate = safe(metrics.ignition_pitch_rate_dps, 0.0)
    clear = safe(metrics.min_ceiling_clearance_m, o.min_clearance_m)
    sep = safe(metrics.ignition_separation_m, o.min_separation_m)
    alt = safe(metrics.ignition_altitude_m, 0.0)
    carrier_alt = alt if carrier_altitude_m is None else carrier_altitude_m
    pitch = ((p - o.target_pitch_deg) / o.pitch_scale_deg) ** 2
    w = o.clearance_scale_m
    clearance = o.clearance_weight * (ramp(o.min_clearance_m - clear, 0.1 * w) / w) ** 2
    separation = o.separation_weight * (ramp(o.min_separation_m - sep, 0.01 * o.min_separation_m)
                                        / o.min_separation_m) ** 2
    altitude = o.altitude_weight * (carrier_alt - alt) / o.altitude_scale_m
    found = pitch + clearance + separation + altitude
    missing = found + o.no_ignition_penalty * jnp.sqrt(rate * rate + 1e-8) / o.rate_scale_dps
    value = jnp.where(metrics.ignition_found, found, missing)
    return jnp.where(ok, value, 100.0)
