"""Does the calibration's posterior tell the truth, and how long does it take?

    python -m benchmarks.calibration_check --realisations 50 --out results/calibration_check.md

1. Time: 4 fields calibrated to one 12-s pitch series at 50 Hz, compilation included (a fresh
   program: the first call of the process), then the same to three experiments.
2. Coverage, on a held-back synthetic drop (another truth, other channels, fresh noise for each
   realisation): over R noise realisations, the share of 95 % intervals (posterior mean +- 1.96
   std) that hold the truth, and each field's posterior std against the spread of the modes
   over the realisations (the frequentist spread the posterior's std should match: 0.5-2x).

Synthetic data are simulated at the truth with the default scenario's model, so the model is
right by construction: this checks the inference (the solver, Laplace's approximation, the
transforms), not the model.
"""
import argparse
import sys
import time

import numpy as np

import airlaunch_jax as aj
from benchmarks.bench_simulate import machine_line
from airlaunch_jax.calibration.experiments import Experiment, Series
from airlaunch_jax.calibration.fit import calibrate, float64_everywhere
from airlaunch_jax.model.dispersions import Dispersions, TruncatedNormal, Uniform, set_path

PRIORS = Dispersions({
    "vehicle.cg_from_nozzle_fraction": TruncatedNormal(0.44, 0.015, 0.40, 0.48),
    "chute.drag_area_m2": Uniform(1.0, 6.0),
    "vehicle.pitch_gyration_m": Uniform(5.0, 7.0),
    "aero.axial_coefficient": TruncatedNormal(0.4, 0.1, 0.1, 0.8),
})
# the timing case's truth, and the held-back drop's (another truth, other channels)
TRUTH_TIME = {"vehicle.cg_from_nozzle_fraction": 0.449, "chute.drag_area_m2": 3.2,
              "vehicle.pitch_gyration_m": 5.6, "aero.axial_coefficient": 0.45}
TRUTH_HELD = {"vehicle.cg_from_nozzle_fraction": 0.452, "chute.drag_area_m2": 2.7,
              "vehicle.pitch_gyration_m": 6.1, "aero.axial_coefficient": 0.33}


def _at(scenario, values):
    for p, v in values.items():
        scenario = set_path(scenario, p, v)
    return scenario


def _samples(truth, overrides=None):
    with float64_everywhere():
        tr = aj.simulate(_at(aj.default_scenario(), {**truth, **(overrides or {})}))
        return {k: np.asarray(getattr(tr, k)) for k in ("t_s", "pitch_deg", "pitch_rate_dps",
                                                          "pallet_distance_m", "separation_m")}


def _series(s, channel, every, std, rng, start=1):
    t = s["t_s"][start::every]
    y = s[channel][start::every]
    return Series(channel, t, y + std * rng.normal(size=y.size), std)


def timing(progress):
    rng = np.random.default_rng(0)
    s = _samples(TRUTH_TIME)
    one = [Experiment("pitch at 50 Hz", {}, (_series(s, "pitch_deg", 1, 0.5, rng),))]
    t0 = time.perf_counter()
    cal1 = calibrate(aj.default_scenario(), PRIORS, one, progress=progress)
    first = time.perf_counter() - t0
    three = []
    for k, pitch in enumerate((4.0, 5.0, 6.0)):
        sk = _samples(TRUTH_TIME, {"carrier.pitch_deg": pitch})
        three.append(Experiment(f"carrier pitch {pitch:g}", {"carrier.pitch_deg": pitch},
                                (_series(sk, "pitch_deg", 2, 0.5, rng),)))
    t0 = time.perf_counter()
    cal3 = calibrate(aj.default_scenario(), PRIORS, three, progress=progress)
    return cal1, first, cal3, time.perf_counter() - t0


def held_back_experiment(s, rng):
    return Experiment("held-back drop", {}, (_series(s, "pitch_rate_dps", 1, 1.0, rng),
                                              _series(s, "pallet_distance_m", 5, 0.05, rng, start=5)))


def coverage(n, progress):
    s = _samples(TRUTH_HELD)
    rows = []
    for k in range(n):
        rng = np.random.default_rng(1000 + k)
        t0 = time.perf_counter()
        cal = calibrate(aj.default_scenario(), PRIORS, [held_back_experiment(s, rng)], progress=False)
        rows.append((cal, time.perf_counter() - t0))
        progress(f"  realisation {k + 1}/{n}: {'converged' if cal.converged else 'NOT converged'} in "
                 f"{cal.steps} steps, {rows[-1][1]:.1f} s; " +
                 ", ".join(f"{p.split('.')[-1]} {cal.mean[p]:.5g} +- {cal.std[p]:.2g}" for p in cal.paths))
    return rows


def report(cal1, first, cal3, three_s, rows):
    paths = cal1.paths
    out = ["# Calibration: time and coverage", "",
           f"{machine_line()}. `python -m benchmarks.calibration_check --realisations {len(rows)}`.", "",
           "## Time (2-core CPU, compilation included in the first)", "",
           "| case | fields | observations | converged | steps | evaluations | seconds |", "|---|---|---|---|---|---|---|",
           f"| one 12-s pitch series at 50 Hz (first call: compiles) | {len(paths)} | "
           f"{sum(e.count() for e in cal1.experiments)} | {cal1.converged} | {cal1.steps} | {len(cal1.history)} | {first:.1f} |",
           f"| three experiments (carrier pitch 4, 5, 6 deg), 25 Hz | {len(paths)} | "
           f"{sum(e.count() for e in cal3.experiments)} | {cal3.converged} | {cal3.steps} | {len(cal3.history)} | {three_s:.1f} |",
           "", "The one-series case, prior to posterior (truth: " +
           ", ".join(f"{p} = {v:g}" for p, v in TRUTH_TIME.items()) + "):", "", cal1.table(), "",
           cal1.information_table(), ""]
    cals = [c for c, _ in rows]
    ok = [c.converged for c in cals]
    out += ["## Coverage on a held-back drop", "",
            "Truth: " + ", ".join(f"{p} = {v:g}" for p, v in TRUTH_HELD.items()) +
            "; observed: pitch rate at 50 Hz (std 1 deg/s) and pallet distance at 10 Hz (std 5 cm), fresh "
            f"noise in each of {len(rows)} realisations ({sum(ok)} converged; "
            f"median {np.median([t for _, t in rows]):.1f} s each).", "",
            "| field | truth | mean of posterior means | posterior std (median) | spread of the modes | std / spread | "
            "95 % intervals holding the truth | realisations within 2 std |",
            "|---|---|---|---|---|---|---|---|"]
    for p in paths:
        truth = TRUTH_HELD[p]
        means = np.array([c.mean[p] for c in cals])
        stds = np.array([c.std[p] for c in cals])
        modes = np.array([c.values[p] for c in cals])
        spread = modes.std(ddof=1)
        held = np.mean(np.abs(means - truth) <= 1.96 * stds)
        within2 = np.mean(np.abs(means - truth) <= 2.0 * stds)
        out.append(f"| {p} | {truth:g} | {means.mean():.5g} | {np.median(stds):.3g} | {spread:.3g} | "
                   f"{np.median(stds) / spread:.2f} | {100 * held:.0f} % | {100 * within2:.0f} % |")
    every = np.mean([all(abs(c.mean[p] - TRUTH_HELD[p]) <= 2.0 * c.std[p] for p in paths) for c in cals])
    out += ["", f"Every field within 2 std of the truth at once: {100 * every:.0f} % of the realisations "
            f"(independent fields at 95.4 % each would give {100 * 0.9545 ** len(paths):.0f} %).", "",
            "Acceptance: every 95 % interval share in 90-99 %; each std / spread in 0.5-2.", ""]
    return "\n".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--realisations", type=int, default=50)
    ap.add_argument("--out", default="results/calibration_check.md")
    args = ap.parse_args(argv)
    say = lambda s: print(s, flush=True)
    say("timing: 4 fields, one 12-s series at 50 Hz (compiles first) ...")
    cal1, first, cal3, three_s = timing(say)
    say(f"  {first:.1f} s; three experiments {three_s:.1f} s")
    say(f"coverage: {args.realisations} noise realisations of the held-back drop ...")
    rows = coverage(args.realisations, say)
    text = report(cal1, first, cal3, three_s, rows)
    with open(args.out, "w") as fh:
        fh.write(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
