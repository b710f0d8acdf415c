"""Figures of a Monte Carlo run: metric histograms, pitch against clearance, the vehicle's
position at ignition with its dispersion ellipses, and the convergence of the success rate.

Presentation only: the functions take plain numpy arrays (one entry per sample) and write
PNG files, so they can be tested without simulating. Like `plotting.py` they build
`matplotlib.figure.Figure` objects directly and render them with the Agg canvas: no display,
no pyplot global state. The two pure helpers, `wilson_interval` and `covariance_ellipse`,
hold the statistics the figures draw.
"""
import math
import os

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Ellipse, Patch

from ..montecarlo.criteria import IGNITION_WINDOW_DEG
from ..montecarlo.intervals import convergence_points, wilson_interval
from ..sim.metrics import NAMES

DPI = 120                            # same as plotting.DPI
SIGMAS = (1.0, 2.0, 3.0)             # dispersion ellipses drawn on the ignition-position plot

FILENAMES = ("mc_histograms.png", "mc_pitch_vs_clearance.png", "mc_ignition_position.png",
             "mc_convergence.png")
METRIC_NAMES = NAMES

SUCCESS_COLOR = "tab:blue"
FAILURE_COLOR = "tab:red"
WINDOW_COLOR = "tab:green"

# (metric, axis label, plot the absolute value)
_HIST_PANELS = (
    ("ignition_pitch_deg", "pitch at ignition (deg)", False),
    ("ignition_time_s", "ignition time (s)", False),
    ("max_pitch_rate_dps", "max pitch rate (deg/s)", False),
    ("min_ceiling_clearance_m", "min ceiling clearance (m)", False),
    ("ignition_separation_m", "CG-sill distance at ignition (m)", False),
    ("ignition_altitude_m", "CG altitude at ignition (m)", False),
    ("exit_time_s", "exit time (s)", False),
    ("ignition_pitch_rate_dps", "|pitch rate| at ignition (deg/s)", True),
)
_MAX_BINS = 60
_MAX_INPUT_LINES = 14


def covariance_ellipse(points, k_sigma):
    """The k-sigma dispersion ellipse of a 2-D scatter.

    points: (n, 2) array; rows with a non-finite entry are ignored, at least two finite rows
    are needed. k_sigma: scale. Returns (center (2,), semi_axes (2,), angle_rad): the sample
    mean, k * sqrt(eigenvalues) of the sample covariance (ddof = 1), major first, and the
    angle of the major axis from the first coordinate axis toward the second, in
    (-pi/2, pi/2]. For Gaussian data the 1, 2, 3 sigma ellipses hold about 39 %, 86 % and
    99 % of the points (a 2-D contour, not the 68/95/99.7 % of one dimension).
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"covariance_ellipse: points must have shape (n, 2), got {p.shape}")
    p = p[np.all(np.isfinite(p), axis=1)]
    if p.shape[0] < 2:
        raise ValueError("covariance_ellipse: need at least two finite points")
    center = p.mean(axis=0)
    d = p - center
    cov = d.T @ d / (p.shape[0] - 1)
    eigvals, eigvecs = np.linalg.eigh(cov)           # ascending
    eigvals = np.clip(eigvals[::-1], 0.0, None)
    major = eigvecs[:, -1]
    angle = math.atan2(major[1], major[0])
    if angle <= -math.pi / 2:
        angle += math.pi
    elif angle > math.pi / 2:
        angle -= math.pi
    return center, float(k_sigma) * np.sqrt(eigvals), angle


def sill_offsets(separation_m, altitude_m, carrier_altitude_m):
    """The CG's position relative to the sill from its distance to it and its altitude.

    below = carrier_altitude_m - altitude_m (m, positive = below the sill, which flies at
    the carrier altitude); behind = sqrt(max(separation^2 - below^2, 0)) (m, unsigned).
    Returns (behind, below, clamped), clamped marking samples whose |below| exceeded the
    separation (beyond rounding), where behind was set to 0. NaN in, NaN out.
    """
    sep = np.asarray(separation_m, dtype=float)
    below = np.asarray(carrier_altitude_m, dtype=float) - np.asarray(altitude_m, dtype=float)
    with np.errstate(invalid="ignore"):
        gap = sep * sep - below * below
        behind = np.sqrt(np.maximum(gap, 0.0))
        clamped = gap < -1e-9 * np.maximum(sep * sep, 1.0)
    behind = np.where(np.isfinite(gap), behind, np.nan)
    return behind, below, clamped


# ----------------------------------------------------------------------------- helpers

def _save(fig, path):
    FigureCanvasAgg(fig)
    fig.savefig(str(path), dpi=DPI)


def _column(metrics, name, n):
    a = np.asarray(metrics[name], dtype=float).reshape(-1)
    if a.shape != (n,):
        raise ValueError(f"metrics[{name!r}] has {a.size} entries, success has {n}")
    return a


def _flags(metrics, name, n, default):
    if name not in metrics:
        return np.full(n, default)
    a = np.asarray(metrics[name]).reshape(-1).astype(bool)
    if a.shape != (n,):
        raise ValueError(f"metrics[{name!r}] has {a.size} entries, success has {n}")
    return a


def _bins(values):
    """Common bin edges of the finite values; a flat or single-valued set gets a unit bin."""
    lo, hi = float(values.min()), float(values.max())
    if not hi > lo:
        pad = max(0.5, 0.05 * abs(lo))
        return np.linspace(lo - pad, hi + pad, 6)
    edges = np.histogram_bin_edges(values, bins="auto")
    if edges.size - 1 > _MAX_BINS:
        edges = np.linspace(lo, hi, _MAX_BINS + 1)
    return edges


def _corner(ax, text, loc="upper right"):
    x, ha = (0.98, "right") if loc.endswith("right") else (0.02, "left")
    y, va = (0.97, "top") if loc.startswith("upper") else (0.03, "bottom")
    ax.text(x, y, text, transform=ax.transAxes, ha=ha, va=va, fontsize=7.5,
            bbox=dict(boxstyle="round,pad=0.25", fc="white", ec="0.7", alpha=0.85))


def _marker_style(count):
    return (14.0, 0.85) if count <= 300 else (5.0, 0.5) if count <= 5000 else (2.0, 0.3)


def _window_label(window):
    return f"ignition window {window[0]:g}-{window[1]:g} deg"


def _margin_lines(ax, margin, vertical=True):
    """Strike line at clearance 0 and, when different, the required margin."""
    line = ax.axvline if vertical else ax.axhline
    line(0.0, color="k", ls="--", lw=1.0,
         label="strike (clearance 0)" if margin != 0.0 else "margin = strike (clearance 0)")
    if margin != 0.0:
        line(margin, color="tab:purple", ls=":", lw=1.4, label=f"clearance margin {margin:g} m")


def _fmt(x):
    if not math.isfinite(x):
        return "nan"
    mag = abs(x)
    if mag and (mag < 1e-2 or mag >= 1e7):
        return f"{x:.3g}"
    return f"{x:.1f}" if mag >= 1e3 else f"{x:.4g}"


def _title(title, what):
    return f"{title}: {what}" if title else what


# ----------------------------------------------------------------------------- figures

def _histograms(m, success, finite, found, inputs, window, margin, carrier_alt, title, path):
    n = success.size
    fig = Figure(figsize=(14.0, 11.0), layout="constrained")
    axes = fig.subplots(3, 3).ravel()
    for ax, (name, label, absolute) in zip(axes, _HIST_PANELS):
        v = np.abs(m[name]) if absolute else m[name]
        ok = np.isfinite(v)
        excluded = int(n - ok.sum())
        note = [f"NaN excluded: {excluded} of {n}"]
        if name.startswith("ignition_") and np.any(ok & ~found):
            note.append(f"no pitch peak (end-of-span value): {int(np.sum(ok & ~found))}")
        if ok.any():
            edges = _bins(v[ok])
            ax.hist([v[ok & success], v[ok & ~success]], bins=edges, stacked=True,
                    color=[SUCCESS_COLOR, FAILURE_COLOR], edgecolor="white", linewidth=0.4)
            vals = v[ok]
            note.append(f"median {_fmt(float(np.median(vals)))}, "
                        f"5-95 % [{_fmt(float(np.percentile(vals, 5)))}, "
                        f"{_fmt(float(np.percentile(vals, 95)))}]")
        else:
            ax.text(0.5, 0.5, "no finite values", transform=ax.transAxes, ha="center",
                    va="center", fontsize=11, color="0.4")
        if name == "ignition_pitch_deg":
            ax.axvspan(window[0], window[1], color=WINDOW_COLOR, alpha=0.15, lw=0,
                       label=_window_label(window))
            ax.legend(loc="upper left", fontsize=7.5)
        elif name == "min_ceiling_clearance_m":
            _margin_lines(ax, margin)
            ax.legend(loc="upper left", fontsize=7.5)
        elif name == "ignition_altitude_m" and carrier_alt is not None:
            note.append(f"sill (carrier) altitude {_fmt(carrier_alt)}")
        _corner(ax, "\n".join(note))
        ax.set_ylim(0.0, max(ax.get_ylim()[1], 1.0) * (1.0 + 0.09 * (len(note) + 1)))
        ax.set_xlabel(label)
        ax.set_ylabel("samples")
        ax.grid(True, alpha=0.3)

    key = axes[8]
    key.axis("off")
    k = int(success.sum())
    handles = [Patch(color=SUCCESS_COLOR, label=f"success ({k})"),
               Patch(color=FAILURE_COLOR, label=f"failure ({n - k})")]
    key.legend(handles=handles, loc="upper left", frameon=False, fontsize=9,
               title="stacked", title_fontsize=9, alignment="left")
    lo, hi = wilson_interval(k, n)
    lines = [f"samples: {n}",
             f"success: {k} ({100.0 * k / n:.1f} %), 95 % Wilson [{100 * lo:.1f}, {100 * hi:.1f}] %",
             f"non-finite runs: {int(np.sum(~finite))}",
             f"no pitch peak (finite runs): {int(np.sum(finite & ~found))}", ""]
    lines += _input_lines(inputs)
    key.text(0.0, 0.72, "\n".join(lines), transform=key.transAxes, va="top", ha="left",
             fontsize=7, family="monospace")
    fig.suptitle(_title(title, f"Monte Carlo metrics, {n} sample{'' if n == 1 else 's'} "
                               "(successes and failures stacked)"), fontsize=12)
    _save(fig, path)


def _input_lines(inputs):
    if not inputs:
        return ["no sampled inputs"]
    lines = ["sampled inputs: mean, sd, [min, max]"]
    names = sorted(inputs)
    for name in names[:_MAX_INPUT_LINES]:
        a = np.asarray(inputs[name], dtype=float).reshape(-1)
        a = a[np.isfinite(a)]
        if a.size == 0:
            lines.append(f" {name}: no finite values")
            continue
        sd = float(a.std(ddof=1)) if a.size > 1 else 0.0
        lines.append(f" {name}: {_fmt(float(a.mean()))}, {_fmt(sd)}, "
                     f"[{_fmt(float(a.min()))}, {_fmt(float(a.max()))}]")
    if len(names) > _MAX_INPUT_LINES:
        lines.append(f" ... and {len(names) - _MAX_INPUT_LINES} more")
    return lines


MAX_SCATTER = 20_000     # points drawn per class; counts in the legend are of all samples


def _thin(mask, limit=MAX_SCATTER):
    """The mask with at most `limit` of its True entries kept, evenly spaced (deterministic),
    so that a million-sample figure costs what a twenty-thousand-sample one does."""
    idx = np.flatnonzero(mask)
    if idx.size <= limit:
        return mask
    out = np.zeros_like(mask)
    out[idx[np.linspace(0, idx.size - 1, limit).astype(int)]] = True
    return out


def _scatter_by_success(ax, x, y, success, marker_of=None):
    """Scatter coloured by success (at most MAX_SCATTER points of each class drawn); returns
    legend handles with the counts of all samples."""
    ok = np.isfinite(x) & np.isfinite(y)
    size, alpha = _marker_style(int(ok.sum()))
    handles = []
    for mask, color, label in ((success, SUCCESS_COLOR, "success"),
                               (~success, FAILURE_COLOR, "failure")):
        sel = ok & mask
        drawn = _thin(sel)
        if marker_of is None:
            ax.scatter(x[drawn], y[drawn], s=size, c=color, alpha=alpha, lw=0, zorder=3)
        else:
            for special, marker in ((False, "o"), (True, "x")):
                part = drawn & (marker_of == special)
                ax.scatter(x[part], y[part], s=size * (1.6 if special else 1.0), c=color,
                           alpha=alpha, marker=marker, lw=0 if marker == "o" else 1.0, zorder=3)
        handles.append(Line2D([], [], marker="o", ls="none", color=color, mec="none",
                              label=f"{label} ({int(sel.sum())})"))
    if marker_of is not None and np.any(ok & marker_of):
        handles.append(Line2D([], [], marker="x", ls="none", color="0.4",
                              label=f"no pitch peak: end-of-span value ({int(np.sum(ok & marker_of))})"))
    return ok, handles


def _pitch_vs_clearance(m, success, found, window, margin, title, path):
    n = success.size
    fig = Figure(figsize=(11.0, 6.5), layout="constrained")
    ax = fig.subplots()
    x, y = m["min_ceiling_clearance_m"], m["ignition_pitch_deg"]
    ok, handles = _scatter_by_success(ax, x, y, success, marker_of=~found)
    ax.axhspan(window[0], window[1], color=WINDOW_COLOR, alpha=0.15, lw=0)
    handles.append(Patch(color=WINDOW_COLOR, alpha=0.35, label=_window_label(window)))
    _margin_lines(ax, margin, vertical=True)
    handles += [h for h in ax.get_lines() if not h.get_label().startswith("_")]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.set_title(f"NaN excluded: {int(n - ok.sum())} of {n}", loc="left", fontsize=8)
    ax.set_xlabel("minimum ceiling clearance (m; negative = strike)")
    ax.set_ylabel("pitch at ignition (deg)")
    ax.grid(True, alpha=0.3)
    fig.suptitle(_title(title, "pitch at ignition against minimum ceiling clearance"), fontsize=12)
    _save(fig, path)


def _ignition_position(m, success, carrier_alt, title, path):
    n = success.size
    behind, below, clamped = sill_offsets(m["ignition_separation_m"], m["ignition_altitude_m"],
                                          carrier_alt)
    clamped = int(np.sum(clamped))
    fig = Figure(figsize=(11.0, 7.5), layout="constrained")
    ax = fig.subplots()
    ok, handles = _scatter_by_success(ax, behind, below, success)
    ax.plot([0.0], [0.0], marker="s", ms=7, color="k", ls="none", zorder=4)
    ax.annotate("sill", (0.0, 0.0), textcoords="offset points", xytext=(6, 6), fontsize=8)
    notes = [f"NaN excluded: {int(n - ok.sum())} of {n}"]
    if clamped:
        notes.append(f"{clamped} with |below| > CG-sill distance: behind set to 0")
    pts = np.stack([behind[ok], below[ok]], axis=1)
    if pts.shape[0] >= 3:
        styles = {1.0: "-", 2.0: "--", 3.0: ":"}
        for k in SIGMAS:
            c, semi, angle = covariance_ellipse(pts, k)
            ax.add_patch(Ellipse(tuple(c), 2 * semi[0], 2 * semi[1], angle=math.degrees(angle),
                                 fill=False, ec="k", lw=1.2, ls=styles.get(k, "-"), zorder=5))
            handles.append(Line2D([], [], color="k", lw=1.2, ls=styles.get(k, "-"),
                                  label=f"{k:g} sigma ellipse"))
        c, semi, angle = covariance_ellipse(pts, 1.0)
        ax.plot(*c, marker="+", ms=16, mew=2.2, color="k", ls="none", zorder=6)
        handles.append(Line2D([], [], marker="+", ms=12, mew=2, color="k", ls="none",
                              label="mean (all finite samples)"))
        notes.append(f"mean: behind {c[0]:.1f} m, below {c[1]:.1f} m")
        notes.append(f"1 sigma semi-axes {semi[0]:.2f} x {semi[1]:.2f} m, major axis "
                     f"{math.degrees(angle):.0f} deg from 'behind' toward 'below'")
        notes.append("ellipses of all finite samples (Gaussian: 39/86/99 % inside)")
    else:
        notes.append("fewer than 3 finite samples: no dispersion ellipses")
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.set_title("\n".join(notes), loc="left", fontsize=8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.invert_yaxis()
    ax.set_xlabel("distance behind the sill (m)")
    ax.set_ylabel("height below the sill (m; positive = below, down the page)")
    ax.grid(True, alpha=0.3)
    fig.suptitle(_title(title, "vehicle CG at ignition relative to the carrier's ramp sill"),
                 fontsize=12)
    _save(fig, path)


def convergence_curve(success, points=4000):
    """(n, successes among the first n) at `convergence_points`: the running estimate's
    curve at a bounded cost."""
    success = np.asarray(success).reshape(-1).astype(bool)
    at = convergence_points(success.size, points)
    return at + 1, np.cumsum(success, dtype=np.int64)[at]


def _convergence(count, cum, title, path):
    count, cum = np.asarray(count), np.asarray(cum, float)
    n = int(count[-1])
    p = cum / count
    lo, hi = wilson_interval(cum, count)
    fig = Figure(figsize=(9.0, 5.5), layout="constrained")
    ax = fig.subplots()
    ax.fill_between(count, lo, hi, color=SUCCESS_COLOR, alpha=0.2, lw=0,
                    label="95 % Wilson interval")
    ax.plot(count, p, color=SUCCESS_COLOR, lw=1.5, marker="o" if n <= 50 else None, ms=3,
            label="running success estimate")
    ax.axhline(p[-1], color="0.3", ls="--", lw=1.0,
               label=f"final: {int(cum[-1])} of {n} = {p[-1]:.3f}, "
                     f"95 % Wilson [{lo[-1]:.3f}, {hi[-1]:.3f}]")
    ax.set_xscale("log")
    ax.set_xlim(1.0, max(n, 2) * 1.05)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("samples n (in the order given)")
    ax.set_ylabel("success fraction: cumulative successes / n")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.suptitle(_title(title, "convergence of the Monte Carlo success estimate"), fontsize=12)
    _save(fig, path)


def plot_monte_carlo(metrics, success, inputs, out_dir, *, window_deg=IGNITION_WINDOW_DEG,
                     clearance_margin_m=0.0, carrier_altitude_m, title="", convergence=None):
    """Write the four Monte Carlo figures into out_dir (created if missing); return their paths.

    metrics: dict of (n,) float arrays named as `METRIC_NAMES` (NaN for failed samples;
    `Metrics.as_dict()` of a vmapped run fits), optionally the bool arrays ignition_found
    and finite. success: (n,) bool. inputs: dict from a scenario path ("vehicle.mass_kg")
    to the (n,) sampled values, may be empty; summarised beside the histograms.
    window_deg: ignition pitch window (deg). clearance_margin_m: required ceiling
    clearance (m). carrier_altitude_m: the sill's altitude, scalar or (n,) (m).
    convergence: (n, successes among the first n) of the whole run, at any set of n (e.g.
    `convergence_curve` of every sample when the other figures get a subsample); default:
    from `success`.
    Returns [mc_histograms.png, mc_pitch_vs_clearance.png, mc_ignition_position.png,
    mc_convergence.png] as paths under out_dir.
    """
    success = np.asarray(success).reshape(-1).astype(bool)
    n = success.size
    if n == 0:
        raise ValueError("plot_monte_carlo: no samples")
    missing = [k for k in METRIC_NAMES if k not in metrics]
    if missing:
        raise KeyError(f"plot_monte_carlo: metrics lacks {missing}")
    m = {k: _column(metrics, k, n) for k in METRIC_NAMES}
    finite = _flags(metrics, "finite", n, True)
    found = _flags(metrics, "ignition_found", n, True) & finite
    for k in METRIC_NAMES:          # a non-finite run's values are meaningless even if present
        m[k] = np.where(finite, m[k], np.nan)
    window = (float(window_deg[0]), float(window_deg[1]))
    margin = float(clearance_margin_m)
    alt = np.asarray(carrier_altitude_m, dtype=float)
    if alt.ndim == 0 or alt.size == 1:
        alt_scalar = float(alt.reshape(-1)[0])
        alt = np.full(n, alt_scalar)
    else:
        alt = alt.reshape(-1)
        if alt.shape != (n,):
            raise ValueError(f"carrier_altitude_m has {alt.size} entries, success has {n}")
        first = alt[np.isfinite(alt)]
        alt_scalar = float(first[0]) if first.size and np.all(first == first[0]) else None
    inputs = {str(k): v for k, v in (inputs or {}).items()}

    os.makedirs(out_dir, exist_ok=True)
    paths = [os.path.join(str(out_dir), name) for name in FILENAMES]
    _histograms(m, success, finite, found, inputs, window, margin, alt_scalar, title, paths[0])
    _pitch_vs_clearance(m, success, found, window, margin, title, paths[1])
    _ignition_position(m, success, alt, title, paths[2])
    count, cum = convergence_curve(success) if convergence is None else convergence
    _convergence(count, cum, title, paths[3])
    return paths

