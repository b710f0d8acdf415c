"""`airlaunch wake-cfd`: OpenFOAM RANS of the carrier's wake at several pitch angles, written as the wake dataset."""
import sys


def add_parser(subparsers):
    """Register `wake-cfd` and its handler."""
    wk = subparsers.add_parser("wake-cfd", help="OpenFOAM RANS of the carrier's wake at several pitch angles; "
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
    wk.set_defaults(func=cmd_wake_cfd)
    return wk


def cmd_wake_cfd(args):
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
