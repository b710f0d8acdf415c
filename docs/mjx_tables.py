"""Regenerate the MJX cross-validation tables of docs/mjx.md (float64; ~10 minutes on 2 CPU cores).

    python docs/mjx_tables.py            # rewrites the tables between the markers in docs/mjx.md

1. every metric of the paper's studies (carrier pitch 3 / 5 / 8 deg, without the parachute,
   drag area 2 / 4 m^2; the baseline is pitch 5 deg with CA 3 m^2), and of the baseline in
   moderate turbulence, from the simulator and
   from MJX, the difference and the tolerance of `airlaunch_jax.crosscheck.tolerances`; also written to
   results/mjx_crosscheck.csv;
2. MJX's time step: the baseline at 0.25, 0.5, 1 and 2 ms;
3. the quantities the tolerances are built from (pitch acceleration at the baseline's peak,
   sink and separation rates there);
4. `jax.vmap` of MJX rollouts (`batched_mjx_metrics`) against single runs, and their time.
Needs the `mjx` extra.
"""
import csv
import dataclasses
import math
import os
import platform
import re
import sys
import time

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)

import airlaunch_jax as aj  # noqa: E402
from airlaunch_jax.crosscheck import tolerances as crosscheck  # noqa: E402
from airlaunch_jax.crosscheck.mjx import batched_mjx_metrics, mjx_simulate, mjx_versions  # noqa: E402
from airlaunch_jax.sim.metrics import FLAGS, NAMES  # noqa: E402
from airlaunch_jax.studies.paper import STUDIES  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
DOC = os.path.join(HERE, "mjx.md")
CSV = os.path.join(HERE, "..", "results", "mjx_crosscheck.csv")
ALL = NAMES + FLAGS


def _row(cells):
    return "| " + " | ".join(cells) + " |"


MODERATE_TURBULENCE_MPS = 1.63   # MIL-F-8785C at 10 km, moderate (the scenario's Turbulence docstring)


def cases():
    """The studies' distinct cases, in order (the baseline appears in all three: once), and the
    baseline in moderate turbulence (the same gust realisation, key 0, in both engines)."""
    seen, out = set(), []
    for _, _, group in STUDIES:
        for label, s in group:
            key = repr(s)
            if key not in seen:
                seen.add(key)
                out.append((label if label not in ("pitch 5 deg",) else "baseline (pitch 5 deg, CA 3 m^2)", s))
    base = aj.default_scenario()
    out.append(("baseline, moderate turbulence",
                dataclasses.replace(base, turbulence=dataclasses.replace(base.turbulence,
                                                                         intensity_mps=MODERATE_TURBULENCE_MPS))))
    return out


def _fmt(x, name):
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if not math.isfinite(x):
        return "-"
    return f"{x:.3f}" if not name.endswith("_m") or abs(x) < 100 else f"{x:.2f}"


def crosscheck_table():
    rows, csv_rows, worst = [], [], []
    for label, s in cases():
        t0 = time.perf_counter()
        sim = aj.metrics(aj.simulate(s))
        jax.block_until_ready(sim)
        t1 = time.perf_counter()
        mj = aj.metrics(mjx_simulate(s))
        jax.block_until_ready(mj)
        t2 = time.perf_counter()
        print(f"{label}: simulator {t1 - t0:.1f} s, MJX {t2 - t1:.1f} s (compilation included)", file=sys.stderr,
              flush=True)
        comp = crosscheck.compare(sim, mj)
        rows.append((label, comp))
        for name, a, b, d, allowed, ok in comp:
            csv_rows.append(dict(case=label, metric=name, simulator=a, mjx=b, difference="" if d is None else d,
                                 allowed="" if allowed is None else allowed, within=ok))
            if d is not None and allowed:
                worst.append((abs(d) / allowed, label, name))
    head = _row(["metric", "tolerance"] + [label for label, _ in rows])
    lines = [head, _row(["---"] * (2 + len(rows)))]
    for i, name in enumerate(ALL):
        tol = crosscheck.TOLERANCES.get(name)
        tol_s = "equal" if tol is None else (f"{tol[1]:g}" if tol[0] == "abs" else f"{100 * tol[1]:g} %")
        cells = [f"`{name}`", tol_s]
        for _, comp in rows:
            _, a, b, d, allowed, ok = comp[i]
            mark = "" if ok else " **(outside)**"
            cells.append(f"{_fmt(a, name)} / {_fmt(b, name)}{mark}")
        lines.append(_row(cells))
    with open(CSV, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(csv_rows[0]))
        w.writeheader()
        w.writerows(csv_rows)
    worst.sort(reverse=True)
    summary = ", ".join(f"{name} in {label} ({100 * r:.0f} % of its tolerance)" for r, label, name in worst[:3])
    n_out = sum(1 for _, comp in rows for r in comp if not r[5])
    return "\n".join(lines) + f"\n\nCells: simulator / MJX. {n_out} values outside their tolerance; closest to it: " \
        + summary + "."


def step_table():
    s = aj.default_scenario()
    sim = aj.metrics(aj.simulate(s))
    shown = ("exit_time_s", "max_pitch_deg", "max_pitch_rate_dps", "ignition_time_s", "ignition_altitude_m",
             "min_ceiling_clearance_m")
    lines = [_row(["MJX step (ms)"] + [f"`{n}`" for n in shown] + ["run (s)"]), _row(["---"] * (len(shown) + 2))]
    lines.append(_row(["simulator (RK4, 10 ms)"] + [f"{float(getattr(sim, n)):.4f}" for n in shown] + [""]))
    for dt in (0.00025, 0.0005, 0.001, 0.002):
        mjx_simulate(s, timestep_s=dt)            # compile
        t0 = time.perf_counter()
        m = aj.metrics(mjx_simulate(s, timestep_s=dt))
        jax.block_until_ready(m)
        run = time.perf_counter() - t0
        lines.append(_row([f"{1e3 * dt:g}"] + [f"{float(getattr(m, n)):.4f}" for n in shown] + [f"{run:.1f}"]))
    return "\n".join(lines)


def tolerance_inputs():
    s = aj.default_scenario()
    tr = aj.simulate(s)
    m = aj.metrics(tr)
    t = np.asarray(tr.t_s)
    i = int(np.searchsorted(t, float(m.ignition_time_s)))
    sl = slice(max(i - 5, 0), min(i + 5, t.size))
    accel = np.polyfit(t[sl], np.asarray(tr.pitch_rate_dps)[sl], 1)[0]
    sink = np.polyfit(t[sl], np.asarray(tr.altitude_m)[sl], 1)[0]
    sep = np.polyfit(t[sl], np.asarray(tr.separation_m)[sl], 1)[0]
    return (f"At the baseline's pitch peak (t = {float(m.ignition_time_s):.2f} s): pitch acceleration "
            f"{accel:.2f} deg/s^2, altitude rate {sink:.1f} m/s, separation rate {sep:.1f} m/s.")


def vmap_check():
    s = aj.default_scenario()
    short = dataclasses.replace(s, sim=dataclasses.replace(s.sim, duration_s=2.0))
    pitch, ca = np.array([4.0, 7.0]), np.array([2.5, 3.5])
    t0 = time.perf_counter()
    batch = batched_mjx_metrics(short, pitch, ca)
    jax.block_until_ready(batch)
    t1 = time.perf_counter()
    diffs = []
    for j in range(2):
        one = dataclasses.replace(short, carrier=dataclasses.replace(short.carrier, pitch_deg=float(pitch[j])),
                                  chute=dataclasses.replace(short.chute, drag_area_m2=float(ca[j])))
        single = aj.metrics(mjx_simulate(one))
        for n in ("max_pitch_deg", "max_pitch_rate_dps", "min_ceiling_clearance_m", "ignition_altitude_m"):
            diffs.append(abs(float(getattr(batch, n)[j]) - float(getattr(single, n))))
    return (f"`batched_mjx_metrics` over 2 scenarios (pitch 4 and 7 deg, CA 2.5 and 3.5 m^2, 2 s of flight): "
            f"largest difference from single `mjx_simulate` runs {max(diffs):.2e} (pitch in deg, lengths in m); "
            f"{t1 - t0:.1f} s with compilation.")


def _replace(text, marker, body):
    pat = re.compile(rf"<!-- {marker} -->\n.*?<!-- /{marker} -->", re.S)
    if not pat.search(text):
        raise SystemExit(f"docs/mjx.md lacks the markers <!-- {marker} --> ... <!-- /{marker} -->")
    return pat.sub(lambda mt: f"<!-- {marker} -->\n{body}\n<!-- /{marker} -->", text)


def main(argv=None):
    import argparse
    ap = argparse.ArgumentParser(description="regenerate docs/mjx.md's tables")
    ap.add_argument("--parts", default="crosscheck,tolerance-inputs,step,vmap",
                    help="comma-separated: crosscheck, tolerance-inputs, step, vmap (default: all)")
    wanted = ap.parse_args(argv).parts.split(",")
    v = mjx_versions()
    cpu = platform.processor() or platform.machine()
    header = (f"Generated by `python docs/mjx_tables.py`: mujoco {v['mujoco']}, mujoco-mjx {v['mujoco-mjx']}, "
              f"jax {jax.__version__}, float64, {os.cpu_count()} CPU cores ({cpu}).")
    parts = (("crosscheck", lambda: header + "\n\n" + crosscheck_table()), ("tolerance-inputs", tolerance_inputs),
             ("step", step_table), ("vmap", vmap_check))
    for marker, make in parts:          # each table written as soon as it is made
        if marker not in wanted:
            continue
        body = make()
        print(body, "\n", flush=True)
        with open(DOC) as f:
            text = _replace(f.read(), marker, body)
        with open(DOC, "w") as f:
            f.write(text)


if __name__ == "__main__":
    main()
