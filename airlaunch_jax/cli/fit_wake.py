"""`airlaunch fit-wake`: fit a smooth wake field to a flow-field table (CSV or the CFD dataset)."""
import os
import sys


def add_parser(subparsers):
    """Register `fit-wake` and its handler."""
    fw = subparsers.add_parser("fit-wake",
                               help="fit a smooth wake field to a flow-field table (CSV or the CFD dataset)")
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
    fw.set_defaults(func=cmd_fit_wake)
    return fw


def cmd_fit_wake(args):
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
    return 0
