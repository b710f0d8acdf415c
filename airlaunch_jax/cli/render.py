"""`airlaunch render`: the extraction as a 2-D side-view GIF (matplotlib) and a 3-D MP4 (MuJoCo renderer)."""
import argparse
import os
import sys

from .common import load_scenario_arg


def _size(text):
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected WIDTHxHEIGHT in pixels, e.g. 640x300") from None
    if w < 16 or h < 16:
        raise argparse.ArgumentTypeError(f"{text!r}: at least 16x16 pixels")
    return w, h


def add_parser(subparsers):
    """Register `render` and its handler."""
    rd = subparsers.add_parser("render",
                               help="the extraction as a 2-D side-view GIF and a 3-D MP4 (MuJoCo renderer)")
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
    rd.set_defaults(func=cmd_render)
    return rd


def cmd_render(args):
    """The extraction in pictures: a 2-D side view (matplotlib) and a 3-D video (MuJoCo)."""
    from .. import ScenarioError, metrics, simulate, validate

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
        scenario = load_scenario_arg(args.scenario)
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
