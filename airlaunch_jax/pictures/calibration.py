"""Figures of a calibration: each observed series against the calibrated model with its
posterior band, and a pairs plot of the posterior."""
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

DPI = 120


def _save(fig, path):
    FigureCanvasAgg(fig)
    fig.savefig(str(path), dpi=DPI)
    return str(path)


def plot_series(cal, pred, path):
    """One panel per observed series: the data with +-1 std bars, the model at the mode and the
    5-95 % band of the posterior predictive."""
    panels = [(e, exp, s) for e, exp in enumerate(cal.experiments) for s in exp.series]
    if not panels:
        fig = Figure(figsize=(6, 2))
        fig.text(0.5, 0.5, "no series observed (statements only)", ha="center")
        return _save(fig, path)
    fig = Figure(figsize=(7.5, 2.6 * len(panels)), layout="constrained")
    for k, (e, exp, s) in enumerate(panels):
        ax = fig.add_subplot(len(panels), 1, k + 1)
        t = pred["mode"].t_s[0, e]
        draws = getattr(pred["draws"], s.channel)[:, e]
        lo, hi = np.nanpercentile(draws, [5, 95], axis=0)
        ax.fill_between(t, lo, hi, color="C0", alpha=0.3, label="posterior 5-95 %")
        ax.plot(t, getattr(pred["mode"], s.channel)[0, e], color="C0", label="model at the mode")
        ax.errorbar(s.times_s, s.values, yerr=s.std, fmt=".", ms=3, color="k", elinewidth=0.5,
                    label="observed +- 1 std")
        ax.set_xlim(0.0, float(t[-1]))
        ax.set_ylabel(s.channel)
        ax.set_title(f"{exp.name}: {s.channel}", fontsize=9)
        ax.grid(alpha=0.3)
        if k == 0:
            ax.legend(fontsize=7, loc="best")
    ax.set_xlabel("time (s)")
    return _save(fig, path)


def plot_pairs(cal, path, n=2000, seed=0):
    """Pairs plot of n draws of Laplace's posterior (through each prior's transform), with each
    marginal's histogram on the diagonal and the prior's spread marked."""
    draws = cal.samples(n, seed)
    paths = cal.paths
    k = len(paths)
    fig = Figure(figsize=(2.2 * k + 1, 2.2 * k + 1), layout="constrained")
    for i, pi in enumerate(paths):
        for j, pj in enumerate(paths):
            ax = fig.add_subplot(k, k, i * k + j + 1)
            if i == j:
                ax.hist(draws[pi], bins=40, color="C0", alpha=0.8)
                ax.axvline(cal.values[pi], color="k", lw=1)
            elif j < i:
                ax.plot(draws[pj], draws[pi], ".", ms=1, alpha=0.3, color="C0")
                ax.plot(cal.values[pj], cal.values[pi], "k+", ms=8)
            else:
                ax.axis("off")
                ax.text(0.5, 0.5, f"r = {cal.correlation[i, j]:+.2f}", ha="center", va="center",
                        transform=ax.transAxes, fontsize=9)
                continue
            if i == k - 1:
                ax.set_xlabel(pj, fontsize=7)
            if j == 0 and i > 0:
                ax.set_ylabel(pi, fontsize=7)
            ax.tick_params(labelsize=6)
    fig.suptitle(f"posterior (Laplace, {n} draws); + the mode", fontsize=9)
    return _save(fig, path)
