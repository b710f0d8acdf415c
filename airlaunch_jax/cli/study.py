"""`airlaunch study`: run the source paper's studies 3.1-3.3 and check their trends."""
import os


def add_parser(subparsers):
    """Register `study` and its handler."""
    study = subparsers.add_parser("study", help="run the source paper's studies 3.1-3.3 and check trends")
    study.add_argument("--out", default="results", help="output folder (default: results)")
    study.set_defaults(func=cmd_study)
    return study


def cmd_study(args):
    from ..studies.paper import run_studies

    results = run_studies(out_dir=args.out, progress=lambda line: print(line, flush=True))
    with open(os.path.join(args.out, "study_trends.md")) as f:
        print()
        print(f.read())
    held = sum(h for _, h in results)
    print(f"{held} of {len(results)} sub-claims hold; figures and tables in {args.out}/")
    return 0
