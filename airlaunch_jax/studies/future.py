"""Studies of the source paper's future work (its conclusion): the carrier's response to the
load, and the parachute in the carrier's wake. Each compares flights with the option on and
off, from `default_scenario()` with one value changed at a time.

`carrier_motion_study`: vehicle masses 20-40 t (the carrier's own 167.3 t the same, so its
gross mass grows with the load), fixed and moving carrier, and at the default mass the
autopilot's gains halved and doubled (they are estimates: how far the answer rests on them).

`chute_wake_study`: riser lengths 10-60 m, the canopy in the free stream and in the wake,
for the analytic wake and the shipped CFD fit.

`riser_line_study` (issue 30, item 3): the riser with mass against the massless one, the
snatch load at inflation and the flight, for line densities 0.1-1 kg/m and 2-16 segments.

`slosh_study` (issue 30, item 4): propellant slosh against the frozen liquid, for fill levels
0.2-0.95 and one, two or three tanks holding the same liquid (8 m of tank in all).
"""
import csv
import dataclasses
import os
import time

import numpy as np

from ..model.scenario import CarrierMotion, Slosh, default_scenario
from ..model.validation import stable_dt
from ..montecarlo.criteria import IGNITION_WINDOW_DEG
from ..sim.metrics import metrics
from ..sim.trajectory import simulate

VEHICLE_MASSES_T = (20.0, 25.0, 30.0, 35.0, 40.0)
RISER_LENGTHS_M = (10.0, 20.0, 30.0, 40.0, 50.0, 60.0)
LINE_CASES = ((1, 0.1), (2, 0.1), (4, 0.1), (8, 0.1), (16, 0.1), (8, 0.3), (8, 1.0))   # (segments, kg/m)
TENSION_INTERVAL_S = 0.002      # the riser study saves every 2 ms: the snatch lasts tens of them
FILLS = (0.2, 0.4, 0.6, 0.8, 0.95)
TANK_LAYOUTS = {1: (0.45, 0.0), 2: (0.25, 0.35), 3: (0.2, 0.25)}   # first tank's centre, spacing (of L)
TANK_TOTAL_M = 8.0
GAIN_SCALES = (0.5, 2.0, 5.0)
SHOWN = ("exit_time_s", "ignition_pitch_deg", "max_pitch_rate_dps", "min_ceiling_clearance_m",
         "ignition_altitude_m")


def _say(progress):
    return progress if progress is not None else (lambda _line: None)


def _values(traj):
    m = metrics(traj)
    out = {k: float(getattr(m, k)) for k in SHOWN}
    out["finite"] = bool(m.finite)
    out["ignition_found"] = bool(m.ignition_found)
    lo, hi = IGNITION_WINDOW_DEG
    out["in_window"] = bool(m.ignition_found) and lo <= out["ignition_pitch_deg"] <= hi
    out["peak_tension_kn"] = float(np.nanmax(np.asarray(traj.riser_tension_n))) / 1e3
    return out


def _carrier_values(traj):
    x = np.asarray(traj.carrier_state)
    pitch = np.degrees(x[:, 2])
    t_ign = float(metrics(traj).ignition_time_s)
    i = int(np.argmin(np.abs(np.asarray(traj.t_s) - t_ign)))
    return {"carrier_pitch_up_deg": float(pitch.max()), "carrier_pitch_down_deg": float(pitch.min()),
            "carrier_climb_at_ignition_m": float(x[i, 5]), "carrier_speed_change_mps": float(x[-1, 0])}


def with_vehicle_mass(scenario, mass_t):
    """The scenario with the vehicle's mass changed and the carrier's own mass kept. A lighter
    vehicle rides stiffer on the sill: where the default step is past the stability bound
    (`validation.stable_dt`), the step is halved until it is not (the flights are converged in
    the step, tests/test_convergence.py)."""
    own = scenario.carrier.mass_kg - scenario.vehicle.mass_kg
    sc = dataclasses.replace(scenario, vehicle=dataclasses.replace(scenario.vehicle, mass_kg=1e3 * mass_t),
                             carrier=dataclasses.replace(scenario.carrier, mass_kg=own + 1e3 * mass_t))
    dt = sc.sim.dt_s
    while dt > stable_dt(sc):
        dt *= 0.5
    return dataclasses.replace(sc, sim=dataclasses.replace(sc.sim, dt_s=dt))


def carrier_motion_study(out_dir="results", progress=print):
    """Run the carrier study; write future_carrier_motion.png, .csv and .md. Returns the rows."""
    say, start = _say(progress), time.perf_counter()
    base = default_scenario()
    motion = CarrierMotion()
    rows, traces = [], {}
    cases = [(m, None) for m in VEHICLE_MASSES_T] + [(base.vehicle.mass_kg / 1e3, g) for g in GAIN_SCALES]
    for mass_t, gain in cases:
        sc = with_vehicle_mass(base, mass_t)
        off = _values(simulate(sc))
        mo = motion if gain is None else dataclasses.replace(
            motion, autopilot_pitch_gain_ps2=gain * motion.autopilot_pitch_gain_ps2,
            autopilot_rate_gain_ps=gain * motion.autopilot_rate_gain_ps,
            autopilot_integral_gain_ps3=gain * motion.autopilot_integral_gain_ps3)
        traj = simulate(dataclasses.replace(sc, carrier_motion=mo))
        on = {**_values(traj), **_carrier_values(traj)}
        label = f"{mass_t:g} t" + ("" if gain is None else f", autopilot gains x{gain:g}")
        rows.append({"case": label, "vehicle_mass_t": mass_t, "autopilot_gain_scale": 1.0 if gain is None else gain,
                     **{f"fixed_{k}": v for k, v in off.items()}, **{f"moving_{k}": v for k, v in on.items()}})
        traces[label] = (np.asarray(traj.t_s), np.degrees(np.asarray(traj.carrier_state)[:, 2]),
                         np.asarray(traj.pitch_deg))
        say(f"[{time.perf_counter() - start:6.1f} s] carrier motion | {label}: carrier pitch "
            f"{on['carrier_pitch_down_deg']:+.1f}/{on['carrier_pitch_up_deg']:+.1f} deg, ignition pitch "
            f"{off['ignition_pitch_deg']:.1f} -> {on['ignition_pitch_deg']:.1f} deg")
    _write_csv(rows, os.path.join(out_dir, "future_carrier_motion.csv"))
    _plot_carrier(rows, traces, os.path.join(out_dir, "future_carrier_motion.png"))
    with open(os.path.join(out_dir, "future_carrier_motion.md"), "w") as f:
        f.write(carrier_table(rows))
    say(f"[{time.perf_counter() - start:6.1f} s] wrote {out_dir}/future_carrier_motion.(png|csv|md)")
    return rows


def chute_wake_study(out_dir="results", progress=print):
    """Run the parachute-in-the-wake study; write future_chute_wake.png, .csv and .md."""
    from ..wake.fit import shipped_wake
    say, start = _say(progress), time.perf_counter()
    base = default_scenario()
    rows = []
    for wake_name, wake in (("analytic", None), ("cfd", shipped_wake())):
        for length in RISER_LENGTHS_M:
            row = {"wake": wake_name, "riser_length_m": length}
            for in_wake in (False, True):
                sc = dataclasses.replace(base, aero=dataclasses.replace(base.aero, wake=wake),
                                         chute=dataclasses.replace(base.chute, riser_length_m=length,
                                                                   in_wake=in_wake))
                row.update({f"{'wake' if in_wake else 'free'}_{k}": v for k, v in _values(simulate(sc)).items()})
            rows.append(row)
            say(f"[{time.perf_counter() - start:6.1f} s] parachute in the wake | {wake_name} wake, riser "
                f"{length:g} m: ignition pitch {row['free_ignition_pitch_deg']:.2f} -> "
                f"{row['wake_ignition_pitch_deg']:.2f} deg, exit {row['free_exit_time_s']:.3f} -> "
                f"{row['wake_exit_time_s']:.3f} s")
    _write_csv(rows, os.path.join(out_dir, "future_chute_wake.csv"))
    _plot_chute(rows, os.path.join(out_dir, "future_chute_wake.png"))
    with open(os.path.join(out_dir, "future_chute_wake.md"), "w") as f:
        f.write(chute_table(rows))
    say(f"[{time.perf_counter() - start:6.1f} s] wrote {out_dir}/future_chute_wake.(png|csv|md)")
    return rows


def with_line(scenario, segments, density):
    """The scenario with the riser cut into `segments` of line density `density`, saved every
    2 ms, and the largest step of the form 2 ms / k that resolves the line."""
    sc = dataclasses.replace(scenario, chute=dataclasses.replace(scenario.chute, riser_segments=segments,
                                                                 riser_line_density_kgpm=density))
    k = max(1, int(np.ceil(TENSION_INTERVAL_S / min(stable_dt(sc), scenario.sim.dt_s))))
    return dataclasses.replace(sc, sim=dataclasses.replace(sc.sim, dt_s=TENSION_INTERVAL_S / k,
                                                           output_interval_s=TENSION_INTERVAL_S))


def riser_line_study(out_dir="results", progress=print):
    """Run the riser-with-mass study; write future_riser_line.png, .csv and .md."""
    say, start = _say(progress), time.perf_counter()
    base = default_scenario()
    rows, traces = [], {}
    for segments, density in LINE_CASES:
        sc = with_line(base, segments, density)
        traj = simulate(sc)
        values = _values(traj)
        tension = np.asarray(traj.riser_tension_n)
        t = np.asarray(traj.t_s)
        i = int(np.nanargmax(tension))
        label = "massless" if segments == 1 else f"{segments} segments, {density:g} kg/m"
        rows.append({"case": label, "segments": segments, "line_density_kgpm": density,
                     "line_mass_kg": density * sc.chute.riser_length_m if segments > 1 else 0.0,
                     "dt_s": sc.sim.dt_s, "peak_tension_time_s": float(t[i]),
                     "steady_tension_kn": float(np.interp(1.0, t, tension)) / 1e3,
                     **values})
        traces[label] = (t, tension)
        say(f"[{time.perf_counter() - start:6.1f} s] riser with mass | {label}: peak tension "
            f"{values['peak_tension_kn']:.2f} kN at {t[i]:.3f} s, ignition pitch {values['ignition_pitch_deg']:.3f} deg "
            f"(step {sc.sim.dt_s * 1e3:.3g} ms)")
    _write_csv(rows, os.path.join(out_dir, "future_riser_line.csv"))
    _plot_line(traces, os.path.join(out_dir, "future_riser_line.png"))
    with open(os.path.join(out_dir, "future_riser_line.md"), "w") as f:
        f.write(line_table(rows))
    say(f"[{time.perf_counter() - start:6.1f} s] wrote {out_dir}/future_riser_line.(png|csv|md)")
    return rows


def line_table(rows):
    ref = rows[0]
    lines = ["# The riser with mass (issue 30, item 3)", "",
             "`airlaunch study --only future`; `physics/riser_line.py`, docs/physics.md section 9a. The default "
             "scenario with its riser cut into N segments of the given line density; tension at the nozzle, "
             f"saved every {TENSION_INTERVAL_S * 1e3:g} ms. Each case runs at the largest step that resolves its "
             "line (the massless one at the same 2 ms, for a like comparison).", "",
             "| case | line mass (kg) | step (ms) | peak tension (kN) | at (s) | tension at 1 s (kN) | exit (s) "
             "| ignition pitch (deg) | change from massless (deg) | max pitch rate (deg/s) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['case']} | {r['line_mass_kg']:.1f} | {r['dt_s'] * 1e3:.3g} | {r['peak_tension_kn']:.2f} "
            f"| {r['peak_tension_time_s']:.3f} | {r['steady_tension_kn']:.2f} | {r['exit_time_s']:.4f} "
            f"| {r['ignition_pitch_deg']:.3f} | {r['ignition_pitch_deg'] - ref['ignition_pitch_deg']:+.3f} "
            f"| {r['max_pitch_rate_dps']:.2f} |")
    return "\n".join(lines) + "\n"


def _plot_line(traces, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.2))
    for label, (t, tension) in traces.items():
        for a, span in zip(ax, (12.0, 0.6)):
            keep = t <= span
            a.plot(t[keep], tension[keep] / 1e3, label=label, lw=1.0)
    ax[0].set(xlabel="t (s)", ylabel="riser tension at the nozzle (kN)", title="The whole flight")
    ax[1].set(xlabel="t (s)", ylabel="riser tension at the nozzle (kN)", title="Inflation: the snatch")
    for a in ax:
        a.grid(alpha=0.3)
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def with_tanks(scenario, tanks, fill):
    first, spacing = TANK_LAYOUTS[tanks]
    return dataclasses.replace(scenario, slosh=Slosh(tanks=tanks, tank_length_m=TANK_TOTAL_M / tanks,
                                                     fill_fraction=fill, first_tank_from_nozzle_fraction=first,
                                                     tank_spacing_fraction=spacing))


def ripple(traj, frozen, span_s=1.5):
    """The largest difference (deg/s) between the pitch rate and the frozen liquid's within
    span_s of ignition: what the slosh puts on the pitch rate there."""
    t, q = np.asarray(traj.t_s), np.asarray(traj.pitch_rate_dps)
    t_ign = float(metrics(traj).ignition_time_s)
    keep = np.abs(t - t_ign) <= span_s
    return float(np.max(np.abs(q[keep] - np.asarray(frozen.pitch_rate_dps)[keep])))


def slosh_study(out_dir="results", progress=print):
    """Run the slosh study; write future_slosh.png, .csv and .md."""
    from ..physics.slosh import frequency, slosh_mass, whole_cg_body
    from ..physics.rotation import quat_to_matrix
    import jax
    say, start = _say(progress), time.perf_counter()
    base = default_scenario()
    frozen_traj = simulate(base)
    frozen = _values(frozen_traj)
    rows, traces = [], {}
    for tanks in TANK_LAYOUTS:
        for fill in FILLS:
            sc = with_tanks(base, tanks, fill)
            traj = simulate(sc)
            values = {**_values(traj), "ripple_dps": ripple(traj, frozen_traj)}
            sl = sc.slosh
            cg = np.asarray(jax.vmap(lambda p, q, b: whole_cg_body(sl, sc.vehicle, p, quat_to_matrix(q), b))(
                traj.vehicle_position_m, traj.vehicle_quaternion, traj.slosh_state))
            rows.append({"tanks": tanks, "fill_fraction": fill, "slosh_mass_kg": float(slosh_mass(sl)) * tanks,
                         "frequency_1g_hz": float(frequency(sl)) / (2 * np.pi),
                         "cg_travel_axial_m": float(cg[:, 0].max() - cg[:, 0].min()),
                         "cg_travel_normal_m": float(np.hypot(cg[:, 1], cg[:, 2]).max()),
                         **values, "frozen_ignition_pitch_deg": frozen["ignition_pitch_deg"]})
            traces[(tanks, fill)] = (np.asarray(traj.t_s), np.asarray(traj.pitch_rate_dps), cg[:, 0])
            say(f"[{time.perf_counter() - start:6.1f} s] slosh | {tanks} tank(s), fill {fill:g}: ignition pitch "
                f"{frozen['ignition_pitch_deg']:.2f} -> {values['ignition_pitch_deg']:.2f} deg, ripple "
                f"{values['ripple_dps']:.3f} deg/s, CG travel {rows[-1]['cg_travel_axial_m'] * 100:.1f} cm")
    _write_csv(rows, os.path.join(out_dir, "future_slosh.csv"))
    _plot_slosh(rows, traces, (np.asarray(frozen_traj.t_s), np.asarray(frozen_traj.pitch_rate_dps)),
                os.path.join(out_dir, "future_slosh.png"))
    with open(os.path.join(out_dir, "future_slosh.md"), "w") as f:
        f.write(slosh_table(rows, frozen))
    say(f"[{time.perf_counter() - start:6.1f} s] wrote {out_dir}/future_slosh.(png|csv|md)")
    return rows


def slosh_table(rows, frozen):
    lines = ["# Propellant slosh (issue 30, item 4)", "",
             "`airlaunch study --only future`; `physics/slosh.py`, docs/physics.md section 3a. Liquid oxygen in "
             f"{TANK_TOTAL_M:g} m of 2 m tanks on the axis (one, two or three tanks of the same total), filled to "
             "the given depth; one equivalent pendulum a tank. Frozen: the liquid locked in the rigid vehicle "
             f"(the default): ignition pitch {frozen['ignition_pitch_deg']:.3f} deg. Ripple: the largest "
             "difference of the pitch rate from the frozen liquid's within 1.5 s of ignition. CG travel: the whole "
             "vehicle's CG along the axis (range over the flight) and off it (largest).", "",
             "| tanks | fill | slosh mass (kg) | mode in 1 g (Hz) | ignition pitch (deg) | change from frozen (deg) "
             "| pitch-rate ripple at ignition (deg/s) | CG travel along / off the axis (cm) | exit (s) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['tanks']} | {r['fill_fraction']:g} | {r['slosh_mass_kg']:.0f} | {r['frequency_1g_hz']:.2f} "
            f"| {r['ignition_pitch_deg']:.3f} | {r['ignition_pitch_deg'] - frozen['ignition_pitch_deg']:+.3f} "
            f"| {r['ripple_dps']:.3f} | {100 * r['cg_travel_axial_m']:.1f} / {100 * r['cg_travel_normal_m']:.1f} "
            f"| {r['exit_time_s']:.3f} |")
    return "\n".join(lines) + "\n"


def _plot_slosh(rows, traces, frozen, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2))
    ax[0].plot(*frozen, "k--", lw=1.0, label="frozen liquid")
    for fill in (0.2, 0.6, 0.95):
        t, q, _ = traces[(2, fill)]
        ax[0].plot(t, q, lw=1.0, label=f"2 tanks, fill {fill:g}")
        ax[2].plot(t, 100 * (traces[(2, fill)][2] - traces[(2, fill)][2][0]), lw=1.0, label=f"2 tanks, fill {fill:g}")
    ax[0].set(xlabel="t (s)", ylabel="pitch rate (deg/s)", title="Pitch rate")
    for tanks, marker in ((1, "o"), (2, "s"), (3, "^")):
        rs = [r for r in rows if r["tanks"] == tanks]
        ax[1].plot([r["fill_fraction"] for r in rs], [r["ignition_pitch_deg"] - r["frozen_ignition_pitch_deg"] for r in rs],
                   marker + "-", label=f"{tanks} tank(s)")
    ax[1].set(xlabel="fill (depth / tank length)", ylabel="ignition pitch change (deg)", title="Against the frozen liquid")
    ax[2].set(xlabel="t (s)", ylabel="CG travel along the axis (cm)", title="The whole vehicle's CG")
    _finish(fig, ax, path)


def _finish(fig, ax, path):
    """Grid and legend on every panel, then the figure to `path`."""
    import matplotlib.pyplot as plt
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _write_csv(rows, path):
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})


def carrier_table(rows):
    lo, hi = IGNITION_WINDOW_DEG
    lines = ["# The carrier's response to the load (issue 29, item 1)", "",
             "`airlaunch study --only future`; `physics/carrier_motion.py`, docs/physics.md section 1a. "
             "Fixed: the paper's carrier (constant speed and pitch). Moving: the carrier's longitudinal "
             "response with its pitch-hold autopilot, coupled both ways through the floor. The carrier's "
             f"own mass stays 167.3 t. Window: ignition pitch {lo:g}-{hi:g} deg.", "",
             "| case | carrier pitch, least / greatest (deg) | carrier climb at ignition (m) | exit (s), fixed / moving "
             "| ignition pitch (deg), fixed / moving | max pitch rate (deg/s), fixed / moving "
             "| min ceiling clearance (m), fixed / moving | in window, fixed / moving |",
             "|---|---|---|---|---|---|---|---|"]
    yn = lambda b: "yes" if b else "no"
    for r in rows:
        lines.append(
            f"| {r['case']} | {r['moving_carrier_pitch_down_deg']:+.2f} / {r['moving_carrier_pitch_up_deg']:+.2f} "
            f"| {r['moving_carrier_climb_at_ignition_m']:.1f} "
            f"| {r['fixed_exit_time_s']:.2f} / {r['moving_exit_time_s']:.2f} "
            f"| {r['fixed_ignition_pitch_deg']:.1f} / {r['moving_ignition_pitch_deg']:.1f} "
            f"| {r['fixed_max_pitch_rate_dps']:.1f} / {r['moving_max_pitch_rate_dps']:.1f} "
            f"| {r['fixed_min_ceiling_clearance_m']:.3f} / {r['moving_min_ceiling_clearance_m']:.3f} "
            f"| {yn(r['fixed_in_window'])} / {yn(r['moving_in_window'])} |")
    return "\n".join(lines) + "\n"


def chute_table(rows):
    lines = ["# The parachute in the carrier's wake (issue 29, item 2)", "",
             "`airlaunch study --only future`; `chute.in_wake`, docs/physics.md section 8 (the canopy in the carrier's wake). "
             "Free: the canopy in "
             "the free stream (the paper's assumption). Wake: its drag in the local flow of the scenario's wake, "
             "analytic or the shipped CFD fit (which also acts on the vehicle in both columns).", "",
             "| wake | riser (m) | exit (s), free / wake | ignition pitch (deg), free / wake "
             "| max pitch rate (deg/s), free / wake | peak riser tension (kN), free / wake |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['wake']} | {r['riser_length_m']:g} | {r['free_exit_time_s']:.3f} / {r['wake_exit_time_s']:.3f} "
            f"| {r['free_ignition_pitch_deg']:.2f} / {r['wake_ignition_pitch_deg']:.2f} "
            f"| {r['free_max_pitch_rate_dps']:.2f} / {r['wake_max_pitch_rate_dps']:.2f} "
            f"| {r['free_peak_tension_kn']:.1f} / {r['wake_peak_tension_kn']:.1f} |")
    return "\n".join(lines) + "\n"


def _plot_carrier(rows, traces, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2))
    for label, (t, carrier_pitch, pitch) in traces.items():
        style = "--" if "autopilot" in label else "-"
        ax[0].plot(t, carrier_pitch, style, label=label)
        ax[1].plot(t, pitch, style, label=label)
    ax[0].set(xlabel="t (s)", ylabel="carrier pitch change (deg)", title="Carrier pitch, moving carrier")
    ax[1].set(xlabel="t (s)", ylabel="vehicle pitch (deg)", title="Vehicle pitch, moving carrier")
    lo, hi = IGNITION_WINDOW_DEG
    ax[1].axhspan(lo, hi, color="green", alpha=0.1, label="ignition window")
    masses = [r for r in rows if r["autopilot_gain_scale"] == 1.0]
    m = [r["vehicle_mass_t"] for r in masses]
    ax[2].plot(m, [r["fixed_ignition_pitch_deg"] for r in masses], "o-", label="fixed carrier")
    ax[2].plot(m, [r["moving_ignition_pitch_deg"] for r in masses], "s-", label="moving carrier")
    ax[2].axhspan(lo, hi, color="green", alpha=0.1)
    ax[2].set(xlabel="vehicle mass (t)", ylabel="ignition pitch (deg)", title="Ignition pitch against mass")
    _finish(fig, ax, path)


def _plot_chute(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2))
    for k, (name, unit) in enumerate((("exit_time_s", "exit time (s)"), ("ignition_pitch_deg", "ignition pitch (deg)"),
                                      ("max_pitch_rate_dps", "max pitch rate (deg/s)"))):
        for wake, marker in (("analytic", "o"), ("cfd", "s")):
            rs = [r for r in rows if r["wake"] == wake]
            x = [r["riser_length_m"] for r in rs]
            ax[k].plot(x, [r[f"free_{name}"] for r in rs], marker + "--", label=f"{wake} wake, canopy in free stream")
            ax[k].plot(x, [r[f"wake_{name}"] for r in rs], marker + "-", label=f"{wake} wake, canopy in the wake")
        ax[k].set(xlabel="riser length (m)", ylabel=unit)
        ax[k].grid(alpha=0.3)
    ax[0].legend(fontsize=7)
    fig.suptitle("The parachute in the carrier's wake")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_future_studies(out_dir="results", progress=print):
    os.makedirs(out_dir, exist_ok=True)
    return (carrier_motion_study(out_dir, progress), chute_wake_study(out_dir, progress),
            riser_line_study(out_dir, progress), slosh_study(out_dir, progress))
