"""Matplotlib bifurcation diagrams of any branch, drawn from computed results (never recomputing).

Conventions (AUTO / MatCont): stable cycles solid, unstable dashed; the Hopf point and every
fold (saddle-node of cycles) marked and labelled with its λ; the equilibrium the cycles are born
from drawn at zero amplitude (solid where stable, dashed where not). The Agg backend is used, so
figures render without a display.

What a curve shows is a :class:`Quantity`: a function of (period, peaks) that works on a whole
branch (arrays (N,), (N, n)) and on one special point ((), (n,)) alike, so that markers sit
exactly on the curve. A :class:`~wingrock_jax.branch.Branch` is drawn as many times as needed.

Figures are plain :class:`matplotlib.figure.Figure` objects, rendered by Agg when saved: no
pyplot state, no display, no global backend switch (safe in threads; in a notebook they display
as the value of a cell once ``%matplotlib inline`` is on).
"""

import dataclasses
from collections.abc import Callable

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.text import Text
from matplotlib.ticker import MaxNLocator

from .branch import Branch

FIGSIZE = (6.4, 4.6)
LABEL_ROOM = 0.2  # fraction of the axis width a fold label needs on its side of the marker
SPECIAL_STYLE = {
    "fold": dict(marker="o", facecolor="white", label="fold"),
    "period_doubling": dict(marker="D", facecolor="white", label="PD"),
    "torus": dict(marker="^", facecolor="white", label="torus"),
}


@dataclasses.dataclass(frozen=True)
class Quantity:
    """What to plot against λ.

    ``label``: axis label with units; ``value(period, peaks)``: period of shape S and peaks
    (state units) of shape S + (n,) -> values of shape S; ``at_equilibrium``: the value on the trivial
    equilibrium (0 for an amplitude), or None when the quantity has no meaning there (a
    frequency), in which case the equilibrium is not drawn.
    """

    label: str
    value: Callable
    at_equilibrium: float | None = None

    def of_branch(self, branch: Branch) -> np.ndarray:
        return np.asarray(self.value(np.asarray(branch.period), np.asarray(branch.peaks)))

    def of_point(self, period: float, peaks) -> float:
        return float(self.value(np.asarray(period), np.asarray(peaks)))


PERIOD = Quantity("period T", lambda period, peaks: period)


def hopf_of(branch: Branch) -> dict | None:
    """The branch's Hopf record, ``metadata["hopf"]``, or None.

    Keys used: ``lam`` (branch units) and ``criticality``. :func:`hopf_metadata` builds one for
    any system.
    """
    return branch.metadata.get("hopf")


def hopf_metadata(hopf, parameter_scale: float = 1.0) -> dict:
    """A Hopf record for ``Branch.metadata["hopf"]`` from a :class:`~wingrock_jax.hopf.HopfPoint`:
    ``lam`` = hopf.lam / parameter_scale (branch units), ``period_s``, ``frequency``,
    ``lyapunov_coefficient`` and ``criticality``."""
    return {
        "lam": float(hopf.lam) / parameter_scale,
        "period_s": float(hopf.period),
        "frequency": float(hopf.frequency),
        "lyapunov_coefficient": float(hopf.lyapunov_coefficient),
        "criticality": hopf.criticality,
    }


def _stability_runs(stable: np.ndarray) -> list[tuple[int, int, bool]]:
    """Maximal runs [start, stop) of equal stability; consecutive runs share their end point."""
    runs, start = [], 0
    for i in range(1, len(stable) + 1):
        if i == len(stable) or stable[i] != stable[start]:
            runs.append((start, min(i + 1, len(stable)), bool(stable[start])))
            start = i
    return runs


def draw_branch(
    ax,
    branch: Branch,
    quantity: Quantity,
    *,
    color: str = "black",
    equilibrium: bool = True,
    annotate: bool = True,
    annotate_hopf: bool = True,
    jumps: bool = False,
    lam_unit: str = "",
) -> None:
    """Draw one branch on ``ax``: stable solid, unstable dashed, Hopf point and folds marked.

    ``equilibrium``: also draw the trivial state from the left axis limit to the Hopf point
    (solid) and on to the right limit (dashed), when the quantity has a value there (set the
    x limits first). ``annotate`` / ``annotate_hopf``: write λ beside each fold / the Hopf
    marker. ``jumps``: draw the jumps (dotted arrows) that a slow sweep of λ makes at the folds
    and at a subcritical Hopf point, i.e. the hysteresis loop. ``lam_unit``: written after λ.
    """
    lam = np.asarray(branch.lam)
    y = quantity.of_branch(branch)
    for start, stop, stable in _stability_runs(np.asarray(branch.stable)):
        ax.plot(lam[start:stop], y[start:stop], color=color, lw=1.8, ls="-" if stable else "--")
    hopf = hopf_of(branch)
    if hopf is not None:
        y_h = quantity.of_point(hopf["period_s"], np.zeros(branch.peaks.shape[1]))
        if equilibrium and quantity.at_equilibrium is not None:
            lo, hi = ax.get_xlim()
            ax.plot([lo, hopf["lam"]], [quantity.at_equilibrium] * 2, color=color, lw=1.8)
            ax.plot([hopf["lam"], hi], [quantity.at_equilibrium] * 2, color=color, lw=1.8, ls="--")
        ax.plot(hopf["lam"], y_h, marker="s", ms=7, color=color, mfc=color, ls="none", zorder=5)
        if annotate_hopf:
            lo, hi = ax.get_xlim()
            right = (hi - hopf["lam"]) > LABEL_ROOM * (hi - lo)  # else left of the marker, inside the axes
            ax.annotate(
                f"Hopf {hopf['lam']:.2f}{lam_unit}",
                (hopf["lam"], y_h),
                xytext=(7 if right else -7, -5),
                textcoords="offset points",
                fontsize=8,
                ha="left" if right else "right",
                va="top",
            )
    for sp in branch.special_points:
        if sp.kind not in SPECIAL_STYLE:
            continue
        style = SPECIAL_STYLE[sp.kind]
        y_sp = quantity.of_point(sp.period, sp.peaks)
        ax.plot(
            sp.lam, y_sp, marker=style["marker"], ms=7, mec=color, mfc=style["facecolor"], mew=1.6, ls="none", zorder=6
        )
        if annotate:
            # outside the turn: left of a fold where the branch turns back to larger λ, unless
            # the label would leave the axes there (then on the right)
            near = lam[max(sp.index - 2, 0) : sp.index + 3]
            lo, hi = ax.get_xlim()
            left = bool(np.mean(near) > sp.lam) and (sp.lam - lo) > LABEL_ROOM * (hi - lo)
            ax.annotate(
                f"{style['label']} {sp.lam:.2f}{lam_unit}",
                (sp.lam, y_sp),
                xytext=(-8 if left else 8, -3),
                textcoords="offset points",
                fontsize=8,
                color=color,
                ha="right" if left else "left",
                va="center",
            )
    if jumps:
        _draw_jumps(ax, branch, quantity, y, color)


def _stable_values_at(
    lam: np.ndarray, y: np.ndarray, stable: np.ndarray, at: float, exclude: int | None
) -> list[float]:
    """Values of the stable parts of the curve at λ = ``at``, skipping the segments next to the
    point ``exclude`` (the fold the jump starts from; None: skip nothing)."""
    found = []
    for i in range(len(lam) - 1):
        if (exclude is not None and abs(i - exclude) <= 1) or not (stable[i] and stable[i + 1]):
            continue
        a, b = lam[i], lam[i + 1]
        if min(a, b) <= at <= max(a, b) and a != b:
            found.append(float(y[i] + (y[i + 1] - y[i]) * (at - a) / (b - a)))
    return found


def _draw_jumps(ax, branch: Branch, quantity: Quantity, y: np.ndarray, color: str) -> None:
    """Arrows for the jumps of a slow λ sweep: off each fold that ends a stable part, and off the
    equilibrium at a subcritical Hopf point, onto the nearest other stable state at that λ."""
    lam, stable = np.asarray(branch.lam), np.asarray(branch.stable)
    hopf = hopf_of(branch)
    starts = []  # (λ, value where the attractor disappears, branch index of the fold or None)
    for at, sp in branch.attractor_ends():
        if sp is not None:
            starts.append((at, quantity.of_point(sp.period, sp.peaks), sp.index))
        elif quantity.at_equilibrium is not None:
            starts.append((at, quantity.at_equilibrium, None))
    for at, y0, k in starts:
        targets = _stable_values_at(lam, y, stable, at, k)
        if hopf is not None and quantity.at_equilibrium is not None and at < hopf["lam"] and k is not None:
            targets.append(quantity.at_equilibrium)
        if not targets:
            continue
        y1 = min(targets, key=lambda v: abs(v - y0))
        ax.annotate(
            "",
            xy=(at, y1),
            xytext=(at, y0),
            arrowprops=dict(arrowstyle="-|>", color=color, lw=1.0, ls=":", shrinkA=4, shrinkB=2),
        )


def legend_handles(
    curves=(),
    *,
    color: str = "black",
    stable: bool = True,
    unstable: bool = True,
    hopf: bool = True,
    folds: bool = True,
    jumps: bool = False,
) -> list[Line2D]:
    """Legend entries: the labelled curves ((label, colour) pairs, drawn as solid lines), then the
    line styles and markers that the figure uses, in ``color`` (black, as the curves they
    explain): stable, unstable, Hopf point, fold, jump arrow, each only if asked for."""
    handles = [Line2D([], [], color=c, lw=1.8, label=label) for label, c in curves]
    entries = (
        (stable, dict(ls="-", label="stable")),
        (unstable, dict(ls="--", label="unstable")),
        (hopf, dict(marker="s", ls="none", label="Hopf point")),
        (folds, dict(marker="o", mfc="white", mew=1.6, ls="none", label="fold (saddle-node)")),
        (jumps, dict(ls=":", marker=">", markevery=[1], label="jump, slow parameter sweep")),
    )
    handles += [Line2D([0, 1], [0, 0], color=color, lw=1.8, **style) for used, style in entries if used]
    return handles


def _draws_unstable(branch: Branch, quantity: Quantity) -> bool:
    """Whether :func:`draw_branch` draws anything dashed: unstable cycles, or the trivial state
    beyond the Hopf point."""
    return bool(np.any(~np.asarray(branch.stable))) or (
        hopf_of(branch) is not None and quantity.at_equilibrium is not None
    )


def _draws_stable(branch: Branch, quantity: Quantity) -> bool:
    return bool(np.any(np.asarray(branch.stable))) or (
        hopf_of(branch) is not None and quantity.at_equilibrium is not None
    )


def bifurcation_figure(
    branches: list[Branch],
    quantity: Quantity,
    *,
    title: str,
    labels: list[str] | None = None,
    colors: list[str] | None = None,
    hlines: list[tuple[float, str, str]] = (),
    jumps: bool = False,
    xlim: tuple[float, float] | None = None,
    xlabel: str = r"$\lambda$",
    lam_unit: str = "",
    legend_loc: str = "outside lower center",
    zoom: tuple[int, tuple[float, float]] | None = None,
):
    """One figure of ``quantity`` against λ for one or more branches.

    ``labels``/``colors``: per branch; ``hlines``: (value, colour, text) dotted reference lines,
    the text written above each at the left edge (e.g. a forcing frequency); ``jumps``: draw the
    hysteresis jumps; ``xlim``: λ range (default: the branches' range); ``lam_unit`` written
    after λ values (e.g. "°"); ``legend_loc``: a matplotlib legend location, by
    default below the axes, where it covers no curve (``"outside ..."`` locations go beside the
    axes, any other inside them); ``zoom``: (index of a branch, (λ_lo, λ_hi)): that branch is
    drawn again in a panel beside the main axes over that λ interval, its folds labelled there
    instead of in the main axes, where they are too close to read. A Hopf point shared by several
    branches is labelled once.
    Returns the matplotlib Figure.
    """
    if zoom is None:
        fig = Figure(figsize=FIGSIZE, layout="constrained")
        ax = fig.subplots()
    else:
        fig = Figure(figsize=(FIGSIZE[0] * 1.5, FIGSIZE[1]), layout="constrained")
        ax, zoom_ax = fig.subplots(1, 2, width_ratios=(2.2, 1.0))
    colors = colors or ["black", "tab:blue", "tab:red", "tab:green"][: len(branches)]
    if xlim is None:
        lo = min(float(np.min(b.lam)) for b in branches)
        hi = max(float(np.max(b.lam)) for b in branches)
        xlim = (lo - 0.02 * (hi - lo), hi + 0.02 * (hi - lo))
    ax.set_xlim(*xlim)
    labelled_hopf = []
    for k, (branch, color) in enumerate(zip(branches, colors)):
        hopf = hopf_of(branch)
        fresh = hopf is not None and all(abs(hopf["lam"] - a) > 1e-6 for a in labelled_hopf)
        zoomed = zoom is not None and zoom[0] == k
        draw_branch(
            ax, branch, quantity, color=color, jumps=jumps, annotate=not zoomed, annotate_hopf=fresh, lam_unit=lam_unit
        )
        if fresh:
            labelled_hopf.append(hopf["lam"])
    for value, color, text in hlines:
        ax.axhline(value, color=color, lw=0.9, ls=":")
        ax.annotate(
            text, (xlim[0], value), xytext=(4, 2), textcoords="offset points", fontsize=8, color=color, va="bottom"
        )
    ax.set_xlim(*xlim)
    ax.margins(y=0.1)  # room for the labels under the Hopf marker
    ax.set_xlabel(xlabel)
    ax.set_ylabel(quantity.label)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    if zoom is not None:
        _zoom_panel(
            ax,
            zoom_ax,
            branches[zoom[0]],
            quantity,
            colors[zoom[0]],
            zoom[1],
            jumps,
            lam_unit,
            labels[zoom[0]] if labels else "",
        )
    curves = list(zip(labels, colors)) if labels else []
    handles = legend_handles(
        curves,
        stable=any(_draws_stable(b, quantity) for b in branches),
        unstable=any(_draws_unstable(b, quantity) for b in branches),
        hopf=any(hopf_of(b) is not None for b in branches),
        folds=any(b.folds for b in branches),
        jumps=jumps,
    )
    if legend_loc.startswith("outside"):
        fig.legend(handles=handles, fontsize=8, loc=legend_loc, ncols=2 if curves else 3, frameon=False)
    else:
        ax.legend(handles=handles, fontsize=8, loc=legend_loc, framealpha=0.9)
    return fig


def _zoom_panel(
    ax,
    zoom_ax,
    branch: Branch,
    quantity: Quantity,
    color: str,
    window: tuple[float, float],
    jumps: bool,
    lam_unit: str,
    label: str,
) -> None:
    """Draw ``branch`` alone on ``zoom_ax`` over λ in ``window``, its folds and Hopf point
    labelled there, and outline the zoomed region on the main axes ``ax``."""
    zoom_ax.set_xlim(*window)
    draw_branch(zoom_ax, branch, quantity, color=color, jumps=jumps, lam_unit=lam_unit)
    zoom_ax.set_xlim(*window)
    lam, y = np.asarray(branch.lam), quantity.of_branch(branch)
    inside = y[(lam >= window[0]) & (lam <= window[1])]
    bottom = min(float(np.min(inside)), quantity.at_equilibrium or 0.0)
    top = float(np.max(inside))
    zoom_ax.set_ylim(bottom - 0.1 * (top - bottom), top + 0.1 * (top - bottom))
    zoom_ax.xaxis.set_major_locator(MaxNLocator(4))
    zoom_ax.grid(alpha=0.3)
    zoom_ax.set_xlabel(ax.get_xlabel())
    zoom_ax.set_title(f"zoom (grey box): {label}" if label else "zoom (grey box)", fontsize=9, color=color)
    lo, hi = zoom_ax.get_ylim()
    ax.indicate_inset([window[0], lo, window[1] - window[0], hi - lo], edgecolor="0.5")


def _visible_tick_labels(ax) -> list:
    """The tick labels of ``ax`` that are drawn (non-empty, at a tick inside the view)."""
    labels = []
    for axis, (lo, hi) in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
        lo, hi = min(lo, hi), max(lo, hi)
        for loc, label in zip(axis.get_majorticklocs(), axis.get_majorticklabels()):
            if lo <= loc <= hi and label.get_visible() and label.get_text():
                labels.append(label)
    return labels


def text_boxes(fig) -> list[tuple[str, object]]:
    """Every piece of text that ``fig`` draws outside its legends, as (text, display-space Bbox)
    after a draw: titles, axis and tick labels, annotations, figure texts, in every axes (insets
    and colour bars included); then each legend as ("legend", its frame's Bbox)."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()  # lays out constrained figures and ticks, as saving does
    renderer = canvas.get_renderer()
    texts = list(fig.texts)
    legends = list(fig.legends)
    for ax in [a for parent in fig.axes for a in (parent, *parent.child_axes)]:
        texts += [ax.title, ax._left_title, ax._right_title, ax.xaxis.label, ax.yaxis.label]
        texts += _visible_tick_labels(ax)
        texts += list(ax.texts)
        if ax.get_legend() is not None:
            legends.append(ax.get_legend())
    boxes = [
        (t.get_text(), Text.get_window_extent(t, renderer)) for t in texts if t.get_visible() and t.get_text().strip()
    ]
    return boxes + [("legend", legend.get_window_extent(renderer)) for legend in legends]


def text_collisions(fig) -> list[tuple[str, str]]:
    """Pairs of :func:`text_boxes` of ``fig`` that overlap (by more than a pixel): text over
    text, or text or legend over a legend. Empty for a figure that reads cleanly."""
    boxes = [(name, box.expanded(1.0, 1.0).padded(-1.0)) for name, box in text_boxes(fig)]
    return [(a, b) for i, (a, box_a) in enumerate(boxes) for b, box_b in boxes[i + 1 :] if box_a.overlaps(box_b)]
