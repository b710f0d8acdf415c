"""`airlaunch run`: simulate one scenario; print and save its metrics and trajectory plot."""
import os
import sys

from .common import load_scenario_arg, metrics_table


def add_parser(subparsers):
    """Register `run` and its handler."""
    run = subparsers.add_parser("run", help="simulate one scenario; print and save its metrics and plot")
    run.add_argument("--scenario", metavar="FILE.toml", default=None,
                     help="scenario file (default: the built-in default scenario)")
    run.add_argument("--out", default="results", help="output folder (default: results)")
    run.set_defaults(func=cmd_run)
    return run


def cmd_run(args):
    from .. import ScenarioError, metrics, simulate
    from ..pictures.plotting import plot_trajectory
    from ..studies.paper import metrics_dict, varied_values, write_metrics_csv

    try:
        scenario = load_scenario_arg(args.scenario)
        source = args.scenario or "built-in default scenario"
        print(f"simulating {source} ...", flush=True)
        traj = simulate(scenario)
    except (ScenarioError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    values = metrics_dict(metrics(traj))
    os.makedirs(args.out, exist_ok=True)
    csv_path = os.path.join(args.out, "run_metrics.csv")
    png_path = os.path.join(args.out, "run_trajectory.png")
    write_metrics_csv([{"study": "run", "case": source, **varied_values(scenario), **values}],
                      csv_path)
    plot_trajectory(traj, scenario, png_path)
    print(metrics_table(values))
    print(f"wrote {csv_path} and {png_path}")
    if not values["finite"]:
        print("WARNING: the simulation went non-finite (NaN or infinity in the state); every "
              "sample and metric is NaN. Try a smaller sim.dt_s or check the scenario's "
              "stiffness and damping values.", file=sys.stderr)
        return 1
    if not values["ignition_found"]:
        print("note: no pitch peak after exit before the end of the span; the ignition "
              "values are those at the end of the span.")
    return 0
