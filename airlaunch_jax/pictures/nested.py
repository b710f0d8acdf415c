"""Figures of a nested Monte Carlo run: the p-box of the success probability over the epistemic
draws, and what to measure next. Presentation only, as `pictures.montecarlo`: plain numpy in,
PNG files out through the Agg canvas."""
import numpy as np
from matplotlib.figure import Figure

from .montecarlo import FAILURE_COLOR, SUCCESS_COLOR, WINDOW_COLOR, _save


def plot_pbox(p, lo, hi, path, title="", at_least=None, table_rows=()):
    """The p-box of a nested run: the empirical CDF of each epistemic draw's success
    probability `p`, between the CDFs of the draws' Wilson bounds (`lo`, `hi`: the inner
    sampling's share of the band), with the 5 % point marked and a table of the band beside it
    (`table_rows`: (label, value text) pairs)."""
    p, lo, hi = (np.sort(np.asarray(a, float)) for a in (p, lo, hi))
    K = p.size
    levels = np.arange(1, K + 1) / K
    fig = Figure(figsize=(10.0, 4.8))
    ax = fig.add_axes([0.08, 0.12, 0.52, 0.78])
    ax.fill_betweenx(np.r_[0.0, levels], np.r_[lo[0], lo], np.r_[hi[0], hi], step="pre", color=SUCCESS_COLOR,
                     alpha=0.18, label="CDFs of the draws' 95 % Wilson bounds")
    ax.step(np.r_[0.0, p, 1.0], np.r_[0.0, levels, 1.0], where="post", color=SUCCESS_COLOR, lw=1.8,
            label=f"CDF of the {K} draws' success probability")
    if at_least is not None:
        ax.axvline(at_least, color=FAILURE_COLOR, ls="--", lw=1.2,
                   label=f"5 % point: at least {at_least:.3f} with 95 % confidence")
        ax.axhline(0.05, color="0.5", ls=":", lw=0.8)
    ax.set_xlim(-0.02, 1.02)
    ax.set_ylim(0.0, 1.0)
    ax.set_xlabel("success probability of one epistemic draw (n flights each)")
    ax.set_ylabel("fraction of epistemic draws at or below")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title or "What we do not know: the success probability's p-box", fontsize=10)
    tab = fig.add_axes([0.63, 0.12, 0.35, 0.78])
    tab.axis("off")
    if table_rows:
        t = tab.table(cellText=[[a, b] for a, b in table_rows], colWidths=[0.68, 0.32], loc="center",
                      cellLoc="left")
        t.auto_set_font_size(False)
        t.set_fontsize(8)
        t.scale(1.0, 1.5)
    _save(fig, path)
    return path


def plot_value_of_knowing(rows, path, title=""):
    """Bars: the band's 90 % width now and with each epistemic parameter known exactly (and,
    where given, measured to its tolerance), most valuable first."""
    labels = [r["path"] for r in rows]
    y = np.arange(len(rows))[::-1]
    fig = Figure(figsize=(9.0, 0.5 * len(rows) + 1.6))
    ax = fig.add_axes([0.36, 0.12, 0.6, 0.76])
    now = rows[0]["width"] if rows else 0.0
    ax.barh(y, [r["width_known"] for r in rows], height=0.36, color=SUCCESS_COLOR, label="known exactly")
    tol = [r["width_tolerance"] for r in rows]
    if any(t is not None for t in tol):
        ax.barh(y - 0.38, [t if t is not None else 0.0 for t in tol], height=0.36, color=WINDOW_COLOR,
                label="measured to its tolerance")
    ax.axvline(now, color=FAILURE_COLOR, ls="--", lw=1.2, label=f"now: {now:.3f}")
    ax.set_yticks(y - (0.19 if any(t is not None for t in tol) else 0.0))
    ax.set_yticklabels(labels, fontsize=8)
    ax.set_xlabel("90 % band of the success probability over the epistemic draws (5 % to 95 % point)")
    ax.grid(axis="x", alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(title or "What to measure next: the band if one parameter were known", fontsize=10)
    _save(fig, path)
    return path
