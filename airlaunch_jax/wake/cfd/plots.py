"""Figures of the wake dataset: side slices of the speed ratio with the hold's outline."""
import numpy as np


def _outline(ax, geometry):
    g = geometry
    xb = g["ramp_length_m"] + g["floor_length_m"]
    kw = dict(color="w", lw=1.0)
    ax.plot([0.0, xb], [0.0, 0.0], **kw)                                   # floor and ramp
    ax.plot([-g["tail_length_m"], xb], [g["ceiling_height_m"]] * 2, **kw)  # ceiling, door
    ax.plot([xb, xb], [0.0, g["ceiling_height_m"]], **kw)                  # forward bulkhead


def _slice(ax, ds, i, j=0, vmax=1.2):
    s = ds.speed_ratio[i, :, j, :]
    m = ax.pcolormesh(ds.x_m, ds.z_m, np.ma.masked_invalid(s).T, shading="nearest",
                      vmin=0.0, vmax=vmax, cmap="viridis")
    _outline(ax, ds.metadata["geometry"])
    ax.set_aspect("equal")
    ax.set_facecolor("0.55")      # masked (solid) points show grey
    return m


def plot_side_slice(ds, pitch_deg, path, y_index=0):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    i = int(np.argmin(np.abs(ds.pitch_deg - pitch_deg)))
    fig, axes = plt.subplots(2, 1, figsize=(10, 8), gridspec_kw=dict(height_ratios=[2.2, 1]),
                             constrained_layout=True)
    m = _slice(axes[0], ds, i, y_index)
    axes[0].set_title(f"|U|/V at y = {ds.y_m[y_index]:g} m, carrier pitch {ds.pitch_deg[i]:g} deg "
                      "(carrier axes; grey: solid)")
    axes[0].set_xlabel("x (m, forward from the sill)")
    axes[0].set_ylabel("z (m, up from the floor)")
    _slice(axes[1], ds, i, y_index)
    axes[1].set_xlim(-15, 27.5)
    axes[1].set_ylim(-6, 8)
    axes[1].set_title("close-up: hold and sill")
    axes[1].set_xlabel("x (m)")
    axes[1].set_ylabel("z (m)")
    fig.colorbar(m, ax=axes, label="|U| / V", shrink=0.8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_overview(ds, path, y_index=0):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    n = len(ds.pitch_deg)
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.3 * n), sharex=True, constrained_layout=True)
    axes = np.atleast_1d(axes)
    for i, ax in enumerate(axes):
        m = _slice(ax, ds, i, y_index)
        ax.set_xlim(-40, 27.5)
        ax.set_ylim(-12, 8)
        ax.set_ylabel("z (m)")
        ax.set_title(f"pitch {ds.pitch_deg[i]:g} deg", fontsize=9)
    axes[-1].set_xlabel("x (m, forward from the sill)")
    fig.suptitle(f"|U|/V on the symmetry plane (y = {ds.y_m[y_index]:g} m)")
    fig.colorbar(m, ax=list(axes), label="|U| / V", shrink=0.6)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
