"""Validation of the CFD set-up: the 2-D backward-facing step of Driver and Seegmiller (1985).

Flow over a step of height H = 12.7 mm into a channel of expansion ratio 1.125 (8H
upstream, 9H downstream), reference speed 44.2 m/s, Re_H = 36,000 (nu = 1.559e-5 m^2/s);
the measured mean reattachment is x/H = 6.26 +- 0.10 (Driver and Seegmiller, AIAA J.
23(2), 1985, as tabulated by the NASA Langley Turbulence Modeling Resource). The
boundary layer that reaches the step is grown on a flat wall starting 110 H upstream (the
Turbulence Modeling Resource's layout: a slip entry section from -130 H to -110 H, walls
from there on, the exit at 50 H), so no inflow profile is imposed.

The script writes the case (its own mesh blocks, gradings and dictionaries), runs
blockMesh and simpleFoam with k-omega SST (Menter 1994), reads the wall shear stress on
the floor behind the step, finds the reattachment as the last sign change of tau_x from
negative to positive, and writes a figure and a Markdown table.

    python -m benchmarks.bfs_validation --case /tmp/bfs --out results/cfd [--np 2]
"""
import argparse
import os
import re

import numpy as np

from airlaunch_jax.wake.cfd import foam
from airlaunch_jax.wake.cfd.foam import Named, Raw, Vector
from airlaunch_jax.wake.cfd.grading import grading_text, section
from airlaunch_jax.wake.cfd.openfoam import (last_time, openfoam_version, require_openfoam,
                                             residual_history, run_tool)

H_M = 0.0127             # step height (Driver and Seegmiller 1985)
U_REF_MPS = 44.2         # reference speed (Driver and Seegmiller 1985)
RE_H = 36000.0           # Reynolds number on H (NASA LaRC Turbulence Modeling Resource)
NU_M2PS = U_REF_MPS * H_M / RE_H
X_REATTACH_MEASURED = 6.26
X_REATTACH_UNCERTAINTY = 0.10
DELTA_AT_M4H_M = 0.019   # boundary-layer thickness 4 H upstream of the step (Driver and Seegmiller 1985)

# Mesh, in units of H: x lines -130, -110, 0, 50; y lines 0 (floor behind the step), 1 (step
# top), 9 (upper wall). Wall-normal first cells ~1e-3 H give y+ ~ 1; 0.02 H streamwise cells where
# the walls begin, so the new boundary layer's first momentum loss is not smeared over a long cell.
FIRST_CELL_H = 1.0e-3


def _gradings(scale):
    """Multi-grading of every block edge; cells concentrate at the walls, at the wall's
    leading edge (x = -110 H, where the boundary layer starts) and at the step."""
    n = lambda k: max(2, int(round(k * scale)))
    y_up = grading_text([section(0.5, n(40), 8.0, first=FIRST_CELL_H),
                         section(0.5, n(40), 8.0, last=FIRST_CELL_H)])
    y_low = grading_text([section(0.5, n(25), 1.0, first=FIRST_CELL_H),
                          section(0.5, n(25), 1.0, last=FIRST_CELL_H)])
    x_start = grading_text([section(1.0, n(12), 20.0, last=0.02)])
    lead = section(10.0 / 110, n(30), 110.0, first=0.02)
    lead_last = 0.02 * lead[2]
    x_up = grading_text([lead, section(90.0 / 110, n(70), 110.0, first=lead_last),
                         section(10.0 / 110, n(60), 110.0, last=0.005)])
    x_down = grading_text([section(1.0 / 50, n(30), 50.0, first=0.005),
                           section(11.0 / 50, n(90), 50.0),
                           section(38.0 / 50, n(30), 50.0, first=0.12)])
    cells = dict(y_up=n(40) * 2, y_low=n(25) * 2, x_start=n(12), x_up=n(30) + n(70) + n(60),
                 x_down=n(30) + n(90) + n(30))
    return cells, dict(y_up=y_up, y_low=y_low, x_start=x_start, x_up=x_up, x_down=x_down)


def block_mesh_dict(scale=1.0):
    c, g = _gradings(scale)
    xs = {"a": -130.0, "b": -110.0, "c": 0.0, "d": 50.0}
    pts = [("a", 1), ("b", 1), ("c", 1), ("d", 1), ("a", 9), ("b", 9), ("c", 9), ("d", 9),
           ("c", 0), ("d", 0)]
    verts = [Vector((xs[k], y, z)) for z in (0.0, 0.1) for k, y in pts]
    idx = {(k, y, z): i for i, (z, (k, y)) in enumerate((z, p) for z in (0, 1) for p in pts)}

    def hexa(x0, x1, y0, y1):
        v = [idx[(x0, y0, 0)], idx[(x1, y0, 0)], idx[(x1, y1, 0)], idx[(x0, y1, 0)],
             idx[(x0, y0, 1)], idx[(x1, y0, 1)], idx[(x1, y1, 1)], idx[(x0, y1, 1)]]
        return "(" + " ".join(map(str, v)) + ")"

    def quad(a, b, c_, d):
        return "(" + " ".join(str(idx[p]) for p in (a, b, c_, d)) + ")"

    blocks = [
        Raw(f"hex {hexa('a', 'b', 1, 9)} ({c['x_start']} {c['y_up']} 1) simpleGrading ({g['x_start']} {g['y_up']} 1)"),
        Raw(f"hex {hexa('b', 'c', 1, 9)} ({c['x_up']} {c['y_up']} 1) simpleGrading ({g['x_up']} {g['y_up']} 1)"),
        Raw(f"hex {hexa('c', 'd', 0, 1)} ({c['x_down']} {c['y_low']} 1) simpleGrading ({g['x_down']} {g['y_low']} 1)"),
        Raw(f"hex {hexa('c', 'd', 1, 9)} ({c['x_down']} {c['y_up']} 1) simpleGrading ({g['x_down']} {g['y_up']} 1)"),
    ]

    def patch(kind, faces):
        return {"type": kind, "faces": [Raw(f) for f in faces]}

    boundary = [Named(item) for item in {
        "inlet": patch("patch", [quad(("a", 1, 0), ("a", 9, 0), ("a", 9, 1), ("a", 1, 1))]),
        "outlet": patch("patch", [quad(("d", 0, 0), ("d", 1, 0), ("d", 1, 1), ("d", 0, 1)),
                                  quad(("d", 1, 0), ("d", 9, 0), ("d", 9, 1), ("d", 1, 1))]),
        "entrySlip": patch("symmetry", [quad(("a", 1, 0), ("b", 1, 0), ("b", 1, 1), ("a", 1, 1)),
                                             quad(("a", 9, 0), ("b", 9, 0), ("b", 9, 1), ("a", 9, 1))]),
        "upperWall": patch("wall", [quad(("b", 9, 0), ("c", 9, 0), ("c", 9, 1), ("b", 9, 1)),
                                    quad(("c", 9, 0), ("d", 9, 0), ("d", 9, 1), ("c", 9, 1))]),
        "stepWall": patch("wall", [quad(("b", 1, 0), ("c", 1, 0), ("c", 1, 1), ("b", 1, 1)),
                                   quad(("c", 0, 0), ("c", 1, 0), ("c", 1, 1), ("c", 0, 1))]),
        "floor": patch("wall", [quad(("c", 0, 0), ("d", 0, 0), ("d", 0, 1), ("c", 0, 1))]),
        "frontAndBack": patch("empty", [
            quad(("a", 1, 0), ("a", 9, 0), ("b", 9, 0), ("b", 1, 0)),
            quad(("b", 1, 0), ("b", 9, 0), ("c", 9, 0), ("c", 1, 0)),
            quad(("c", 0, 0), ("c", 1, 0), ("d", 1, 0), ("d", 0, 0)),
            quad(("c", 1, 0), ("c", 9, 0), ("d", 9, 0), ("d", 1, 0)),
            quad(("a", 1, 1), ("b", 1, 1), ("b", 9, 1), ("a", 9, 1)),
            quad(("b", 1, 1), ("c", 1, 1), ("c", 9, 1), ("b", 9, 1)),
            quad(("c", 0, 1), ("d", 0, 1), ("d", 1, 1), ("c", 1, 1)),
            quad(("c", 1, 1), ("d", 1, 1), ("d", 9, 1), ("c", 9, 1))]),
    }.items()]
    d = {"scale": H_M, "vertices": verts, "blocks": blocks, "edges": [], "boundary": boundary,
         "mergePatchPairs": []}
    return d, c


# Free-stream turbulence at the entry [est]: 0.1 % intensity, eddy viscosity 0.1 nu.
K_IN = 1.5 * (1e-3 * U_REF_MPS) ** 2
OMEGA_IN = K_IN / (0.1 * NU_M2PS)


def _field(name, cls, dims, internal, patches):
    return foam.dictionary_text({"dimensions": Raw(dims), "internalField": Raw(internal),
                                 "boundaryField": patches}, cls=cls, obj=name)


def field_files():
    walls = "(upperWall|stepWall|floor)"
    common = {"entrySlip": {"type": "symmetry"}, "frontAndBack": {"type": "empty"}}
    u_in = f"uniform ({U_REF_MPS} 0 0)"
    return {
        "U": _field("U", "volVectorField", "[0 1 -1 0 0 0 0]", "uniform (0 0 0)", {
            "inlet": {"type": "fixedValue", "value": Raw(u_in)},
            "outlet": {"type": "inletOutlet", "inletValue": Raw("uniform (0 0 0)"), "value": Raw(u_in)},
            f'"{walls}"': {"type": "noSlip"}, **common}),
        "p": _field("p", "volScalarField", "[0 2 -2 0 0 0 0]", "uniform 0", {
            "inlet": {"type": "zeroGradient"},
            "outlet": {"type": "fixedValue", "value": Raw("uniform 0")},
            f'"{walls}"': {"type": "zeroGradient"}, **common}),
        "k": _field("k", "volScalarField", "[0 2 -2 0 0 0 0]", f"uniform {K_IN:.6g}", {
            "inlet": {"type": "fixedValue", "value": Raw(f"uniform {K_IN:.6g}")},
            "outlet": {"type": "inletOutlet", "inletValue": Raw(f"uniform {K_IN:.6g}"),
                       "value": Raw(f"uniform {K_IN:.6g}")},
            f'"{walls}"': {"type": "fixedValue", "value": Raw("uniform 1e-12")}, **common}),
        "omega": _field("omega", "volScalarField", "[0 0 -1 0 0 0 0]", f"uniform {OMEGA_IN:.6g}", {
            "inlet": {"type": "fixedValue", "value": Raw(f"uniform {OMEGA_IN:.6g}")},
            "outlet": {"type": "inletOutlet", "inletValue": Raw(f"uniform {OMEGA_IN:.6g}"),
                       "value": Raw(f"uniform {OMEGA_IN:.6g}")},
            f'"{walls}"': {"type": "omegaWallFunction", "value": Raw(f"uniform {OMEGA_IN:.6g}")}, **common}),
        "nut": _field("nut", "volScalarField", "[0 2 -1 0 0 0 0]", "uniform 0", {
            "inlet": {"type": "calculated", "value": Raw("uniform 0")},
            "outlet": {"type": "calculated", "value": Raw("uniform 0")},
            f'"{walls}"': {"type": "nutLowReWallFunction", "value": Raw("uniform 0")}, **common}),
    }


def system_files(n_iter, n_procs):
    control = {
        "application": "simpleFoam", "startFrom": "latestTime", "startTime": 0, "stopAt": "endTime",
        "endTime": n_iter, "deltaT": 1, "writeControl": "timeStep", "writeInterval": 250,
        "purgeWrite": 1, "writeFormat": "ascii", "writePrecision": 8, "writeCompression": "off",
        "timeFormat": "general", "timePrecision": 6, "runTimeModifiable": "true",
        "functions": {
            "wallShear": {"type": "wallShearStress", "libs": Raw('("libfieldFunctionObjects.so")'),
                          "patches": Raw("(floor)"), "writeControl": "writeTime"},
            "yPlus": {"type": "yPlus", "libs": Raw('("libfieldFunctionObjects.so")'),
                      "writeControl": "writeTime"},
            "centres": {"type": "writeCellCentres", "libs": Raw('("libfieldFunctionObjects.so")'),
                        "writeControl": "writeTime"},
        },
    }
    schemes = {
        "ddtSchemes": {"default": "steadyState"},
        "gradSchemes": {"default": Raw("Gauss linear")},
        "divSchemes": {"default": "none",
                       "div(phi,U)": Raw("bounded Gauss linearUpwind grad(U)"),
                       "div(phi,k)": Raw("bounded Gauss limitedLinear 1"),
                       "div(phi,omega)": Raw("bounded Gauss limitedLinear 1"),
                       "div((nuEff*dev2(T(grad(U)))))": Raw("Gauss linear")},
        "laplacianSchemes": {"default": Raw("Gauss linear corrected")},
        "interpolationSchemes": {"default": "linear"},
        "snGradSchemes": {"default": "corrected"},
        "wallDist": {"method": "meshWave"},
    }
    solution = {
        "solvers": {
            "p": {"solver": "GAMG", "smoother": "GaussSeidel", "tolerance": 1e-9, "relTol": 0.1},
            '"(U|k|omega)"': {"solver": "smoothSolver", "smoother": "symGaussSeidel",
                              "tolerance": 1e-10, "relTol": 0.1},
        },
        "SIMPLE": {"nNonOrthogonalCorrectors": 0, "consistent": "yes",
                   "residualControl": {"p": 1e-6, "U": 1e-7, '"(k|omega)"': 1e-7}},
        "relaxationFactors": {"equations": {"U": 0.8, '".*"': 0.6}},
    }
    decompose = {"numberOfSubdomains": n_procs, "method": "simple",
                 "coeffs": {"n": Vector((n_procs, 1, 1))}}
    return {"controlDict": control, "fvSchemes": schemes, "fvSolution": solution,
            "decomposeParDict": decompose}


def write_case(case, n_iter=3000, n_procs=2, mesh_scale=1.0):
    for sub in ("system", "constant", "0"):
        os.makedirs(os.path.join(case, sub), exist_ok=True)
    bmd, cells = block_mesh_dict(mesh_scale)
    files = {"system/blockMeshDict": foam.dictionary_text(bmd, obj="blockMeshDict")}
    for name, d in system_files(n_iter, n_procs).items():
        files[f"system/{name}"] = foam.dictionary_text(d, obj=name)
    files["constant/transportProperties"] = foam.dictionary_text(
        {"transportModel": "Newtonian", "nu": NU_M2PS}, obj="transportProperties")
    files["constant/turbulenceProperties"] = foam.dictionary_text(
        {"simulationType": "RAS", "RAS": {"RASModel": "kOmegaSST", "turbulence": "on", "printCoeffs": "on"}},
        obj="turbulenceProperties")
    for name, text in field_files().items():
        files[f"0/{name}"] = text
    for rel, text in files.items():
        with open(os.path.join(case, rel), "w") as f:
            f.write(text)
    return cells


def _patch_values(path, patch):
    d = foam.read(path)
    v = d["boundaryField"][patch]["value"]
    # nonuniform List<vector> N (...) -> ['nonuniform', 'List<vector>', N, [[..], ..]]
    return np.array(v[-1], dtype=float)


def reattachment(x_over_h, tau_x):
    """Last x where tau_x crosses from negative to positive (linear interpolation)."""
    s = np.sign(tau_x)
    k = np.where((s[:-1] < 0) & (s[1:] >= 0))[0]
    if k.size == 0:
        raise RuntimeError("no reattachment found: the wall shear stress never turns positive")
    i = k[-1]
    return x_over_h[i] - tau_x[i] * (x_over_h[i + 1] - x_over_h[i]) / (tau_x[i + 1] - tau_x[i])


def inflow_boundary_layer(case, t, x_over_h=-4.0):
    """Boundary-layer thickness (99 %) and momentum thickness (m) on the lower wall at x/H."""
    c = foam.internal_field(open(os.path.join(case, t, "C")).read())
    u = foam.internal_field(open(os.path.join(case, t, "U")).read())
    x, y = c[:, 0] / H_M, c[:, 1] / H_M
    xs = x[np.argmin(np.abs(x - x_over_h))]
    sel = np.abs(x - xs) < 1e-9
    order = np.argsort(y[sel])
    yy, uu = y[sel][order] - 1.0, u[sel, 0][order]      # height above the wall, in H
    half = yy < 4.0                                      # the lower half of the 8 H channel
    ue = uu[half].max()
    k = int(np.argmax(uu[half] >= 0.99 * ue))
    edge = yy <= yy[half][k]
    theta = np.trapezoid((uu / ue * (1 - uu / ue))[edge], yy[edge])
    return yy[half][k] * H_M, theta * H_M, ue


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--case", default="/tmp/airlaunch_bfs", help="case folder (not in git)")
    p.add_argument("--out", default="results/cfd", help="figure and table folder")
    p.add_argument("--np", type=int, default=2, help="MPI processes (default 2)")
    p.add_argument("--iterations", type=int, default=3000)
    p.add_argument("--mesh-scale", type=float, default=1.0, help="cells per direction x this")
    p.add_argument("--skip-run", action="store_true", help="only read an existing run")
    args = p.parse_args(argv)
    require_openfoam(("blockMesh", "simpleFoam"))
    if not args.skip_run:
        write_case(args.case, args.iterations, args.np, args.mesh_scale)
        run_tool(args.case, ["blockMesh"], "blockMesh")
        if args.np > 1:
            run_tool(args.case, ["decomposePar", "-force"], "decomposePar")
        run_tool(args.case, ["simpleFoam"], "simpleFoam", n_procs=args.np)
        if args.np > 1:
            run_tool(args.case, ["reconstructPar", "-latestTime"], "reconstructPar")
    t = last_time(args.case)
    tau = _patch_values(os.path.join(args.case, t, "wallShearStress"), "floor")
    centres = _patch_values(os.path.join(args.case, t, "C"), "floor")
    # the function object writes the wall shear stress as seen by the fluid (-tau_w): the
    # stress the flow exerts on the wall is its negative
    tau_x = -tau[:, 0]
    order = np.argsort(centres[:, 0])
    x_h = centres[order, 0] / H_M
    tau_x = tau_x[order]
    x_r = reattachment(x_h, tau_x)
    err = (x_r - X_REATTACH_MEASURED) / X_REATTACH_MEASURED
    delta99, theta, ue = inflow_boundary_layer(args.case, t)
    re_theta = ue * theta / NU_M2PS
    print(f"boundary layer at x/H = -4: delta99 = {1e3 * delta99:.1f} mm (measured {1e3 * DELTA_AT_M4H_M:.0f} mm), "
          f"Re_theta = {re_theta:.0f}, edge velocity {ue:.1f} m/s")
    hist = residual_history(os.path.join(args.case, "log.simpleFoam"))
    n_it = len(hist.get("Ux", []))
    final = {k: v[-1] for k, v in hist.items()}
    cpu_s = float(re.findall(r"ExecutionTime = ([0-9.]+) s", open(os.path.join(args.case, "log.simpleFoam")).read())[-1])
    n_cells = int(open(os.path.join(args.case, "constant/polyMesh/owner")).read().split("nCells:")[1].split()[0])
    print(f"reattachment x/H = {x_r:.3f}; measured {X_REATTACH_MEASURED} +- {X_REATTACH_UNCERTAINTY}; "
          f"error {100 * err:+.1f} %")
    print(f"{n_cells} cells, {n_it} iterations, final residuals " +
          ", ".join(f"{k} {v:.2e}" for k, v in final.items()))

    os.makedirs(args.out, exist_ok=True)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    cf = tau_x / (0.5 * U_REF_MPS**2)
    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax.plot(x_h, 1e3 * cf, lw=1.5, label="k-omega SST (this set-up)")
    ax.axhline(0, color="k", lw=0.6)
    ax.axvline(X_REATTACH_MEASURED, color="C3", ls="--", lw=1.2,
               label=f"measured reattachment x/H = {X_REATTACH_MEASURED}")
    ax.axvline(x_r, color="C0", ls=":", lw=1.2, label=f"computed x/H = {x_r:.2f}")
    ax.axvspan(X_REATTACH_MEASURED - X_REATTACH_UNCERTAINTY, X_REATTACH_MEASURED + X_REATTACH_UNCERTAINTY,
               color="C3", alpha=0.15)
    ax.set_xlim(0, 20)
    ax.set_xlabel("x / H behind the step")
    ax.set_ylabel("skin friction $10^3 C_f$")
    ax.set_title("Backward-facing step (Driver & Seegmiller 1985), floor shear stress")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig_path = os.path.join(args.out, "bfs_reattachment.png")
    fig.savefig(fig_path, dpi=120)
    md = [
        "# Backward-facing step validation (Driver and Seegmiller 1985)",
        "",
        "Written and run by `python -m benchmarks.bfs_validation`: blockMesh + simpleFoam, k-omega SST,",
        f"{openfoam_version()}. Re_H = {RE_H:.0f}, U_ref = {U_REF_MPS} m/s, H = {1e3 * H_M} mm,",
        "expansion ratio 1.125; boundary layer grown on the wall from x/H = -110.",
        "",
        "| quantity | value |",
        "|---|---|",
        f"| cells | {n_cells} |",
        f"| iterations | {n_it} |",
        "| final initial residuals | " + ", ".join(f"{k} {v:.1e}" for k, v in final.items()) + " |",
        f"| solver CPU time per process (simpleFoam's ExecutionTime; processes: {args.np}) | {cpu_s:.0f} s |",
        f"| boundary layer at x/H = -4: delta99, computed | {1e3 * delta99:.1f} mm |",
        f"| boundary layer at x/H = -4: delta99, measured | {1e3 * DELTA_AT_M4H_M:.0f} mm |",
        f"| boundary layer at x/H = -4: Re_theta, edge velocity (computed) | {re_theta:.0f}, {ue:.1f} m/s |",
        f"| reattachment x/H, computed | {x_r:.2f} |",
        f"| reattachment x/H, measured | {X_REATTACH_MEASURED} +- {X_REATTACH_UNCERTAINTY} |",
        f"| error | {100 * err:+.1f} % |",
    ]
    with open(os.path.join(args.out, "bfs_validation.md"), "w") as f:
        f.write("\n".join(md) + "\n")
    print(f"wrote {fig_path} and {os.path.join(args.out, 'bfs_validation.md')}")
    return x_r, err


if __name__ == "__main__":
    main()
