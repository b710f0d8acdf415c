"""Figures and tables of the CFD wake dataset, and its mesh-convergence check.

Reads the production dataset (default: the committed one) and datasets of the same grid
computed on the coarse, fine and finest meshes (`airlaunch wake-cfd --coarse --angles 5`,
`--fine --angles 5`, `--finest --angles 5`, each with `--iterations 600`), and on the fine mesh
after 900 iterations (the iteration error), and writes into results/cfd/: wake_slice_5deg.png,
wake_overview.png, wake_runs.md and mesh_convergence.md (RMS difference of the sampled
velocity from the production mesh's, in % of V, over the points both meshes have in the
fluid).

    python -m benchmarks.wake_cfd_report --coarse /tmp/wake_coarse/wake_cfd.npz \
        --fine /tmp/wake_fine/wake_cfd.npz --finest /tmp/wake_finest/wake_cfd.npz \
        --iteration-check /tmp/wake_fine/wake_cfd.npz /tmp/wake_fine900/wake_cfd.npz --out results/cfd
"""
import argparse
import os

import numpy as np

from airlaunch_jax.wake.cfd.dataset import load_wake_dataset
from airlaunch_jax.wake.cfd.plots import plot_overview, plot_side_slice

REGIONS = {
    "all grid points (x -60..27, y 0..8, z -40..8 m)": lambda X, Y, Z: np.ones_like(X, bool),
    "inside the hold (x 0..27, y < 2.75, z 0..4.1 m)": lambda X, Y, Z: (X > 0) & (Y < 2.75) & (Z > 0) & (Z < 4.11),
    "near wake (x -20..0, y < 4, z -10..6 m)": lambda X, Y, Z: (X > -20) & (X < 0) & (Y < 4) & (Z > -10) & (Z < 6),
    "vehicle's fall (x -40..27, y < 4, z -20..4.1 m)": lambda X, Y, Z: (X > -40) & (Y < 4) & (Z > -20) & (Z < 4.11),
}


def rms_difference(a, b, pitch_deg, region):
    """RMS of |U_a - U_b| / V (%) and of the turbulence-intensity difference (% points)."""
    i = int(np.argmin(np.abs(a.pitch_deg - pitch_deg)))
    j = int(np.argmin(np.abs(b.pitch_deg - pitch_deg)))
    X, Y, Z = np.meshgrid(a.x_m, a.y_m, a.z_m, indexing="ij")
    sel = region(X, Y, Z) & ~a.solid_mask & ~b.solid_mask
    du = [getattr(a, f)[i][sel] - getattr(b, f)[j][sel] for f in ("u_over_v", "v_over_v", "w_over_v")]
    d2 = du[0] ** 2 + du[1] ** 2 + du[2] ** 2
    dti = a.turbulence_intensity[i][sel] - b.turbulence_intensity[j][sel]
    return (100 * np.sqrt(np.mean(d2)), 100 * np.sqrt(d2.max()), 100 * np.sqrt(np.mean(dti**2)),
            int(sel.sum()))


_FACTOR = {"coarse": "1.5x larger", "fine": "1.5x smaller", "finest": "2.25x smaller"}


def _pair_table(title, pairs):
    """Markdown lines: RMS abs(dU)/V (%) of each (label, a, b) pair in every region."""
    lines = ["", title, "", "| pair | " + " | ".join(REGIONS) + " |", "|---|" + "---|" * len(REGIONS)]
    for label, a, b in pairs:
        lines.append(f"| {label} | " + " | ".join(f"{rms_difference(a, b, 5.0, r)[0]:.2f}" for r in REGIONS.values())
                     + " |")
    return lines


def _iterations(ds, pitch_deg):
    return next(r["iterations"] for r in ds.metadata["runs"] if abs(r["pitch_deg"] - pitch_deg) < 1e-6)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dataset", default=None, help="production dataset (default: the committed one)")
    p.add_argument("--coarse", default=None, help="coarse-mesh dataset of the 5 deg case")
    p.add_argument("--fine", default=None, help="fine-mesh dataset of the 5 deg case")
    p.add_argument("--finest", default=None, help="finest-mesh dataset of the 5 deg case (2.25x finer)")
    p.add_argument("--iteration-check", nargs=2, default=None, metavar=("SHORTER", "LONGER"),
                   help="two datasets of the 5 deg case on one mesh after different iteration counts")
    p.add_argument("--out", default="results/cfd")
    args = p.parse_args(argv)
    ds = load_wake_dataset(args.dataset)
    os.makedirs(args.out, exist_ok=True)
    plot_side_slice(ds, 5.0, os.path.join(args.out, "wake_slice_5deg.png"))
    plot_overview(ds, os.path.join(args.out, "wake_overview.png"))
    meta = ds.metadata
    lines = ["# CFD wake runs", "",
             f"{meta['solver']}; {meta['openfoam_version']}; mesh `{meta['mesh']['name']}`: "
             f"{meta['mesh']['cells']} cells ({meta['mesh']['mesher']}, {meta['mesh']['mesh_s']:.0f} s). "
             f"Free stream {meta['free_stream']['speed_mps']:g} m/s, Mach {meta['free_stream']['mach']:.2f}, "
             f"nu {meta['free_stream']['nu_m2ps']:.3e} m^2/s. Wall times on a shared 2-core machine.", "",
             "| pitch (deg) | iterations | solve wall time (s) | final initial residuals (Ux, Uz, p, k, omega) |",
             "|---|---|---|---|"]
    for r in meta["runs"]:
        res = r["final_residuals"]
        lines.append(f"| {r['pitch_deg']:g} | {r['iterations']} | {r['solve_s']:.0f} | "
                     + ", ".join(f"{res[k]:.1e}" for k in ("Ux", "Uz", "p", "k", "omega") if k in res) + " |")
    with open(os.path.join(args.out, "wake_runs.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    others = [(name, load_wake_dataset(path)) for name, path in
              (("coarse", args.coarse), ("fine", args.fine), ("finest", args.finest)) if path]
    if others:
        out = ["# Mesh convergence of the CFD wake (carrier pitch 5 deg)", "",
               f"Production mesh: {meta['mesh']['cells']} cells (background {meta['mesh']['background_cell_m']:g} m, "
               f"{_iterations(ds, 5.0)} iterations). "
               + " ".join(f"{name.capitalize()} mesh: {o.metadata['mesh']['cells']} cells (background "
                          f"{o.metadata['mesh']['background_cell_m']:.3g} m, {_iterations(o, 5.0)} iterations), every "
                          f"cell {_FACTOR[name]} per direction, same nesting."
                          for name, o in others),
               "Same sampling grid; points solid in either mesh are left out. dU is the vector "
               "difference of the sampled velocity from the production mesh's.", "",
               "| mesh | region | points | RMS abs(dU)/V (%) | max abs(dU)/V (%) | RMS d(turbulence intensity) (% points) |",
               "|---|---|---|---|---|---|"]
        for name, o in others:
            for region_name, region in REGIONS.items():
                rms, mx, rti, n = rms_difference(ds, o, 5.0, region)
                out.append(f"| {name} | {region_name} | {n} | {rms:.2f} | {mx:.1f} | {rti:.2f} |")
                print(f"{name}, {region_name}: RMS {rms:.2f} % of V (max {mx:.1f} %), "
                      f"turbulence intensity RMS {rti:.2f} points")
        # each mesh against the next finer one: does the difference shrink with refinement?
        by_name = dict(others, production=ds)
        ladder = [(n, by_name[n]) for n in ("coarse", "production", "fine", "finest") if n in by_name]
        if len(ladder) > 2:
            out += _pair_table("Each mesh against the next finer one (RMS abs(dU)/V, %):",
                               [(f"{na} - {nb}", a, b) for (na, a), (nb, b) in zip(ladder, ladder[1:])])
        if args.iteration_check:
            a, b = (load_wake_dataset(q) for q in args.iteration_check)
            ia, ib = _iterations(a, 5.0), _iterations(b, 5.0)
            out += _pair_table(f"Iteration error: the {a.metadata['mesh']['name']} mesh ({a.metadata['mesh']['cells']} "
                               f"cells) after {ia} and after {ib} iterations (RMS abs(dU)/V, %):",
                               [(f"{ia} - {ib} iterations", a, b)])
        with open(os.path.join(args.out, "mesh_convergence.md"), "w") as f:
            f.write("\n".join(out) + "\n")
    print(f"wrote figures and tables in {args.out}/")


if __name__ == "__main__":
    main()
