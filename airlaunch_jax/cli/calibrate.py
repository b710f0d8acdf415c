"""`airlaunch calibrate`: the model's unknowns from observed drops, with their posterior."""
import sys

from .common import load_scenario_arg


def add_parser(subparsers):
    """Register `calibrate` and its handler."""
    cp = subparsers.add_parser("calibrate", help="calibrate fields to observed drops: posterior and identifiability")
    cp.add_argument("experiments", metavar="EXPERIMENTS.toml", help="the observed drops (series and statements)")
    cp.add_argument("--priors", metavar="PRIORS.toml", required=True,
                    help="priors of the fields to calibrate, in the dispersions format")
    cp.add_argument("--scenario", metavar="S.toml", default=None,
                    help="base scenario (default: the built-in default scenario)")
    cp.add_argument("--max-steps", type=int, default=40, help="largest number of solver steps (default 40)")
    cp.add_argument("--draws", type=int, default=64,
                    help="posterior draws flown for the predictive band (default 64)")
    cp.add_argument("--method", choices=("laplace", "importance"), default="laplace",
                    help="the posterior: Laplace's normal at the mode (default), or prior draws weighted by "
                         "the likelihood (for interval statements and other far-from-normal posteriors)")
    cp.add_argument("--prior-draws", type=int, default=4096, help="prior draws for --method importance (default 4096)")
    cp.add_argument("--seed", type=int, default=0, help="seed of the prior draws and posterior draws (default 0)")
    cp.add_argument("--out", metavar="DIR", default="results/calibration", help="output folder")
    cp.set_defaults(func=cmd_calibrate)
    return cp


def cmd_calibrate(args):
    from .. import ScenarioError
    from ..calibration.experiments import load_experiments
    from ..calibration.fit import calibrate
    from ..calibration.report import write
    from ..model.dispersions import load_dispersions

    try:
        scenario = load_scenario_arg(args.scenario)
        priors = load_dispersions(args.priors, scenario)
        experiments = load_experiments(args.experiments, scenario)
        n_obs = sum(e.count() for e in experiments)
        print(f"calibrating {', '.join(priors.paths)} to {len(experiments)} experiment(s), {n_obs} "
              f"observations, from {args.scenario or 'the built-in default scenario'} ...", flush=True)
        cal = calibrate(scenario, priors, experiments, max_steps=args.max_steps, method=args.method,
                        n_draws=args.prior_draws, seed=args.seed)
    except (ScenarioError, ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"\n{'converged' if cal.converged else 'NOT converged (' + cal.message + ')'} after {cal.steps} "
          f"steps, {cal.seconds:.1f} s\n")
    print("prior to posterior:\n" + cal.table() + "\n")
    print("what the data identify:\n" + cal.information_table() + "\n")
    print(f"flying {args.draws} posterior draws for the predictive band ...", flush=True)
    for path in write(cal, scenario, args.out, n_draws=args.draws, seed=args.seed):
        print(f"wrote {path}")
    return 0 if cal.converged else 1
