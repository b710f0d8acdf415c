"""The extraction as a 2-D side-view animation (matplotlib), needing no OpenGL.

Presentation only: takes a finished `Trajectory` and its scenario and writes an animated
GIF (matplotlib's Pillow writer; Pillow comes with matplotlib) or, when the file name ends
in .mp4 and an ffmpeg is found, an MP4. Drawn in the world (horizon) axes seen from the
left, origin on the sill, so the carrier's floor is tilted up by its pitch: the hold (floor,
sill, ceiling), the vehicle's outline with its cradle, the riser and the canopy with its
lines. Two panels at one scale: the hold, fixed; and a window that follows the vehicle and
its parachute as they fall away.
"""
import math

import numpy as np
from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from . import render_poses as rp
from ..crosscheck.mjcf import CANOPY_DEPTH_RATIO, canopy_radius
from ..physics import vehicle_body

HOLD_VIEW_M = (-45.0, 30.0, -35.0, 12.0)   # fixed panel: x from, x to, z from, z to (world, m)
FOLLOW_HALF_WIDTH_M = 37.5                  # following panel, same scale as the hold panel
FOLLOW_HALF_HEIGHT_M = 23.5


def _f(x):
    return float(np.asarray(x))


def vehicle_outline(vehicle):
    """Body-frame (x, z) outline of the vehicle in its plane of symmetry, closed, and the
    cradle's rail line, for drawing."""
    r = _f(vehicle_body.radius(vehicle))
    x_n, x_tip = _f(vehicle_body.nozzle_x(vehicle)), _f(vehicle_body.nose_x(vehicle))
    x_cone = x_tip - _f(vehicle.nose_length_m)
    body = np.array([(x_n, -r), (x_cone, -r), (x_tip, 0.0), (x_cone, r), (x_n, r), (x_n, -r)])
    x_aft, x_fwd, _, z_rail = (_f(a) for a in vehicle_body.rail_ends(vehicle))
    cradle = np.array([(x_aft, -r), (x_aft, z_rail), (x_fwd, z_rail), (x_fwd, -r)])
    return body, cradle


def _canopy_outline(radius):
    """Canopy-frame (x, z) dome: rim at x = 0, crown behind it (x < 0)."""
    a = np.linspace(-0.5 * math.pi, 0.5 * math.pi, 25)
    return np.stack([-CANOPY_DEPTH_RATIO * radius * np.cos(a), radius * np.sin(a)], axis=-1)


def _to_world_xz(points_c, to_world):
    return (points_c @ to_world.T)[..., [0, 2]]


def _hold_lines(hold):
    """Carrier-frame (x, z) polylines of the floor's top and underside, and the ceiling."""
    end = _f(hold.floor_length_m) + _f(hold.ramp_length_m)
    r = _f(hold.sill_radius_m)
    floor = np.array([(end, 0.0), (0.0, 0.0)])
    under = np.array([(0.0, -2.0 * r), (end, -2.0 * r)])
    aft = _f(hold.ceiling_aft_x_m)
    ceiling = np.array([(max(aft, 0.0), _f(hold.ceiling_height_m)), (end, _f(hold.ceiling_height_m))])
    return floor, under, ceiling if end > aft else None


def _xz3(p2):
    """Lift (x, z) pairs to carrier 3-vectors (y = 0)."""
    return np.stack([p2[:, 0], np.zeros(len(p2)), p2[:, 1]], axis=-1)


def _build(trajectory, scenario, fps, width_px, height_px, dpi, title):
    """The figure, a function drawing frame i, and the frames' poses."""
    to_world = rp.carrier_to_world(_f(scenario.carrier.pitch_deg))
    idx = rp.frame_indices(trajectory, fps)
    ps = rp.poses(trajectory, scenario, idx)
    body_b, cradle_b = vehicle_outline(scenario.vehicle)
    lift = lambda p: np.stack([p[:, 0], np.zeros(len(p)), p[:, 1]], axis=-1)
    body_b3, cradle_b3 = lift(body_b), lift(cradle_b)
    dome_b3 = lift(_canopy_outline(canopy_radius(scenario.chute))) if ps.has_canopy else None

    fig = Figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    axes = [fig.add_axes((0.06, 0.1, 0.43, 0.78)), fig.add_axes((0.55, 0.1, 0.43, 0.78))]
    fig.suptitle(title, fontsize=9)
    floor, under, ceiling = _hold_lines(scenario.hold)
    artists = []
    for ax, name in zip(axes, ("the hold (fixed)", "following the vehicle")):
        ax.set_aspect("equal")
        ax.set_title(name, fontsize=8)
        ax.tick_params(labelsize=6)
        ax.set_xlabel("x forward (m)", fontsize=7)
        for line in (floor, under) + ((ceiling,) if ceiling is not None else ()):
            xz = _to_world_xz(_xz3(line), to_world)
            ax.plot(xz[:, 0], xz[:, 1], color="0.4", lw=1.5)
        sill = _to_world_xz(np.array([0.0, 0.0, -_f(scenario.hold.sill_radius_m)]), to_world)
        ax.add_patch(Circle(tuple(sill), _f(scenario.hold.sill_radius_m), color="tab:orange"))
        body, = ax.fill([], [], color="0.85", ec="k", lw=0.8)
        cradle, = ax.plot([], [], color="0.25", lw=1.0)
        riser, = ax.plot([], [], color="goldenrod", lw=0.8)
        dome, = ax.plot([], [], color="tab:orange", lw=1.5)
        lines, = ax.plot([], [], color="0.6", lw=0.4)
        artists.append((body, cradle, riser, dome, lines))
    axes[0].set_xlim(HOLD_VIEW_M[0], HOLD_VIEW_M[1])
    axes[0].set_ylim(HOLD_VIEW_M[2], HOLD_VIEW_M[3])
    axes[0].set_ylabel("z up (m)", fontsize=7)
    label = fig.text(0.5, 0.01, "", ha="center", fontsize=8)
    rot = rp.rotations(ps.vehicle_quaternion)
    rot_c = rp.rotations(ps.canopy_quaternion)

    def draw(i):
        out = []
        b = _to_world_xz(ps.vehicle_position_m[i] + body_b3 @ rot[i].T, to_world)
        c = _to_world_xz(ps.vehicle_position_m[i] + cradle_b3 @ rot[i].T, to_world)
        cg = _to_world_xz(ps.vehicle_position_m[i], to_world)
        centre = cg
        if ps.has_canopy:
            d = _to_world_xz(ps.canopy_position_m[i] + dome_b3 @ rot_c[i].T, to_world)
            n = _to_world_xz(ps.nozzle_m[i], to_world)
            k = _to_world_xz(ps.confluence_m[i], to_world)
            rs = np.stack([n, k])
            ls = np.stack([d[0], k, d[-1]])
            centre = 0.5 * (cg + _to_world_xz(ps.canopy_position_m[i], to_world))
        for body, cradle, riser, dome, lines in artists:
            body.set_xy(b)
            cradle.set_data(c[:, 0], c[:, 1])
            if ps.has_canopy:
                riser.set_data(rs[:, 0], rs[:, 1])
                dome.set_data(d[:, 0], d[:, 1])
                lines.set_data(ls[:, 0], ls[:, 1])
            out += [body, cradle, riser, dome, lines]
        axes[1].set_xlim(centre[0] - FOLLOW_HALF_WIDTH_M, centre[0] + FOLLOW_HALF_WIDTH_M)
        axes[1].set_ylim(centre[1] - FOLLOW_HALF_HEIGHT_M, centre[1] + FOLLOW_HALF_HEIGHT_M)
        label.set_text(f"t = {ps.t_s[i]:5.2f} s    pitch {ps.pitch_deg[i]:6.1f} deg")
        return out + [label]
    return fig, draw, ps


def animate(trajectory, scenario, path, *, fps=10, width_px=640, height_px=300, dpi=80,
            title="Extraction, side view"):
    """Write the 2-D animation to `path` (.gif, or .mp4 with ffmpeg); returns the frame count."""
    fig, draw, ps = _build(trajectory, scenario, fps, width_px, height_px, dpi, title)
    anim = FuncAnimation(fig, draw, frames=len(ps.t_s), blit=False)
    if str(path).lower().endswith(".mp4"):
        writer = FFMpegWriter(fps=fps)
    else:
        writer = PillowWriter(fps=fps)
    anim.save(str(path), writer=writer, dpi=dpi)
    return len(ps.t_s)


def still(trajectory, scenario, path, t_s, *, fps=10, width_px=640, height_px=300, dpi=80,
          title="Extraction, side view"):
    """One frame of the animation, the one nearest `t_s`, as a PNG."""
    fig, draw, ps = _build(trajectory, scenario, fps, width_px, height_px, dpi, title)
    draw(int(np.argmin(np.abs(ps.t_s - t_s))))
    fig.savefig(str(path), dpi=dpi)
