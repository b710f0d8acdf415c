"""`airlaunch montecarlo`: dispersed extractions, their success probability, failure drivers and plots."""
import sys

from .common import load_scenario_arg


def add_parser(subparsers):
    """Register `montecarlo` and its handler."""
    mc = subparsers.add_parser("montecarlo", help="dispersed extractions: success probability, drivers, plots")
    mc.add_argument("--scenario", metavar="S.toml", default=None,
                    help="scenario file (default: the built-in default scenario)")
    mc.add_argument("--dispersions", metavar="D.toml", default=None,
                    help="dispersions file (default: airlaunch_jax/data/default_dispersions.toml)")
    mc.add_argument("-n", type=int, required=True,
                    help="number of samples (with --epistemic: flights per epistemic draw)")
    mc.add_argument("--epistemic", metavar="E.toml", default=None,
                    help="nested run: what we do not know, drawn --draws times, each with n flights of the "
                         "dispersions ('default' = airlaunch_jax/data/default_epistemic.toml)")
    mc.add_argument("--draws", type=int, default=100, metavar="K", help="epistemic draws of a nested run (default 100)")
    mc.add_argument("--fix", action="append", default=[], metavar="PATH=VALUE",
                    help="nested run: an epistemic parameter taken as known (the others drawn given it); repeatable")
    mc.add_argument("--tolerance", action="append", default=[], metavar="PATH=STD",
                    help="nested run: what to measure next also for the parameter measured to this standard error")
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
    mc.set_defaults(func=cmd_montecarlo)
    return mc


def cmd_montecarlo(args):
    from .. import ScenarioError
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
        scenario = load_scenario_arg(args.scenario)
        disp = (load_dispersions(args.dispersions, scenario) if args.dispersions
                else default_dispersions())
        criteria = SuccessCriteria(pitch_min_deg=args.pitch_window[0], pitch_max_deg=args.pitch_window[1],
                                   max_ignition_rate_dps=args.max_rate, min_clearance_m=args.min_clearance,
                                   min_separation_m=args.min_separation)
        epi, tolerances = None, {}
        if args.epistemic is not None:
            from ..model.epistemic import default_epistemic, load_epistemic
            from ..montecarlo.nested import fix_epistemic
            epi = (default_epistemic() if args.epistemic == "default"
                   else load_epistemic(args.epistemic, scenario, disp))
            for item in args.fix:
                path, value = _pair(item, "--fix")
                scenario, disp, epi = fix_epistemic(scenario, disp, epi, path, value)
                if epi is None:
                    raise MonteCarloError(f"--fix {item}: no epistemic parameter is left to draw; run without "
                                          "--epistemic")
            for item in args.tolerance:
                path, value = _pair(item, "--tolerance")
                if path not in epi.paths:
                    raise MonteCarloError(f"--tolerance {item}: '{path}' is not among the epistemic paths "
                                          f"{', '.join(epi.paths)}")
                if not value > 0:
                    raise MonteCarloError(f"--tolerance {item}: the standard error must be > 0")
                tolerances[path] = value
        elif args.fix or args.tolerance:
            raise MonteCarloError("--fix and --tolerance need --epistemic")
        what = (f"{args.draws} epistemic draws x {args.n} flights" if epi is not None else f"{args.n} samples")
        print(f"monte carlo: {what} of {args.scenario or 'the built-in default scenario'} "
              f"under {args.dispersions or 'the default dispersions'}"
              + (f" and {args.epistemic if args.epistemic != 'default' else 'the default epistemic distribution'}"
                 if epi is not None else "") + f", seed {args.seed}, into {args.out}/", flush=True)
        result = monte_carlo(scenario, disp, args.n, seed=args.seed, out=args.out,
                             chunk_size=args.chunk_size, resume=args.resume, criteria=criteria,
                             epistemic=epi, n_epistemic=args.draws if epi is not None else None)
    except (ScenarioError, MonteCarloError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.process_id:        # the other processes of a multi-host run leave the report to process 0
        print(f"process {args.process_id}: its chunks are done; process 0 writes the report")
        return 0
    drivers = None
    if epi is not None and args.drivers > 0:
        print("drivers of failure: not ranked for a nested run (what to measure next ranks the epistemic "
              "parameters instead)", flush=True)
    elif args.drivers > 0:
        print(f"drivers of failure: gradients of the success margin over {min(args.drivers, result.n)} "
              "samples ...", flush=True)
        drivers = failure_drivers(scenario, disp, result, n_grad=args.drivers)
    summary = summarise(result)        # streamed from the table on disk: memory independent of n
    paths = write_report(result, scenario, disp, args.out, drivers, summary=summary, epistemic=epi,
                         tolerances=tolerances)
    with open(paths[0]) as f:
        print(f.read())
    n_bad = summary.non_finite
    if n_bad:
        print(f"note: {n_bad} samples went non-finite; they are kept, flagged and counted as failures.")
    print("wrote " + ", ".join(paths) + f" and the table in {args.out}/table/")
    return 0


def _pair(item, flag):
    from ..montecarlo import MonteCarloError
    path, sep, value = item.partition("=")
    try:
        if not sep:
            raise ValueError
        return path.strip(), float(value)
    except ValueError:
        raise MonteCarloError(f"{flag} {item!r}: expected PATH=VALUE, e.g. vehicle.cg_from_nozzle_fraction=0.443") from None
