"""Design chart of a detuning sweep: where wing rock jumps, and by how much.

Drawn from sweep records (:meth:`wingrock_jax.wingrock.SweepResult.records` or the ``records`` of
``wingrock sweep --json``), never recomputing. Panels:

- hysteresis width [deg] as a heat map over (ω, δ) at one ε (0 where there is no jump; cells
  without a value hatched, the reason, the record's ``missing_reason``, in the legend);
- jump size [deg of peak roll] over (ω, δ) at the same ε;
- fold α [deg] against ω, one curve per fold family (followed along ω) and δ at that ε, with
  the Hopf α for reference.

When the sweep has a single δ the heat maps degenerate to curves against ω. Uses the Agg
backend through :class:`matplotlib.figure.Figure` (no pyplot state, no display needed).
"""

import itertools
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle


def _value(rec, key):
    v = rec.get(key)
    return math.nan if v is None else float(v)


def _grid(records, eps: float):
    """(omegas, deltas, width, jump) arrays over the (δ, ω) grid at ε = eps (NaN where absent)."""
    chosen = [r for r in records if math.isclose(r["params"]["eps"], eps, rel_tol=1e-12, abs_tol=1e-15)]
    omegas = np.unique([r["params"]["omega"] for r in chosen])
    deltas = np.unique([r["params"]["delta"] for r in chosen])
    width = np.full((deltas.size, omegas.size), np.nan)
    jump = np.full_like(width, np.nan)
    for r in chosen:
        i = np.searchsorted(deltas, r["params"]["delta"])
        j = np.searchsorted(omegas, r["params"]["omega"])
        width[i, j] = _value(r, "hysteresis_width_deg")
        jump[i, j] = _value(r, "jump_size_deg")
    return omegas, deltas, width, jump, chosen


def _edges(values):
    """Cell edges around (sorted) centre values, for pcolormesh."""
    if values.size == 1:
        return np.array([values[0] - 0.5, values[0] + 0.5])
    mid = 0.5 * (values[1:] + values[:-1])
    return np.concatenate([[2 * values[0] - mid[0]], mid, [2 * values[-1] - mid[-1]]])


def fold_families(rows) -> list[list[tuple[float, dict]]]:
    """The folds of ``rows`` (sweep records at one δ and ε, sorted by ω) sorted into families
    that continue along ω: each fold joins the family whose fold at the previous ω is nearest in
    (α, peak roll), a fold with no such family starts one. Returns the families, each a list of
    (ω, fold record), ordered by mean peak roll (the small-cycle fold first).

    Branch order (first fold met from the Hopf point first) is no family: where one fold has
    merged into the Hopf point (a Bautin point), the remaining one comes first although it
    continues the second of the two folds beyond.
    """
    families: list[list[tuple[float, dict]]] = []
    previous: list[int] = []  # families that had a fold at the previous ω
    for rec in rows:
        omega, folds = rec["params"]["omega"], rec["folds"]
        best, best_cost = {}, math.inf
        for assignment in itertools.permutations(previous + [None] * len(folds), len(folds)):
            cost = sum(
                _fold_distance(families[f][-1][1], fold) if f is not None else NEW_FAMILY_COST
                for f, fold in zip(assignment, folds)
            )
            if cost < best_cost:
                best, best_cost = dict(enumerate(assignment)), cost
        current = []
        for k, fold in enumerate(folds):
            if best.get(k) is None:
                families.append([])
                best[k] = len(families) - 1
            families[best[k]].append((omega, fold))
            current.append(best[k])
        previous = current
    return sorted(families, key=lambda fam: np.mean([f.get("peak_roll_deg", 0.0) for _, f in fam]))


NEW_FAMILY_COST = 2.0  # in units of _fold_distance: a fold farther from every family starts one


def _fold_distance(a: dict, b: dict) -> float:
    """Distance of two folds at neighbouring ω: α in units of 0.5 deg plus peak roll in units
    of 10 deg (α alone for records without peak roll)."""
    roll = abs(a["peak_roll_deg"] - b["peak_roll_deg"]) if "peak_roll_deg" in a and "peak_roll_deg" in b else 0.0
    return abs(a["alpha_deg"] - b["alpha_deg"]) / 0.5 + roll / 10.0


FAMILY_STYLES = ("-", "--", ":", "-.")
FAMILY_NAMES = ("fold of the small cycles", "fold of the large cycles")
HATCHES = ("///", "\\\\\\", "xxx", "...")


def design_chart(records, eps: float | None = None) -> Figure:
    """The design chart of a sweep: hysteresis width, jump size and fold curves over (ω, δ).

    Cells without a value are hatched, one hatch per reason, explained in the legend. Fold
    curves follow :func:`fold_families`: colour per δ, line style per family; a triangle marks a
    jump α from a quasi-static simulation (``"jump_from": "simulation"``: the small cycle is
    lost at a torus or period-doubling point before its fold).

    **Arguments:**
    - ``records``: sweep records (dicts with ``params``, ``folds``, ``hysteresis_width_deg``,
      ``jump``, ``jump_size_deg`` and, where those are None, ``missing_reason``), as
      :meth:`~wingrock_jax.wingrock.SweepResult.records` gives them.
    - ``eps``: the coupling ε [1/(rad·s)] of the slice to draw; ``None`` for the first
      record's.

    **Returns:** a :class:`matplotlib.figure.Figure`.

    **Raises:** ``ValueError`` for no records, or an ``eps`` that is not among the records'
    couplings.
    """
    records = list(records)
    if not records:
        raise ValueError("records must hold at least one sweep record, got none")
    eps = float(records[0]["params"]["eps"]) if eps is None else float(eps)
    omegas, deltas, width, jump, chosen = _grid(records, eps)
    if not chosen:
        raise ValueError(f"eps = {eps:g} is not among the records' couplings")
    reasons = sorted(
        {
            r.get("missing_reason") or "no value"
            for r in chosen
            if r["hysteresis_width_deg"] is None or r["jump_size_deg"] is None
        }
    )
    hatch_of = {reason: HATCHES[k % len(HATCHES)] for k, reason in enumerate(reasons)}
    fig = Figure(figsize=(13.5, 4.8), layout="constrained")
    axes = fig.subplots(1, 3)
    for ax, data, key, title, label, cmap in (
        (axes[0], width, "hysteresis_width_deg", "hysteresis width", "α range with two attractors [deg]", "viridis"),
        (axes[1], jump, "jump_size_deg", "jump size", "peak-roll jump [deg]", "magma"),
    ):
        if deltas.size > 1 and omegas.size > 1:
            w_edges, d_edges = _edges(omegas), _edges(deltas)
            mesh = ax.pcolormesh(w_edges, d_edges, np.ma.masked_invalid(data), cmap=cmap, shading="flat")
            fig.colorbar(mesh, ax=ax, label=label)
            for r in chosen:
                if r[key] is None:
                    i = np.searchsorted(deltas, r["params"]["delta"])
                    j = np.searchsorted(omegas, r["params"]["omega"])
                    ax.add_patch(
                        Rectangle(
                            (w_edges[j], d_edges[i]),
                            w_edges[j + 1] - w_edges[j],
                            d_edges[i + 1] - d_edges[i],
                            fill=False,
                            lw=0,
                            ec="0.45",
                            hatch=hatch_of[r.get("missing_reason") or "no value"],
                        )
                    )
            ax.set_ylabel("oscillator damping δ [1/s]")
        else:
            for i, d in enumerate(deltas):
                ax.plot(omegas, data[i], marker="o", ms=3, label=f"δ = {d:g}")
            ax.set_ylabel(label)
            ax.legend(fontsize=8)
        ax.set_xlabel("oscillator frequency ω [rad/s]")
        ax.set_title(f"{title} (ε = {eps:g})")
    ax = axes[2]
    colors = {d: f"C{k}" for k, d in enumerate(deltas)}
    n_families = 0
    for d in deltas:
        rows = sorted((r for r in chosen if r["params"]["delta"] == d), key=lambda r: r["params"]["omega"])
        for k, family in enumerate(fold_families(rows)):
            ax.plot(
                [w for w, _ in family],
                [f["alpha_deg"] for _, f in family],
                color=colors[d],
                ls=FAMILY_STYLES[k % len(FAMILY_STYLES)],
                marker=".",
                ms=4,
            )
            n_families = max(n_families, k + 1)
        simulated = [(r["params"]["omega"], r["jump_alpha_deg"]) for r in rows if r.get("jump_from") == "simulation"]
        if simulated:  # the jump before the fold, where the small cycle is lost at a torus / PD point
            ax.plot(*zip(*simulated), color=colors[d], ls="none", marker="v", ms=5)
    hopf = [r["hopf"]["alpha_deg"] for r in chosen if r.get("hopf")]
    if hopf:
        ax.axhline(float(np.median(hopf)), color="0.4", ls=":", lw=1)
    ax.set_xlabel("oscillator frequency ω [rad/s]")
    ax.set_ylabel("fold of cycles, jump α [deg]")
    ax.set_title(f"folds of cycles and jumps (ε = {eps:g})")
    handles = [Line2D([], [], color=colors[d], lw=1.8, label=f"δ = {d:g}") for d in deltas]
    handles += [
        Line2D(
            [0, 1],
            [0, 0],
            color="black",
            ls=FAMILY_STYLES[k % len(FAMILY_STYLES)],
            label=FAMILY_NAMES[k] if k < len(FAMILY_NAMES) else f"fold family {k + 1}",
        )
        for k in range(n_families)
    ]
    if hopf:
        handles.append(Line2D([0, 1], [0, 0], color="0.4", ls=":", lw=1, label="Hopf point"))
    if any(r.get("jump_from") == "simulation" for r in chosen):
        handles.append(Line2D([], [], color="black", ls="none", marker="v", ms=5, label="jump α (simulation)"))
    handles += [
        Patch(facecolor="white", edgecolor="0.45", hatch=hatch_of[reason], label=f"no value: {reason}")
        for reason in reasons
    ]
    fig.legend(handles=handles, loc="outside lower center", ncols=4, fontsize=8, frameon=False)
    return fig


def plot_design_chart(records, path, eps: float | None = None) -> Path:
    """Draw :func:`design_chart` of ``records`` and save it to ``path`` atomically (format from
    the suffix; :func:`wingrock_jax.outputs.save_figure`)."""
    from ..outputs import save_figure

    path = Path(path)
    save_figure(design_chart(records, eps), path)
    return path
