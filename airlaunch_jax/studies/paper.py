"""The source paper's three parametric studies (its section 3): cases, runs, figures, trends.

3.1 carrier pitch 3 / 5 / 8 deg, 3.2 with and without the guide parachute, 3.3 parachute
drag area CA 2 / 3 / 4 m^2, each built from `default_scenario()` by changing one value.
`run_studies` simulates every case, draws one figure per study, writes the metrics to CSV
and checks the paper's reported trends against them (`evaluate_trends`, which works on a
plain metrics table so it can be checked without simulating).
"""
import csv
import dataclasses
import math
import os
import time
from dataclasses import dataclass

import numpy as np

from ..model.scenario import default_scenario
from ..montecarlo.criteria import IGNITION_WINDOW_DEG
from ..sim.metrics import FLAGS, NAMES, metrics, unit_of
from ..sim.trajectory import simulate
from ..model.validation import validate


# case labels; `evaluate_trends` looks cases up by these
PITCH_3, PITCH_5, PITCH_8 = "pitch 3 deg", "pitch 5 deg", "pitch 8 deg"
WITH_CHUTE, WITHOUT_CHUTE = "with parachute", "without parachute"
CA_2, CA_3, CA_4 = "CA 2 m^2", "CA 3 m^2", "CA 4 m^2"
BASELINE_STUDY, BASELINE_CASE = "baseline", "default scenario"

CSV_COLUMNS = ("study", "case", "carrier_pitch_deg", "chute_drag_area_m2") + NAMES + FLAGS


def _with_pitch(s, pitch_deg):
    return dataclasses.replace(s, carrier=dataclasses.replace(s.carrier, pitch_deg=pitch_deg))


def _with_drag_area(s, drag_area_m2):
    return dataclasses.replace(s, chute=dataclasses.replace(s.chute, drag_area_m2=drag_area_m2))


def _without_chute(s):
    return dataclasses.replace(s, chute=None)


def _build_studies():
    base = default_scenario()   # 5 deg, CA 3 m^2
    return (
        ("3.1", "Study 3.1: carrier pitch 3 / 5 / 8 deg (parachute CA 3 m^2)",
         [(PITCH_3, _with_drag_area(_with_pitch(base, 3.0), 3.0)),
          (PITCH_5, _with_drag_area(_with_pitch(base, 5.0), 3.0)),
          (PITCH_8, _with_drag_area(_with_pitch(base, 8.0), 3.0))]),
        ("3.2", "Study 3.2: with and without the guide parachute (pitch 5 deg, CA 3 m^2)",
         [(WITH_CHUTE, _with_drag_area(_with_pitch(base, 5.0), 3.0)),
          (WITHOUT_CHUTE, _without_chute(_with_pitch(base, 5.0)))]),
        ("3.3", "Study 3.3: parachute drag area CA 2 / 3 / 4 m^2 (pitch 5 deg)",
         [(CA_2, _with_drag_area(_with_pitch(base, 5.0), 2.0)),
          (CA_3, _with_drag_area(_with_pitch(base, 5.0), 3.0)),
          (CA_4, _with_drag_area(_with_pitch(base, 5.0), 4.0))]),
    )


# (study id, title, [(case label, Scenario)])
STUDIES = _build_studies()


# ---------------------------------------------------------------- metrics as plain values

def metrics_dict(m):
    """A Metrics as {name: float} for NAMES plus {flag: bool} for ignition_found, finite."""
    out = {name: float(np.asarray(getattr(m, name))) for name in NAMES}
    out.update({name: bool(np.asarray(getattr(m, name))) for name in FLAGS})
    return out


def varied_values(scenario):
    """The values the studies vary: carrier pitch (deg) and drag area (m^2, or 'none')."""
    ca = "none" if scenario.chute is None else float(scenario.chute.drag_area_m2)
    return {"carrier_pitch_deg": float(scenario.carrier.pitch_deg), "chute_drag_area_m2": ca}


def write_metrics_csv(rows, path):
    """rows: dicts with CSV_COLUMNS keys. Floats are written with full precision."""
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})


def read_metrics_csv(path):
    """The table `evaluate_trends` takes, {study: {case: {name: value}}}, from a CSV."""
    table = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            values = {name: float(row[name]) for name in NAMES}
            values.update({name: row[name] == "True" for name in FLAGS})
            table.setdefault(row["study"], {})[row["case"]] = values
    return table


# ---------------------------------------------------------------- the paper's trends

@dataclass(frozen=True)
class TrendRow:
    """One checked sub-claim: which trend, what exactly is claimed, the numbers, verdict."""
    trend: str     # e.g. "1. Higher carrier pitch"
    claim: str     # e.g. "earlier exit: exit_time_s decreases 3 -> 5 -> 8 deg"
    figures: str   # the compared values
    holds: bool
    margin: float = math.nan   # by how much it holds (smallest step in the claimed direction; metric units)
    noise: float = math.nan    # the metric's spread under 1 % input perturbations (same units)

    @property
    def marginal(self):
        """Holds, but by less than the metric moves when an input moves by 1 %."""
        return self.holds and math.isfinite(self.noise) and not self.margin > self.noise






def _get(table, study, case, name):
    try:
        return table[study][case][name]
    except (KeyError, TypeError):
        return None


def _num(table, study, case, name):
    v = _get(table, study, case, name)
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _show(x, name):
    return f"{x:.3f} {unit_of(name)}" if math.isfinite(x) else "nan"


def _noise(noise, study, cases, name):
    """Largest spread of `name` over `cases` under the 1 % perturbations (NaN: not measured)."""
    spreads = [_num(noise, study, c, name) for c in cases]
    return max(spreads) if spreads and all(math.isfinite(s) for s in spreads) else math.nan


def _ordered(table, study, cases, name, increasing, noise=None):
    """A strictly monotone series over `cases` (NaN or missing: does not hold).

    The figures list the values in case order; the verdict, not the text, says which way
    they go. The margin is the smallest step in the claimed direction."""
    values = [_num(table, study, c, name) for c in cases]
    pairs = list(zip(values, values[1:]))
    holds = all(b > a if increasing else b < a for a, b in pairs)
    steps = [(b - a) if increasing else (a - b) for a, b in pairs]
    margin = min(steps) if steps and all(math.isfinite(s) for s in steps) else math.nan
    figures = f"{name}: " + " -> ".join(f"{_show(v, name)} ({c})" for c, v in zip(cases, values))
    return figures, holds, margin, _noise(noise or {}, study, cases, name)


def _in_window(table, study, case, noise=None):
    lo, hi = IGNITION_WINDOW_DEG
    p = _num(table, study, case, "ignition_pitch_deg")
    margin = min(p - lo, hi - p) if math.isfinite(p) else math.nan
    return (f"ignition_pitch_deg = {_show(p, 'ignition_pitch_deg')} ({case})", lo <= p <= hi, margin,
            _noise(noise or {}, study, [case], "ignition_pitch_deg"))


def _found(table, study, case):
    found = _get(table, study, case, "ignition_found")
    found = bool(found) if found is not None else False
    t = _num(table, study, case, "ignition_time_s")
    when = f" at {_show(t, 'ignition_time_s')}" if found else " (none before the end of the span)"
    return f"ignition_found = {found} ({case}){when}", found


def evaluate_trends(table, noise=None):
    """Check the source paper's reported trends against a metrics table.

    table: {study id: {case label: {metric name: value}}} with the study ids of STUDIES,
    the case labels of this module and "baseline" / "default scenario" for the default
    run; values as `metrics_dict` gives them. Missing or NaN values make a claim fail.
    Returns one TrendRow per sub-claim, in the paper's order, then the baseline check.
    """
    t1, t2, t3 = ("1. Higher carrier pitch", "2. Parachute vs none (5 deg, CA 3 m^2)",
                  "3. Larger parachute CA (5 deg)")
    pitch = [PITCH_3, PITCH_5, PITCH_8]
    chute = [WITH_CHUTE, WITHOUT_CHUTE]
    area = [CA_2, CA_3, CA_4]
    rows = []

    def add(trend, claim, result):
        rows.append(TrendRow(trend, claim, result[0], bool(result[1]), *result[2:]))

    add(t1, "faster separation: exit_time_s decreases 3 -> 5 -> 8 deg",
        _ordered(table, "3.1", pitch, "exit_time_s", increasing=False, noise=noise))
    add(t1, "less ceiling risk: min_ceiling_clearance_m increases 3 -> 5 -> 8 deg",
        _ordered(table, "3.1", pitch, "min_ceiling_clearance_m", increasing=True, noise=noise))
    add(t1, "better ignition altitude: ignition_altitude_m increases 3 -> 5 -> 8 deg",
        _ordered(table, "3.1", pitch, "ignition_altitude_m", increasing=True, noise=noise))

    add(t2, "faster separation: exit_time_s lower with the parachute",
        _ordered(table, "3.2", chute, "exit_time_s", increasing=True, noise=noise))
    add(t2, "less ceiling risk: min_ceiling_clearance_m larger with the parachute",
        _ordered(table, "3.2", chute, "min_ceiling_clearance_m", increasing=False, noise=noise))
    add(t2, "ignition attitude reached: a pitch peak after exit with the parachute",
        _found(table, "3.2", WITH_CHUTE))
    lo, hi = IGNITION_WINDOW_DEG
    add(t2, f"ignition attitude reached: {lo:g} <= ignition_pitch_deg <= {hi:g} with the parachute",
        _in_window(table, "3.2", WITH_CHUTE, noise))
    add(t2, "pitch rate restrained: max_pitch_rate_dps lower with the parachute",
        _ordered(table, "3.2", chute, "max_pitch_rate_dps", increasing=True, noise=noise))

    add(t3, "lower max pitch: max_pitch_deg decreases CA 2 -> 3 -> 4",
        _ordered(table, "3.3", area, "max_pitch_deg", increasing=False, noise=noise))
    add(t3, "lower max pitch rate: max_pitch_rate_dps decreases CA 2 -> 3 -> 4",
        _ordered(table, "3.3", area, "max_pitch_rate_dps", increasing=False, noise=noise))
    add(t3, "faster separation: exit_time_s decreases CA 2 -> 3 -> 4",
        _ordered(table, "3.3", area, "exit_time_s", increasing=False, noise=noise))
    add(t3, "less ceiling risk: min_ceiling_clearance_m increases CA 2 -> 3 -> 4",
        _ordered(table, "3.3", area, "min_ceiling_clearance_m", increasing=True, noise=noise))

    tb = "Baseline (default scenario)"
    add(tb, "a pitch peak after exit (ignition point) is found",
        _found(table, BASELINE_STUDY, BASELINE_CASE))
    add(tb, f"{lo:g} <= ignition_pitch_deg <= {hi:g}",
        _in_window(table, BASELINE_STUDY, BASELINE_CASE, noise))
    return rows


def verdict(holds, marginal=False):
    return ("HOLDS (marginal)" if marginal else "HOLDS") if holds else "DOES NOT HOLD"


def _against_noise(r):
    if not math.isfinite(r.margin):
        return "-"
    if not math.isfinite(r.noise):
        return f"{r.margin:.4g}"
    ratio = r.margin / r.noise if r.noise > 0 else math.inf
    return f"{r.margin:.4g} vs {r.noise:.3g} ({ratio:.3g}x)"


def trend_table_markdown(rows):
    """The rows as a Markdown table: trend, claim, compared figures, margin against noise, verdict."""
    lines = ["| # | Trend | Claim | Compared figures | Margin vs noise | Result |",
             "|---|---|---|---|---|---|"]
    for i, r in enumerate(rows, 1):
        cells = [str(i), r.trend, r.claim, r.figures, _against_noise(r), f"**{verdict(r.holds, r.marginal)}**"]
        lines.append("| " + " | ".join(c.replace("|", "/") for c in cells) + " |")
    return "\n".join(lines) + "\n"


def trend_report_markdown(rows):
    held = sum(r.holds for r in rows)
    marginal = sum(r.marginal for r in rows)
    return (
        "# Source paper trends against this simulator\n\n"
        "Cases from `airlaunch_jax.studies.paper.STUDIES`; figures from `study_metrics.csv` "
        "(`study_3_1.png`, `study_3_2.png`, `study_3_3.png` show the time histories). "
        "Orderings are strict; a NaN or missing value fails its claim. The ignition point is "
        "the first pitch peak after exit; where none occurs before the end of the span the "
        "ignition values are those at the end of the span.\n\n"
        "Margin vs noise: the smallest step in the claimed direction (for the window, the "
        "distance to its nearer edge) against the metric's noise, the largest spread of that "
        f"metric over the compared cases when each of {', '.join(f'`{a}.{b}`' for a, b in NOISE_FIELDS)} "
        f"is moved by +-{100 * NOISE_FRACTION:g} % one at a time. A claim that holds by less than "
        "its noise is marked marginal: a 1 % change of an input could reverse it.\n\n"
        + trend_table_markdown(rows)
        + f"\n{held} of {len(rows)} sub-claims hold"
        + (f", {marginal} of them marginally" if marginal else "") + ".\n"
    )


# ---------------------------------------------------------------- the metrics' noise

NOISE_FRACTION = 0.01
NOISE_FIELDS = (("vehicle", "mass_kg"), ("vehicle", "cg_from_nozzle_fraction"),
                ("hold", "friction_coefficient"), ("carrier", "speed_mps"))


def perturbed(scenario):
    """The scenario with each of NOISE_FIELDS moved by -1 % and +1 %, one at a time."""
    out = []
    for part, name in NOISE_FIELDS:
        obj = getattr(scenario, part)
        for sign in (-1.0, 1.0):
            value = float(getattr(obj, name)) * (1.0 + sign * NOISE_FRACTION)
            out.append(dataclasses.replace(scenario, **{part: dataclasses.replace(obj, **{name: value})}))
    return out


def _stack(scenarios):
    import jax
    import jax.numpy as jnp
    return jax.tree_util.tree_map(lambda *xs: jnp.stack([jnp.asarray(x) for x in xs]), *scenarios)


def perturbation_spread(scenario, values):
    """{metric: max - min} over the nominal values and the runs of `perturbed(scenario)`.

    The perturbed runs share the nominal's static structure, so they run as one batch."""
    import jax
    cases = perturbed(scenario)
    for s in cases:
        validate(s)           # concrete values are checked before they are batched
    batch = _stack(cases)
    m = jax.jit(jax.vmap(lambda s: metrics(simulate(s, axis_name="batch")), axis_name="batch"))(batch)
    spread = {}
    for name in NAMES:
        xs = np.append(np.asarray(getattr(m, name), dtype=float), values[name])
        spread[name] = float(np.max(xs) - np.min(xs)) if np.all(np.isfinite(xs)) else math.nan
    return spread


# ---------------------------------------------------------------- running the studies

def run_studies(out_dir="results", progress=print):
    """Run every study case, write figures, metrics CSV and the trend report.

    Writes <out_dir>/study_3_1.png, study_3_2.png, study_3_3.png, study_metrics.csv and
    study_trends.md. progress: called with one line per case (None: silent). A scenario
    that occurs in several studies is simulated once. Returns [(trend claim, holds)].
    """
    from ..pictures.plotting import plot_study   # matplotlib only when figures are drawn

    say = progress if progress is not None else (lambda _line: None)
    os.makedirs(out_dir, exist_ok=True)
    done = []   # (scenario, trajectory, metrics dict, first label)
    start = time.perf_counter()

    def run(study_id, label, scenario):
        for s, traj, values, where in done:
            if s == scenario:
                say(f"[{time.perf_counter() - start:6.1f} s] study {study_id} | {label}: "
                    f"same scenario as {where}, reused")
                return traj, values
        t0 = time.perf_counter()
        traj = simulate(scenario)
        values = metrics_dict(metrics(traj))
        elapsed = time.perf_counter() - t0
        status = ("exit {exit_time_s:.2f} s, ignition pitch {ignition_pitch_deg:.1f} deg, "
                  "min clearance {min_ceiling_clearance_m:.2f} m".format(**values)
                  if values["finite"] else "NON-FINITE run")
        say(f"[{time.perf_counter() - start:6.1f} s] study {study_id} | {label}: "
            f"simulated in {elapsed:.1f} s ({status})")
        t0 = time.perf_counter()
        values["_spread"] = perturbation_spread(scenario, values)
        say(f"[{time.perf_counter() - start:6.1f} s] study {study_id} | {label}: "
            f"{2 * len(NOISE_FIELDS)} runs at +-{100 * NOISE_FRACTION:g} % inputs in {time.perf_counter() - t0:.1f} s")
        done.append((scenario, traj, values, f"{study_id} {label}"))
        return traj, values

    csv_rows, table, noise = [], {}, {}

    def record(study_id, label, scenario, values):
        plain = {k: v for k, v in values.items() if k != "_spread"}
        table.setdefault(study_id, {})[label] = plain
        noise.setdefault(study_id, {})[label] = values["_spread"]
        csv_rows.append({"study": study_id, "case": label, **varied_values(scenario), **plain})

    for study_id, title, cases in STUDIES:
        labelled = []
        for label, scenario in cases:
            traj, values = run(study_id, label, scenario)
            labelled.append((label, traj))
            record(study_id, label, scenario, values)
        path = os.path.join(out_dir, f"study_{study_id.replace('.', '_')}.png")
        plot_study(title, labelled, path)
        say(f"[{time.perf_counter() - start:6.1f} s] wrote {path}")

    base = default_scenario()
    _, values = run(BASELINE_STUDY, BASELINE_CASE, base)
    record(BASELINE_STUDY, BASELINE_CASE, base, values)

    csv_path = os.path.join(out_dir, "study_metrics.csv")
    write_metrics_csv(csv_rows, csv_path)
    rows = evaluate_trends(table, noise)
    md_path = os.path.join(out_dir, "study_trends.md")
    with open(md_path, "w") as f:
        f.write(trend_report_markdown(rows))
    say(f"[{time.perf_counter() - start:6.1f} s] wrote {csv_path} and {md_path}")
    return [(f"{r.trend}: {r.claim}", r.holds) for r in rows]
