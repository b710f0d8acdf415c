"""Tolerances of the MJX cross-validation, each with its reason, and the comparison itself.

The simulator and `airlaunch_jax.crosscheck.mjx` share every load (air loads, wake, parachute, riser,
restraint) and every observable; they differ in the vehicle's rigid-body integration (RK4
at 10 ms against MJX's implicit-in-velocity Euler at 1 ms, loads held over each step) and in
the hold's contact mechanics: the simulator's compliant, smoothed penalty contacts (the sill
a 4e7 N/m structure, the floor an elastic foundation, regularised friction) against MJX's
near-rigid soft constraints with Coulomb friction. The tolerances bound what those two
differences may do (docs/mjx.md, section "Tolerances"). Needs no MuJoCo.
"""
import math

from ..sim.metrics import FLAGS


def allowed(kind, tol, sim_value):
    """The allowed |other - simulator| of a tolerance: `tol` for "abs", `tol * |simulator|` for
    "rel". One meaning everywhere: a relative tolerance is relative to the simulator, the
    quantity under test, whatever the other engine is."""
    if kind not in ("abs", "rel"):
        raise ValueError(f"tolerance kind {kind!r}: allowed 'abs' or 'rel'")
    return tol * abs(sim_value) if kind == "rel" else tol


def within(kind, tol, sim_value, other, nan_matches=False):
    """True where `other` lies within the tolerance of `sim_value` (both finite; or both NaN
    where `nan_matches`, as for a metric neither engine reached)."""
    if nan_matches and math.isnan(sim_value) and math.isnan(other):
        return True
    return math.isfinite(sim_value) and math.isfinite(other) and abs(other - sim_value) <= allowed(kind, tol,
                                                                                                     sim_value)


# metric -> (kind, tolerance, reason). "abs": |mjx - sim| <= tol; "rel": <= tol * |sim| (`allowed`).
TOLERANCES = {
    "exit_time_s": ("rel", 0.01,
                    "the roll-out is a closed form both reproduce; the gravity-only tip-off against "
                    "MuJoCo's C engine differs by at most 0.4 % (the sill's compliance near exit)"),
    "max_pitch_deg": ("abs", 4.0,
                      "the pitch at exit (the simulator's sill deflects ~4 mm under the pivot load where "
                      "MJX's is rigid: 0.4-0.8 deg in the gravity-only comparison) plus the pitch-rate "
                      "tolerance, 3 %, over the ~100 deg the vehicle turns after exit: 0.8 + 3.1 deg"),
    "max_pitch_rate_dps": ("rel", 0.03,
                           "the angular momentum gained about the sill: the gravity-only comparison "
                           "agrees within 1.4 %; twice that"),
    "ignition_time_s": ("abs", 0.25,
                        "the first pitch peak is flat: its time moves by a rate offset over the pitch "
                        "acceleration there (6.3 deg/s^2 at the baseline), so a 3 % rate tolerance of "
                        "~27 deg/s would allow ~0.13 s; 0.25 s leaves room for a flatter peak"),
    "ignition_pitch_deg": ("abs", 4.0, "as the maximum pitch (at a found peak they are the same value)"),
    "ignition_pitch_rate_dps": ("abs", 1.0,
                                "zero at a found peak on both sides; at the end of the span (no peak) the "
                                "rate there, held to the rate tolerance: 3 % of the 23-43 deg/s largest "
                                "rates of the studies, ~1 deg/s"),
    "ignition_altitude_m": ("abs", 20.0,
                            "set by the ignition time: the vehicle sinks relative to the carrier at "
                            "62 m/s at the baseline's peak, times the 0.25 s of the ignition time: 16 m"),
    "ignition_separation_m": ("abs", 20.0,
                              "as the altitude: 73 m/s of separation rate at the baseline's peak, times "
                              "0.25 s: 18 m"),
    "min_ceiling_clearance_m": ("abs", 0.05,
                                "reached just before exit as the nose rises: ~6-7 cm per degree of "
                                "pitch there, and the rigid sill gives 2-4 cm more clearance (the "
                                "gravity-only comparison); 5 cm"),
}
def _val(metrics, name):
    v = getattr(metrics, name) if not isinstance(metrics, dict) else metrics[name]
    return float(v)


def compare(sim, mjx):
    """Rows (name, simulator, MJX, difference, allowed, ok) for every metric and flag;
    `sim` and `mjx` are `Metrics` or dicts of floats."""
    rows = []
    for name, (kind, tol, _) in TOLERANCES.items():
        a, b = _val(sim, name), _val(mjx, name)
        rows.append((name, a, b, b - a, allowed(kind, tol, a), within(kind, tol, a, b, nan_matches=True)))
    for name in FLAGS:
        a, b = bool(_val(sim, name)), bool(_val(mjx, name))
        rows.append((name, a, b, None, None, a == b))
    return rows


def misfits(sim, mjx):
    """The metrics outside their tolerance: {name: (simulator, MJX, allowed)}."""
    return {r[0]: (r[1], r[2], r[4]) for r in compare(sim, mjx) if not r[5]}


def table(sim, mjx):
    """Plain-text table of the comparison, for failure messages."""
    lines = []
    for name, a, b, d, allowed, ok in compare(sim, mjx):
        if d is None:
            lines.append(f"  {name:<26} simulator {a!s:>10}   MJX {b!s:>10}   {'ok' if ok else 'DIFFERS'}")
        else:
            lines.append(f"  {name:<26} simulator {a:10.4f}   MJX {b:10.4f}   diff {d:+9.4f}   "
                         f"allowed {allowed:8.4f}   {'ok' if ok else 'OUTSIDE'}")
    return "\n".join(lines)
