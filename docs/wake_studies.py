"""The source paper's three studies with the analytic and the fitted CFD wake, side by side.

Writes results/wake_studies.md (every metric of every case, both wakes) and
results/wake_flow.png (side slices of the speed ratio |u| / V on the centre plane at the
baseline's 5 deg, analytic beside CFD, with the baseline's CG path over each).

    python docs/wake_studies.py [--out results]
"""
import argparse
import dataclasses
import os

import numpy as np

import airlaunch_jax as aj
from airlaunch_jax.sim.metrics import NAMES, unit_of
from airlaunch_jax.studies.paper import STUDIES
from airlaunch_jax.wake.fit import shipped_wake





def with_wake(scenario, wake):
    if scenario.aero is None:
        return scenario
    return dataclasses.replace(scenario, aero=dataclasses.replace(scenario.aero, wake=wake))


def run_cases(wake):
    """{(study, case): (metrics dict, trajectory)} for every study case with this wake."""
    out = {}
    for study_id, _, cases in STUDIES:
        for label, scenario in cases:
            traj = aj.simulate(with_wake(scenario, wake))
            m = aj.metrics(traj)
            out[(study_id, label)] = ({k: float(getattr(m, k)) for k in NAMES}
                                      | {"ignition_found": bool(m.ignition_found)}, traj)
            print(f"{'analytic' if wake is None else 'CFD'} wake, study {study_id} {label}: ignition pitch "
                  f"{out[(study_id, label)][0]['ignition_pitch_deg']:.1f} deg", flush=True)
    return out


def table(analytic, cfd):
    lines = ["| study | case | metric | unit | analytic wake | CFD wake | CFD - analytic |",
             "|---|---|---|---|---:|---:|---:|"]
    for (study, case), (ma, _) in analytic.items():
        mc = cfd[(study, case)][0]
        for name in NAMES:
            a, c = ma[name], mc[name]
            lines.append(f"| {study} | {case} | {name} | {unit_of(name)} | {a:.4g} | {c:.4g} | {c - a:+.3g} |")
    return "\n".join(lines) + "\n"


def flow_figure(base, fitted, traj_a, traj_c, path):
    from matplotlib.figure import Figure
    views = (((-60.0, 27.0), (-40.0, 8.0), "slice of the dataset's box"), ((-15.0, 27.0), (-6.0, 8.0), "hold and sill"))
    fig = Figure(figsize=(13.0, 8.5), layout="constrained")
    axes = fig.subplots(2, 2)
    cases = (("analytic wake (estimates)", base, traj_a),
             ("CFD wake (spline fitted to the OpenFOAM solutions)", with_wake(base, fitted), traj_c))
    for col, (title, s, traj) in enumerate(cases):
        for row, ((x0, x1), (z0, z1), what) in enumerate(views):
            ax = axes[row, col]
            X, Z = np.meshgrid(np.linspace(x0, x1, 300), np.linspace(z0, z1, 160))
            pts = np.column_stack([X.ravel(), np.zeros(X.size), Z.ravel()])
            u = np.asarray(aj.wake_velocity(s, pts)) / float(s.carrier.speed_mps)
            im = ax.pcolormesh(X, Z, np.linalg.norm(u, axis=-1).reshape(X.shape), vmin=0.0, vmax=1.2,
                               cmap="viridis", shading="auto")
            p = np.asarray(traj.vehicle_position_m)
            ax.plot(p[:, 0], p[:, 2], color="white", lw=1.5, label="vehicle CG, baseline (0-12 s)")
            ax.plot([0, 26.8], [0, 0], color="0.85", lw=2)
            ax.plot([0, 26.8], [4.11, 4.11], color="0.85", lw=2)
            ax.set_xlim(x0, x1)
            ax.set_ylim(z0, z1)
            ax.set_aspect("equal")
            ax.set_title(f"{title}: {what}", fontsize=9)
            ax.set_xlabel("x (m, forward from the sill)")
            ax.set_ylabel("z (m, up from the floor)")
            if row == 0:
                ax.legend(loc="lower right", fontsize=8)
    fig.suptitle("|u| / V on the centre plane (y = 0), carrier pitch 5 deg; floor and ceiling of the hold in grey")
    fig.colorbar(im, ax=axes, label="|u| / V", shrink=0.8)
    fig.savefig(path, dpi=100)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="results")
    args = p.parse_args(argv)
    fitted = shipped_wake()
    analytic, cfd = run_cases(None), run_cases(fitted)
    os.makedirs(args.out, exist_ok=True)
    head = ("The source paper's studies with both wakes (`python docs/wake_studies.py`). The CFD wake "
            "is the spline fitted to the OpenFOAM solutions of `airlaunch_jax/data/wake_cfd.npz`; "
            "both add the analytic vortex-pair downwash.\n\n")
    with open(os.path.join(args.out, "wake_studies.md"), "w") as f:
        f.write(head + table(analytic, cfd))
    base = aj.default_scenario()
    flow_figure(base, fitted, analytic[("3.1", STUDIES[0][2][1][0])][1], cfd[("3.1", STUDIES[0][2][1][0])][1],
                os.path.join(args.out, "wake_flow.png"))
    print(f"wrote {args.out}/wake_studies.md and {args.out}/wake_flow.png")


if __name__ == "__main__":
    main()
