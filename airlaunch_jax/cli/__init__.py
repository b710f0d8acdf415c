"""The `airlaunch` command: simulate one scenario, or run the source paper's studies.

    airlaunch run [--scenario FILE.toml] [--out results]
    airlaunch study [--out results]
    airlaunch export-mjcf [--scenario FILE.toml] [--out scene.xml]
    airlaunch fit-wake TABLE --out FILE.npz [--spacing DX DY DZ]
    airlaunch render [--scenario FILE.toml] [--out results] [--engine simulator|mjx] [--only 2d|3d]
    airlaunch montecarlo [--scenario S.toml] [--dispersions D.toml] -n N --seed K --out DIR [--resume]
    airlaunch optimise [--scenario S.toml] [--variables P=LO:HI,...] [--robust] [--dispersions D.toml] [--out results]
    airlaunch wake-cfd --out DIR [--angles A ...] [--fine | --coarse] [--np N] [--iterations N] [--resume]
"""
import argparse
import os
import sys

from ..sim.metrics import NAMES

_UNITS = {"_dps": "deg/s", "_deg": "deg", "_s": "s", "_m": "m"}


def _unit(name):
    return next((u for suffix, u in _UNITS.items() if name.endswith(suffix)), "")


def _metrics_table(values):
    """Plain-text table of the metrics: name, value, unit."""
    width = max(len(n) for n in values)
    lines = [f"{'metric':<{width}}  {'value':>12}  unit", "-" * (width + 22)]
    for name in NAMES:
        lines.append(f"{name:<{width}}  {values[name]:>12.4f}  {_unit(name)}")
    for name in ("ignition_found", "finite"):
        lines.append(f"{name:<{width}}  {str(values[name]):>12}")
    return "\n".join(lines)


def _load(path):
    from ..io.scenario_toml import load_scenario
    return load_scenario(path)


def _cmd_run(args):
    from .. import ScenarioError, default_scenario, metrics, simulate
    from ..pictures.plotting import plot_trajectory
    from ..studies.paper import metrics_dict, varied_values, write_metrics_csv

    try:
        scenario = _load(args.scenario) if args.scenario else default_scenario()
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
    print(_metrics_table(values))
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


def _cmd_study(args):
    from ..studies.paper import run_studies

    results = run_studies(out_dir=args.out, progress=lambda line: print(line, flush=True))
    with open(os.path.join(args.out, "study_trends.md")) as f:
        print()
        print(f.read())
    held = sum(h for _, h in results)
    print(f"{held} of {len(results)} sub-claims hold; figures and tables in {args.out}/")
    return 0


def _cmd_export_mjcf(args):
    from .. import ScenarioError, default_scenario, to_mjcf, validate

    try:
        scenario = _load(args.scenario) if args.scenario else default_scenario()
        validate(scenario)
        text = to_mjcf(scenario)
        folder = os.path.dirname(args.out)
        if folder:
            os.makedirs(folder, exist_ok=True)
        with open(args.out, "w") as f:
            f.write(text)
    except (ScenarioError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}")
    return 0


def _cmd_fit_wake(args):
    from ..wake.fit import WakeTableError, fit_wake, load_table_file, save_fitted_wake

    try:
        table = load_table_file(args.table)
        print(f"fit-wake: {table.n} points at carrier pitch {', '.join(f'{p:g}' for p in table.pitches)} deg "
              f"from {args.table}", flush=True)
        near = None
        if args.near_spacing is not None:
            if args.near_lo is None or args.near_hi is None:
                raise WakeTableError("--near-spacing needs --near-lo and --near-hi (the finer box's corners)")
            near = (tuple(args.near_spacing), tuple(args.near_lo), tuple(args.near_hi))
        wake, report = fit_wake(table, spacing_m=tuple(args.spacing), near=near, smoothing=args.smoothing,
                                blend_m=args.blend,
                                max_steps=args.max_steps, patience=args.patience, seed=args.seed,
                                name=os.path.basename(args.out))
        folder = os.path.dirname(args.out)
        if folder:
            os.makedirs(folder, exist_ok=True)
        save_fitted_wake(wake, args.out, report, source=os.path.basename(args.table))
    except (WakeTableError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"fit-wake: {report.stopped} after {report.steps} steps ({report.seconds:.0f} s); RMS error "
          f"{100 * report.train_rms:.2f} % of V on {report.n_train} training points, "
          f"{100 * report.validation_rms:.2f} % on {report.n_validation} held out")
    for p, e in report.validation_rms_by_pitch.items():
        print(f"  pitch {p:g} deg: validation RMS {100 * e:.2f} % of V")
    print(f"wrote {args.out}; name it in a scenario file as [aero] wake = \"{args.out}\"")
def _size(text):
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected WIDTHxHEIGHT in pixels, e.g. 640x300") from None
    if w < 16 or h < 16:
        raise argparse.ArgumentTypeError(f"{text!r}: at least 16x16 pixels")
    return w, h


def _cmd_render(args):
    """The extraction in pictures: a 2-D side view (matplotlib) and a 3-D video (MuJoCo)."""
    from .. import ScenarioError, default_scenario, metrics, simulate, validate

    want_3d, want_2d = args.only in (None, "3d"), args.only in (None, "2d")
    gl_problem = None
    if want_3d:
        # before anything imports mujoco: its OpenGL back end is fixed at import
        from ..pictures.render3d import RenderUnavailable, ffmpeg_exe, gl_backend
        try:
            backend = gl_backend()
            ffmpeg_exe()
            print(f"3-D: offscreen OpenGL through {backend}", flush=True)
        except RenderUnavailable as e:
            gl_problem = str(e)
            print(f"3-D video skipped: {gl_problem}", file=sys.stderr, flush=True)
            if not want_2d:
                return 3
    try:
        scenario = _load(args.scenario) if args.scenario else default_scenario()
        validate(scenario)
        source = args.scenario or "built-in default scenario"
        print(f"simulating {source} with {'MJX' if args.engine == 'mjx' else 'the simulator'} ...", flush=True)
        if args.engine == "mjx":
            from ..crosscheck.mjx import mjx_simulate
            traj = mjx_simulate(scenario)
        else:
            traj = simulate(scenario)
    except (ScenarioError, OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except ImportError as e:
        print(f"error: {e}; the MJX engine needs `pip install airlaunch_jax[mjx]`", file=sys.stderr)
        return 2
    m = metrics(traj)
    exit_s = float(m.exit_time_s)
    still_t = exit_s + 1.0 if exit_s == exit_s else 0.5 * float(traj.t_s[-1])   # NaN: no exit
    os.makedirs(args.out, exist_ok=True)
    title = f"{source}, {'MJX' if args.engine == 'mjx' else 'simulator'}"
    written = []
    if want_2d:
        from ..pictures.animation2d import animate, still
        w, h = args.size_2d
        gif = os.path.join(args.out, "extraction_2d.gif")
        png = os.path.join(args.out, "extraction_2d.png")
        n = animate(traj, scenario, gif, fps=args.fps, width_px=w, height_px=h, dpi=args.dpi, title=title)
        still(traj, scenario, png, still_t, fps=args.fps, width_px=w, height_px=h, dpi=args.dpi, title=title)
        written += [gif, png]
        print(f"2-D: {n} frames at {args.fps} fps", flush=True)
    if want_3d and gl_problem is None:
        from ..pictures.render3d import render_video
        w, h = args.size_3d
        mp4 = os.path.join(args.out, "extraction_3d.mp4")
        png = os.path.join(args.out, "extraction_3d.png")
        n = render_video(traj, scenario, mp4, fps=args.fps, width_px=w, height_px=h, still_path=png,
                         still_t_s=still_t)
        written += [mp4, png]
        print(f"3-D: {n} frames at {args.fps} fps, views side and chase", flush=True)
    print("wrote " + ", ".join(written))
    return 0


def _cmd_montecarlo(args):
    from .. import ScenarioError, default_scenario
    from ..model.dispersions import default_dispersions, load_dispersions
    from ..montecarlo import (MonteCarloError, SuccessCriteria, failure_drivers, monte_carlo, summarise,
                              write_report)

    multi = (args.coordinator, args.num_processes, args.process_id)
    if any(v is not None for v in multi):
        if any(v is None for v in multi):
            print("error: several hosts need all of --coordinator, --num-processes and --process-id",
                  file=sys.stderr)
            return 2
        import jax
        jax.distributed.initialize(coordinator_address=args.coordinator, num_processes=args.num_processes,
                                   process_id=args.process_id)
    try:
        scenario = _load(args.scenario) if args.scenario else default_scenario()
        disp = (load_dispersions(args.dispersions, scenario) if args.dispersions
                else default_dispersions())
        criteria = SuccessCriteria(pitch_min_deg=args.pitch_window[0], pitch_max_deg=args.pitch_window[1],
                                   max_ignition_rate_dps=args.max_rate, min_clearance_m=args.min_clearance,
                                   min_separation_m=args.min_separation)
        print(f"monte carlo: {args.n} samples of {args.scenario or 'the built-in default scenario'} "
              f"under {args.dispersions or 'the default dispersions'}, seed {args.seed}, into {args.out}/",
              flush=True)
        result = monte_carlo(scenario, disp, args.n, seed=args.seed, out=args.out,
                             chunk_size=args.chunk_size, resume=args.resume, criteria=criteria)
    except (ScenarioError, MonteCarloError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.process_id:        # the other processes of a multi-host run leave the report to process 0
        print(f"process {args.process_id}: its chunks are done; process 0 writes the report")
        return 0
    drivers = None
    if args.drivers > 0:
        print(f"drivers of failure: gradients of the success margin over {min(args.drivers, result.n)} "
              "samples ...", flush=True)
        drivers = failure_drivers(scenario, disp, result, n_grad=args.drivers)
    summary = summarise(result)        # streamed from the table on disk: memory independent of n
    paths = write_report(result, scenario, disp, args.out, drivers, summary=summary)
    with open(paths[0]) as f:
        print(f.read())
    n_bad = summary.non_finite
    if n_bad:
        print(f"note: {n_bad} samples went non-finite; they are kept, flagged and counted as failures.")
    print("wrote " + ", ".join(paths) + f" and the table in {args.out}/table/")
    return 0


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


def _cmd_optimise(args):
    import jax
    import jax.numpy as jnp
    import numpy as np

    from .. import ScenarioError, default_scenario, simulate
    from ..model.dispersions import default_dispersions, load_dispersions
    from ..design.optimise import Objective, Problem, check_variables, loss, optimise
    from ..pictures.plotting import plot_loss_map, plot_study
    from ..io.scenario_toml import save_scenario
    from ..studies.paper import metrics_dict

    try:
        scenario = _load(args.scenario) if args.scenario else default_scenario()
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
    print(_metrics_table(values))
    toml_path = os.path.join(args.out, "optimum.toml")
    save_scenario(opt.scenario, toml_path)
    written = [toml_path]
    traj_path = os.path.join(args.out, "optimise_trajectory.png")
    plot_study("The optimum beside the baseline", [("baseline", simulate(scenario)),
                                                   ("optimum", simulate(opt.scenario))], traj_path)
    written.append(traj_path)
    if len(variables) == 2 and args.grid > 0:
        paths = list(variables)
        (x_lo, x_hi), (y_lo, y_hi) = variables[paths[0]], variables[paths[1]]
        xs = np.linspace(x_lo, x_hi, args.grid)
        ys = np.linspace(y_lo, y_hi, args.grid)
        print(f"loss map: {args.grid} x {args.grid} runs ...", flush=True)
        b = check_variables(scenario, variables)
        problem = Problem(scenario, tuple(b), tuple(b.values()), Objective())
        from ..sim.metrics import metrics_of_running
        from ..sim.trajectory import run_to_end

        def cell(xy):
            m = metrics_of_running(run_to_end(problem.design(xy), jax.random.key(0), axis_name="cells"))
            return loss(m, problem.objective, scenario.carrier.altitude_m), m.ignition_pitch_deg
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        pts = jnp.asarray(np.stack([X.ravel(), Y.ravel()], axis=1))
        f = jax.jit(jax.vmap(cell, axis_name="cells"))
        chunks = [f(pts[i:i + 256]) for i in range(0, pts.shape[0], 256)]
        L = np.concatenate([np.asarray(c[0]) for c in chunks]).reshape(X.shape)
        P = np.concatenate([np.asarray(c[1]) for c in chunks]).reshape(X.shape)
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


def _cmd_wake_cfd(args):
    from ..wake.cfd import OpenFOAMError, run_wake_cfd
    from ..wake.cfd.geometry import GeometryError

    mesh = "fine" if args.fine else "finest" if args.finest else "coarse" if args.coarse else "production"
    try:
        path = run_wake_cfd(args.out, angles_deg=args.angles, mesh=mesh, n_procs=args.np,
                            n_iter=args.iterations, n_iter_from_neighbour=max(1, args.iterations // 2),
                            dataset_path=args.dataset, resume=args.resume)
    except (OpenFOAMError, GeometryError, ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {path}; case folders and runs.json in {args.out}/")
    return 0


def _parser():
    p = argparse.ArgumentParser(
        prog="airlaunch",
        description="Extraction of a launch vehicle from a cargo aircraft's hold (JAX).")
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="simulate one scenario; print and save its metrics and plot")
    run.add_argument("--scenario", metavar="FILE.toml", default=None,
                     help="scenario file (default: the built-in default scenario)")
    run.add_argument("--out", default="results", help="output folder (default: results)")
    run.set_defaults(func=_cmd_run)
    study = sub.add_parser("study", help="run the source paper's studies 3.1-3.3 and check trends")
    study.add_argument("--out", default="results", help="output folder (default: results)")
    study.set_defaults(func=_cmd_study)
    export = sub.add_parser("export-mjcf",
                            help="write the hold and the vehicle on its cradle as a MuJoCo (MJCF) model")
    export.add_argument("--scenario", metavar="FILE.toml", default=None,
                        help="scenario file (default: the built-in default scenario)")
    export.add_argument("--out", metavar="FILE.xml", default="scene.xml",
                        help="output file (default: scene.xml)")
    export.set_defaults(func=_cmd_export_mjcf)
    fw = sub.add_parser("fit-wake", help="fit a smooth wake field to a flow-field table (CSV or the CFD dataset)")
    fw.add_argument("table", metavar="TABLE", help="CSV table (format: airlaunch_jax.wake.fit) or a CFD dataset .npz")
    fw.add_argument("--out", metavar="FILE.npz", required=True, help="the fitted wake to write")
    fw.add_argument("--spacing", type=float, nargs=3, default=(2.0, 1.0, 1.0), metavar=("DX", "DY", "DZ"),
                    help="spline node spacing, m (default 2 1 1)")
    fw.add_argument("--near-spacing", type=float, nargs=3, default=None, metavar=("DX", "DY", "DZ"),
                    help="finer node spacing inside a box (with --near-lo and --near-hi), m")
    fw.add_argument("--near-lo", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                    help="the finer box's lower corner, m")
    fw.add_argument("--near-hi", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                    help="the finer box's upper corner, m")
    fw.add_argument("--smoothing", type=float, default=1e-2, help="curvature penalty weight (default 1e-2)")
    fw.add_argument("--blend", type=float, default=1.0, help="band inside the data's box where the field blends "
                                                           "to the free stream, m (default 1)")
    fw.add_argument("--max-steps", type=int, default=400, help="L-BFGS steps at most (default 400)")
    fw.add_argument("--patience", type=int, default=25, help="steps without validation gain before stopping")
    fw.add_argument("--seed", type=int, default=0, help="seed of the train/validation split")
    fw.set_defaults(func=_cmd_fit_wake)
    rd = sub.add_parser("render", help="the extraction as a 2-D side-view GIF and a 3-D MP4 (MuJoCo renderer)")
    rd.add_argument("--scenario", metavar="FILE.toml", default=None,
                    help="scenario file (default: the built-in default scenario)")
    rd.add_argument("--out", default="results", help="output folder (default: results)")
    rd.add_argument("--engine", choices=("simulator", "mjx"), default="simulator",
                    help="which engine moves the vehicle (default: the simulator)")
    rd.add_argument("--only", choices=("2d", "3d"), default=None, help="write only one of the two")
    rd.add_argument("--fps", type=float, default=10.0, help="frames per second of flight time (default 10)")
    rd.add_argument("--size-2d", type=_size, default=(640, 300), metavar="WxH",
                    help="2-D animation size in pixels (default 640x300)")
    rd.add_argument("--size-3d", type=_size, default=(320, 240), metavar="WxH",
                    help="size of each of the two 3-D views in pixels (default 320x240)")
    rd.add_argument("--dpi", type=int, default=80, help="2-D animation dots per inch (default 80)")
    rd.set_defaults(func=_cmd_render)
    mc = sub.add_parser("montecarlo", help="dispersed extractions: success probability, drivers, plots")
    mc.add_argument("--scenario", metavar="S.toml", default=None,
                    help="scenario file (default: the built-in default scenario)")
    mc.add_argument("--dispersions", metavar="D.toml", default=None,
                    help="dispersions file (default: airlaunch_jax/data/default_dispersions.toml)")
    mc.add_argument("-n", type=int, required=True, help="number of samples")
    mc.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    mc.add_argument("--out", metavar="DIR", required=True, help="output folder (new, empty, or the run to resume)")
    mc.add_argument("--resume", action="store_true", help="finish the interrupted run in --out")
    mc.add_argument("--chunk-size", type=int, default=None, help="samples per chunk written (default: sized to the devices)")
    mc.add_argument("--drivers", type=int, default=128, metavar="N",
                    help="samples whose gradients rank the drivers of failure (default 128; 0 = skip)")
    mc.add_argument("--pitch-window", type=float, nargs=2, default=(75.0, 90.0), metavar=("MIN", "MAX"),
                    help="ignition pitch window, deg (default 75 90)")
    mc.add_argument("--max-rate", type=float, default=5.0, help="largest |pitch rate| at ignition, deg/s (default 5)")
    mc.add_argument("--min-clearance", type=float, default=0.1, help="ceiling clearance margin, m (default 0.1)")
    mc.add_argument("--min-separation", type=float, default=50.0,
                    help="smallest CG-sill distance at ignition, m (default 50)")
    mc.add_argument("--coordinator", metavar="HOST:PORT", default=None,
                    help="several hosts: the address of process 0 (jax.distributed.initialize); "
                         "--out must be on a file system that every host shares")
    mc.add_argument("--num-processes", type=int, default=None, help="several hosts: how many processes")
    mc.add_argument("--process-id", type=int, default=None, help="several hosts: this process's index (0 writes the report)")
    mc.set_defaults(func=_cmd_montecarlo)
    op = sub.add_parser("optimise", help="design by gradient descent: the best ignition attitude")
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
    op.set_defaults(func=_cmd_optimise)
    wk = sub.add_parser("wake-cfd", help="OpenFOAM RANS of the carrier's wake at several pitch angles; "
                                         "writes the wake dataset (needs OpenFOAM v1912)")
    wk.add_argument("--out", metavar="DIR", required=True, help="folder for the case folders and the dataset")
    wk.add_argument("--angles", type=float, nargs="+", default=[2.0, 3.0, 5.0, 6.5, 8.0], metavar="DEG",
                    help="carrier pitch angles, deg (default 2 3 5 6.5 8)")
    size = wk.add_mutually_exclusive_group()
    size.add_argument("--fine", action="store_true", help="1.5x finer mesh in every direction")
    size.add_argument("--finest", action="store_true", help="2.25x finer mesh in every direction (the fine mesh's check)")
    size.add_argument("--coarse", action="store_true", help="1.5x coarser mesh (the convergence check)")
    wk.add_argument("--np", type=int, default=2, help="MPI processes (default 2)")
    wk.add_argument("--iterations", type=int, default=300,
                    help="SIMPLE iterations of the first angle; the others, started from a solved "
                         "neighbour, get half (default 300)")
    wk.add_argument("--resume", action="store_true", help="reuse the mesh and the angles finished in DIR")
    wk.add_argument("--dataset", metavar="FILE.npz", default=None, help="dataset path (default DIR/wake_cfd.npz)")
    wk.set_defaults(func=_cmd_wake_cfd)
    return p


def main(argv=None):
    """Entry point of the `airlaunch` console script; returns the exit status."""
    args = _parser().parse_args(argv)
    return args.func(args)
