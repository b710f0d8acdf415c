"""`airlaunch study`: the source paper's studies 3.1-3.3 with their trends checked, and the
studies of its future work (the carrier's response, the parachute in the wake)."""
import os


def add_parser(subparsers):
    """Register `study` and its handler."""
    study = subparsers.add_parser("study", help="run the source paper's studies 3.1-3.3 (trends checked) and "
                                                "those of its future work")
    study.add_argument("--out", default="results", help="output folder (default: results)")
    study.add_argument("--only", choices=("all", "paper", "future"), default="all",
                       help="paper: studies 3.1-3.3; future: the carrier's motion, the parachute in the "
                            "wake, the riser with mass and propellant slosh (default: all)")
    study.set_defaults(func=cmd_study)
    return study


def cmd_study(args):
    say = lambda line: print(line, flush=True)
    if args.only in ("all", "future"):
        from ..studies.future import run_future_studies
        run_future_studies(out_dir=args.out, progress=say)
        for name in ("future_carrier_motion.md", "future_chute_wake.md", "future_riser_line.md", "future_slosh.md"):
            with open(os.path.join(args.out, name)) as f:
                print()
                print(f.read())
    if args.only == "future":
        print(f"figures and tables in {args.out}/")
        return 0
    from ..studies.paper import run_studies

    results = run_studies(out_dir=args.out, progress=say)
    with open(os.path.join(args.out, "study_trends.md")) as f:
        print()
        print(f.read())
    held = sum(h for _, h in results)
    print(f"{held} of {len(results)} sub-claims hold; figures and tables in {args.out}/")
    return 0
