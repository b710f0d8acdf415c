"""`airlaunch optimise`: design by gradient descent (the best ignition attitude), with its loss map."""
import os
import sys

from .common import load_scenario_arg, metrics_table


def _parse_variables(text):
    out = {}
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        try:
            path, rng = item.split("=")
            lo, hi = rng.split(":")
            out[path.strip()] = (float(lo), float(hi))
        except ValueError:
            raise ValueError(f"--variables: {item!r}: expected PATH=LO:HI, e.g. chute.drag_area_m2=1:6") from None
    return out


def add_parser(subparsers):
    """Register `optimise` and its handler."""
    op = subparsers.add_parser("optimise", help="design by gradient descent: the best ignition attitude")
    op.add_argument("--scenario", metavar="S.toml", default=None,
                    help="scenario file (default: the built-in default scenario)")
    op.add_argument("--variables", default="carrier.pitch_deg=3:8,chute.drag_area_m2=1:6",
                    help="design variables with bounds, PATH=LO:HI,... (default: carrier pitch 3-8 deg "
                         "and drag area 1-6 m^2)")
    op.add_argument("--robust", action="store_true", help="minimise the mean loss over dispersed samples")
    op.add_argument("--dispersions", metavar="D.toml", default=None,
                    help="dispersions for --robust (default: the shipped ones)")
    op.add_argument("--n-samples", type=int, default=64, help="dispersed samples for --robust (default 64)")
    op.add_argument("--steps", type=int, default=60, help="largest number of optimiser steps (default 60)")
    op.add_argument("--method", choices=("lbfgs", "adam"), default="lbfgs", help="optimiser (default lbfgs)")
    op.add_argument("--grid", type=int, default=50, help="loss map of N x N runs for two variables (0 = skip)")
    op.add_argument("--out", default="results", help="output folder (default: results)")
    op.set_defaults(func=cmd_optimise)
    return op


def cmd_optimise(args):
    import numpy as np

    from .. import ScenarioError, simulate
    from ..model.dispersions import default_dispersions, load_dispersions
    from ..design.optimise import Objective, Problem, check_variables, optimise
    from ..pictures.plotting import plot_loss_map, plot_study
    from ..io.scenario_toml import save_scenario
    from ..studies.paper import metrics_dict

    try:
        scenario = load_scenario_arg(args.scenario)
        variables = _parse_variables(args.variables)
        disp = None
        if args.robust:
            disp = load_dispersions(args.dispersions, scenario) if args.dispersions else default_dispersions()
        kind = f"robust over {args.n_samples} dispersed samples" if disp else "nominal"
        print(f"optimising {', '.join(variables)} ({kind}) of "
              f"{args.scenario or 'the built-in default scenario'} ...", flush=True)
        opt = optimise(scenario, variables, dispersions=disp, n_samples=args.n_samples, steps=args.steps,
                       method=args.method)
    except (ScenarioError, ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    os.makedirs(args.out, exist_ok=True)
    print(f"\n{opt.message}")
    print("optimum: " + ", ".join(f"{p} = {v:.5g}" for p, v in opt.values.items()) + f"  (loss {opt.loss:.6f})")
    values = metrics_dict(opt.metrics)
    print(metrics_table(values))
    toml_path = os.path.join(args.out, "optimum.toml")
    save_scenario(opt.scenario, toml_path)
    written = [toml_path]
    traj_path = os.path.join(args.out, "optimise_trajectory.png")
    plot_study("The optimum beside the baseline", [("baseline", simulate(scenario)),
                                                   ("optimum", simulate(opt.scenario))], traj_path)
    written.append(traj_path)
    if len(variables) == 2 and args.grid > 0:
        from ..design.loss_map import loss_map
        paths = list(variables)
        (x_lo, x_hi), (y_lo, y_hi) = variables[paths[0]], variables[paths[1]]
        xs = np.linspace(x_lo, x_hi, args.grid)
        ys = np.linspace(y_lo, y_hi, args.grid)
        print(f"loss map: {args.grid} x {args.grid} runs ...", flush=True)
        b = check_variables(scenario, variables)
        problem = Problem(scenario, tuple(b), tuple(b.values()), Objective())
        L, P = loss_map(problem, xs, ys)
        i, j = np.unravel_index(np.argmin(L), L.shape)
        print(f"best grid cell: {paths[0]} = {xs[i]:.4g}, {paths[1]} = {ys[j]:.4g}, loss {L[i, j]:.6f}; "
              f"gradient optimum: loss {opt.loss:.6f}")
        hist = [(h["values"][paths[0]], h["values"][paths[1]]) for h in opt.history]
        map_path = os.path.join(args.out, "optimise_map.png")
        plot_loss_map(xs, ys, L, P, paths, map_path, history=hist,
                      optimum=(opt.values[paths[0]], opt.values[paths[1]]), grid_best=(xs[i], ys[j]),
                      title=f"loss over {paths[0]} and {paths[1]} ({args.grid} x {args.grid} grid)")
        written.append(map_path)
    print("wrote " + ", ".join(written))
    return 0
