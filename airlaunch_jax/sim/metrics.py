"""Scalar results of one extraction, from the reductions that saw every step."""
from dataclasses import dataclass

import jax
import jax.numpy as jnp


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Metrics:
    exit_time_s: jax.Array            # cradle's forward end passes the sill (NaN: never)
    max_pitch_deg: jax.Array
    max_pitch_rate_dps: jax.Array
    ignition_time_s: jax.Array        # first pitch peak after exit, else end of span
    ignition_pitch_deg: jax.Array
    ignition_pitch_rate_dps: jax.Array
    ignition_altitude_m: jax.Array
    ignition_separation_m: jax.Array
    min_ceiling_clearance_m: jax.Array  # negative = strike (NaN: the vehicle passed through a surface)
    ignition_found: jax.Array         # bool: False = no pitch peak before the end of the span
    finite: jax.Array                 # bool: False = the run went non-finite, values are NaN
    exit_found: jax.Array             # bool: False = the cradle never passed the sill (exit_time_s NaN)
    contact_held: jax.Array           # bool: False = an overlap beyond its limit (`physics.penetration`):
                                      # the vehicle passed through a surface (min_ceiling_clearance_m NaN)

    def as_dict(self):
        return {k: v for k, v in self.__dict__.items()}


NAMES = ("exit_time_s", "max_pitch_deg", "max_pitch_rate_dps", "ignition_time_s",
         "ignition_pitch_deg", "ignition_pitch_rate_dps", "ignition_altitude_m",
         "ignition_separation_m", "min_ceiling_clearance_m")
FLAGS = ("ignition_found", "finite", "exit_found", "contact_held")   # the boolean fields of `Metrics`, in order


def metrics(trajectory) -> Metrics:
    """Metrics of a trajectory (works under jit, vmap and grad)."""
    return metrics_of_running(trajectory.running)


def metrics_of_running(r) -> Metrics:
    """Metrics from the running reductions alone (`integrate.Running`)."""
    found = r.ignited
    at = lambda peak_value, end_value: jnp.where(found, peak_value, end_value)
    ok = r.finite
    clean = lambda x: jnp.where(ok, x, jnp.nan)
    held = r.max_penetration_ratio <= 1.0
    return Metrics(
        exit_time_s=clean(r.exit_time_s),
        max_pitch_deg=clean(jnp.rad2deg(r.max_pitch_rad)),
        max_pitch_rate_dps=clean(jnp.rad2deg(r.max_pitch_rate_radps)),
        ignition_time_s=clean(at(r.ignition_time_s, r.t_s)),
        ignition_pitch_deg=clean(jnp.rad2deg(at(r.ignition_pitch_rad, r.pitch_rad))),
        ignition_pitch_rate_dps=clean(jnp.rad2deg(at(r.ignition_pitch_rate_radps, r.pitch_rate_radps))),
        ignition_altitude_m=clean(at(r.ignition_altitude_m, r.altitude_m)),
        ignition_separation_m=clean(at(r.ignition_separation_m, r.separation_m)),
        min_ceiling_clearance_m=clean(jnp.where(held, r.min_ceiling_clearance_m, jnp.nan)),
        ignition_found=found & ok,
        finite=ok,
        exit_found=r.exited & ok,
        contact_held=held & ok,
    )


_UNITS = (("_dps", "deg/s"), ("_deg", "deg"), ("_s", "s"), ("_m", "m"))


def unit_of(name):
    """The unit of a metric (or any quantity) named by the suffix convention: "deg/s" for
    names ending "_dps", "deg" for "_deg", "s" for "_s", "m" for "_m", else ""."""
    return next((u for suffix, u in _UNITS if name.endswith(suffix)), "")
