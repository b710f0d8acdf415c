"""Figures of extraction runs: a study's cases side by side, and one run in detail.

Presentation only: these functions take finished trajectories (and the scenario, for the
hold outline) and write PNG files. They build `matplotlib.figure.Figure` objects directly
and render them with the Agg canvas, so they need no display, leave pyplot's global state
alone and work the same in scripts, tests and notebooks.
"""
import math

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..model.scenario import Hold, Vehicle
from ..montecarlo.criteria import IGNITION_WINDOW_DEG
from ..sim.metrics import metrics as _metrics

CLEARANCE_YLIM_M = (-0.5, 5.0)       # the gap grows without bound once the vehicle is out
DPI = 120

# (trajectory field, axis label, scale applied to the stored SI value)
_TIME_PANELS = (
    ("pitch_deg", "vehicle pitch angle (deg)", 1.0),
    ("pitch_rate_dps", "pitch rate (deg/s)", 1.0),
    ("pallet_distance_m", "pallet distance (m)", 1.0),
    ("separation_m", "vehicle-carrier distance (m)", 1.0),
    ("ceiling_clearance_m", "ceiling clearance (m)", 1.0),
)
_TENSION_PANEL = ("riser_tension_n", "riser tension (kN)", 1.0e-3)


def _np(x):
    return np.asarray(x, dtype=float)


def _scalar(x):
    return float(np.asarray(x))


def _flag(x):
    return bool(np.asarray(x))


def _save(fig, path):
    FigureCanvasAgg(fig)
    fig.savefig(str(path), dpi=DPI)


def _decorate(ax, field):
    """Panel furniture that does not depend on the cases: ignition band, strike line."""
    if field == "pitch_deg":
        lo, hi = IGNITION_WINDOW_DEG
        ax.axhspan(lo, hi, color="tab:green", alpha=0.15, lw=0, label="ignition window")
        ax.text(0.01, 0.5 * (lo + hi), "ignition window", transform=ax.get_yaxis_transform(),
                va="center", ha="left", fontsize=8, color="darkgreen")
    elif field == "ceiling_clearance_m":
        ax.axhline(0.0, color="k", ls="--", lw=1.0, label="strike (clearance 0)")
        ax.set_ylim(*CLEARANCE_YLIM_M)
    ax.set_xlabel("time (s)")
    ax.grid(True, alpha=0.3)


def _ignition_marker(ax, m, color):
    """Star at the first pitch peak after exit; a cross at the end of the span if none."""
    if not _flag(m.finite):
        return
    found = _flag(m.ignition_found)
    ax.plot(_scalar(m.ignition_time_s), _scalar(m.ignition_pitch_deg),
            marker="*" if found else "X", ms=13 if found else 9, color=color, mec="k",
            mew=0.7, ls="none", zorder=5)


def _summary_line(label, m):
    if not _flag(m.finite):
        return f"{label}: run went non-finite"
    ign = "peak" if _flag(m.ignition_found) else "end of span, no peak"
    return (f"{label}: exit {_scalar(m.exit_time_s):.2f} s, "
            f"max pitch {_scalar(m.max_pitch_deg):.1f} deg, "
            f"max rate {_scalar(m.max_pitch_rate_dps):.1f} deg/s\n"
            f"    ignition ({ign}) {_scalar(m.ignition_pitch_deg):.1f} deg at "
            f"{_scalar(m.ignition_time_s):.2f} s, alt {_scalar(m.ignition_altitude_m):.0f} m, "
            f"min clearance {_scalar(m.min_ceiling_clearance_m):.2f} m")


def plot_study(title, labelled_trajectories, path, return_figure=False):
    """One figure comparing the cases of a study, like the source paper's Figs. 7-18.

    title: figure title. labelled_trajectories: sequence of (label, Trajectory).
    path: the PNG to write. Panels: pitch angle (deg, with the 75-90 deg ignition window
    and each case's ignition point), pitch rate (deg/s), pallet distance (m),
    vehicle-carrier distance (m) and ceiling clearance (m, clipped; dashed line = strike)
    against time (s). The sixth panel holds the legend and each case's key metrics.
    Returns the path; with return_figure=True, the `Figure` written there instead.
    """
    cases = list(labelled_trajectories)
    fig = Figure(figsize=(12.5, 11.5), layout="constrained")
    axes = fig.subplots(3, 2).ravel()
    colors = [f"C{i}" for i in range(len(cases))]
    summaries = []
    for (label, traj), color in zip(cases, colors):
        t = _np(traj.t_s)
        for ax, (field, _, scale) in zip(axes, _TIME_PANELS):
            ax.plot(t, _np(getattr(traj, field)) * scale, color=color, lw=1.6, label=label)
        m = _metrics(traj)
        _ignition_marker(axes[0], m, color)
        summaries.append(_summary_line(label, m))
    for ax, (field, ylabel, _) in zip(axes, _TIME_PANELS):
        ax.set_ylabel(ylabel)
        _decorate(ax, field)

    key = axes[5]
    key.axis("off")
    handles = [Line2D([], [], color=c, lw=2, label=label) for (label, _), c in zip(cases, colors)]
    handles += [
        Line2D([], [], marker="*", ms=12, color="0.6", mec="k", ls="none",
               label="ignition point (first pitch peak after exit)"),
        Line2D([], [], marker="X", ms=8, color="0.6", mec="k", ls="none",
               label="no peak: pitch at end of span"),
        Line2D([], [], color="tab:green", alpha=0.35, lw=8, label="ignition window 75-90 deg"),
        Line2D([], [], color="k", ls="--", lw=1, label="ceiling strike (clearance 0)"),
    ]
    key.legend(handles=handles, loc="upper left", frameon=False, fontsize=9)
    key.text(0.0, 0.38, "\n".join(summaries), transform=key.transAxes, va="top", ha="left",
             fontsize=7, family="monospace")
    fig.suptitle(title, fontsize=13)
    _save(fig, path)
    return fig if return_figure else path


def _body_axis_ends(traj, vehicle):
    """Carrier-frame nozzle and nose points of the body axis, each (n, 3)."""
    q = _np(traj.vehicle_quaternion)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    # first column of the body-to-carrier rotation matrix: the body x axis (toward the nose)
    axis = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)], axis=1)
    cg = _np(traj.vehicle_position_m)
    length = float(vehicle.length_m)
    aft = float(vehicle.cg_from_nozzle_fraction) * length
    return cg - aft * axis, cg + (length - aft) * axis


def _side_view(ax, traj, hold, vehicle, snapshot_every_s, t_max_s, norm, cmap):
    """x-z plane of the carrier axes: hold outline, CG path, body-axis snapshots, canopy."""
    end = float(hold.floor_length_m) + float(hold.ramp_length_m)
    ceiling_z = float(hold.ceiling_height_m)
    ax.plot([0.0, end], [0.0, 0.0], color="k", lw=2.5, label="floor and ramp")
    ax.plot([float(hold.ceiling_aft_x_m), end], [ceiling_z, ceiling_z], color="0.35", lw=2.5,
            label="ceiling")
    ax.plot([0.0], [0.0], marker="o", color="k", ms=4)
    ax.annotate("sill", (0.0, 0.0), textcoords="offset points", xytext=(-4, -12), fontsize=8,
                ha="right")
    t = _np(traj.t_s)
    cg = _np(traj.vehicle_position_m)
    chute = _np(traj.chute_position_m)
    ax.plot(cg[:, 0], cg[:, 2], color="tab:blue", lw=1.2, label="vehicle CG")
    if np.any(np.isfinite(chute)):
        ax.plot(chute[:, 0], chute[:, 2], color="tab:orange", ls="--", lw=1.0, label="canopy")
    nozzle, nose = _body_axis_ends(traj, vehicle)
    step = max(1, int(round(snapshot_every_s / max(t[1] - t[0], 1e-9)))) if t.size > 1 else 1
    for i in range(0, t.size, step):
        if t[i] > t_max_s or not np.all(np.isfinite(nose[i])):
            continue
        ax.plot([nozzle[i, 0], nose[i, 0]], [nozzle[i, 2], nose[i, 2]], color=cmap(norm(t[i])),
                lw=2.0, alpha=0.85, solid_capstyle="round")
        ax.plot(nozzle[i, 0], nozzle[i, 2], marker="o", ms=2.5, color=cmap(norm(t[i])))
    ax.set_xlabel("x, forward along the floor (m)")
    ax.set_ylabel("z, normal to the floor (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)


def plot_trajectory(traj, scenario, path, return_figure=False):
    """One run in detail: the study panels plus riser tension, and two side views.

    traj: a Trajectory. scenario: the Scenario it came from (for the hold outline and the
    vehicle length; None uses the default hold and vehicle). path: the PNG to write.
    Side views are in carrier axes (origin on the sill, x forward along the floor, z up
    from it); the body axis is drawn every 0.5 s near the hold and every 1 s overall,
    coloured by time, with a dot at the nozzle end.
    Returns the path; with return_figure=True, the `Figure` written there instead.
    """
    hold = scenario.hold if scenario is not None else Hold()
    vehicle = scenario.vehicle if scenario is not None else Vehicle()
    m = _metrics(traj)
    fig = Figure(figsize=(12.5, 16.5), layout="constrained")
    axes = fig.subplots(4, 2)
    flat = axes.ravel()
    t = _np(traj.t_s)
    for ax, (field, ylabel, scale) in zip(flat, _TIME_PANELS + (_TENSION_PANEL,)):
        ax.plot(t, _np(getattr(traj, field)) * scale, color="tab:blue", lw=1.6)
        ax.set_ylabel(ylabel)
        _decorate(ax, field)
    _ignition_marker(flat[0], m, "tab:blue")
    if _flag(m.finite) and math.isfinite(_scalar(m.exit_time_s)):
        for ax in flat[:6]:
            ax.axvline(_scalar(m.exit_time_s), color="tab:red", ls=":", lw=1.0)
        flat[2].text(_scalar(m.exit_time_s), 0.02, " exit", color="tab:red", fontsize=8,
                     transform=flat[2].get_xaxis_transform())

    t_end = float(t[-1]) if t.size else 1.0
    norm = Normalize(0.0, max(t_end, 1e-9))
    cmap = _colormap("viridis")
    close, full = axes[3]
    _side_view(close, traj, hold, vehicle, 0.5, t_end, norm, cmap)
    end = float(hold.floor_length_m) + float(hold.ramp_length_m)
    close.set_xlim(-30.0, end + 3.0)
    close.set_ylim(-20.0, float(hold.ceiling_height_m) + 6.0)
    close.set_aspect("equal", adjustable="box")
    close.set_title("side view near the hold (body axis every 0.5 s)", fontsize=10)
    close.legend(loc="upper left", fontsize=8)
    _side_view(full, traj, hold, vehicle, 1.0, t_end, norm, cmap)
    full.set_title("side view, whole run (body axis every 1 s)", fontsize=10)
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=full, label="time (s)", shrink=0.8)

    title = "extraction run: " + _summary_line("", m).lstrip(": ").replace("\n    ", "; ")
    if not _flag(m.finite):
        title = "extraction run went NON-FINITE (all samples NaN)"
    fig.suptitle(title, fontsize=10)
    _save(fig, path)
    return fig if return_figure else path


def _colormap(name):
    try:
        from matplotlib import colormaps
        return colormaps[name]
    except ImportError:   # matplotlib < 3.5
        from matplotlib import cm
        return cm.get_cmap(name)


def plot_loss_map(x_grid, y_grid, loss_grid, pitch_grid, labels, path, *, window_deg=IGNITION_WINDOW_DEG,
                  history=None, optimum=None, grid_best=None, title=""):
    """Contour map of the loss over two design variables, the ignition window's edges (the
    ignition pitch's 75 and 90 deg contours) and the optimiser's path."""
    fig = Figure(figsize=(8.0, 6.2))
    ax = fig.add_subplot(1, 1, 1)
    X, Y = np.meshgrid(_np(x_grid), _np(y_grid), indexing="ij")
    L = np.log10(np.maximum(_np(loss_grid), 1e-4))
    cs = ax.contourf(X, Y, L, levels=30, cmap="viridis")
    fig.colorbar(cs, ax=ax, label="log10 loss")
    P = _np(pitch_grid)
    if np.isfinite(P).any() and np.nanmin(P) < window_deg[1] and np.nanmax(P) > window_deg[0]:
        edges = ax.contour(X, Y, P, levels=list(window_deg), colors="white", linestyles=["--", "-"],
                           linewidths=1.5)
        ax.clabel(edges, fmt=lambda v: f"{v:g} deg", fontsize=8)
    handles = [Line2D([], [], color="white", ls="--", label=f"ignition pitch {window_deg[0]:g} deg"),
               Line2D([], [], color="white", ls="-", label=f"ignition pitch {window_deg[1]:g} deg")]
    if history:
        hx = [h[0] for h in history]
        hy = [h[1] for h in history]
        ax.plot(hx, hy, "-o", color="tab:red", ms=3, lw=1.2)
        ax.plot(hx[:1], hy[:1], "s", color="tab:red", ms=7)
        handles.append(Line2D([], [], color="tab:red", marker="o", ms=3, label="optimiser path (start: square)"))
    if optimum is not None:
        ax.plot([optimum[0]], [optimum[1]], "*", color="gold", ms=16, mec="k")
        handles.append(Line2D([], [], color="gold", marker="*", ls="", ms=12, mec="k", label="optimum"))
    if grid_best is not None:
        ax.plot([grid_best[0]], [grid_best[1]], "x", color="k", ms=10, mew=2)
        handles.append(Line2D([], [], color="k", marker="x", ls="", ms=8, mew=2, label="best grid cell"))
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.legend(handles=handles, loc="upper right", fontsize=8, framealpha=0.8)
    ax.set_title(title or "loss over the design variables")
    _save(fig, path)
    return path
