"""`airlaunch export-mjcf`: write the hold and the vehicle on its cradle as a MuJoCo (MJCF) model."""
import os
import sys

from .common import load_scenario_arg


def add_parser(subparsers):
    """Register `export-mjcf` and its handler."""
    export = subparsers.add_parser("export-mjcf",
                                   help="write the hold and the vehicle on its cradle as a MuJoCo (MJCF) model")
    export.add_argument("--scenario", metavar="FILE.toml", default=None,
                        help="scenario file (default: the built-in default scenario)")
    export.add_argument("--out", metavar="FILE.xml", default="scene.xml",
                        help="output file (default: scene.xml)")
    export.set_defaults(func=cmd_export_mjcf)
    return export


def cmd_export_mjcf(args):
    from .. import ScenarioError, to_mjcf, validate

    try:
        scenario = load_scenario_arg(args.scenario)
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
