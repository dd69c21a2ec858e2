"""Design chart of a detuning sweep: where wing rock jumps, and by how much.

Drawn from sweep records (:meth:`wingrock_jax.sweep.SweepResult.records` or the ``records`` of
``wingrock sweep --json``), never recomputing. Panels:

- hysteresis width [deg] as a heat map over (ω, δ) at one ε (white where there is no jump);
- jump size [deg of peak roll] over (ω, δ) at the same ε;
- fold α [deg] against ω (one curve per δ at that ε), with the Hopf α for reference.

When the sweep has a single δ the heat maps degenerate to curves against ω. Uses the Agg
backend through :class:`matplotlib.figure.Figure` (no pyplot state, no display needed).
"""

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure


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


def design_chart(records, eps: float | None = None) -> Figure:
    """The design chart as a :class:`matplotlib.figure.Figure`.

    **Arguments:** ``records``: sweep records (dicts with ``params``, ``folds``,
    ``hysteresis_width_deg``, ``jump``, ``jump_size_deg``); ``eps``: the coupling ε of the
    slice to draw (default: the first record's).
    """
    records = list(records)
    if not records:
        raise ValueError("records must hold at least one sweep record, got none")
    eps = float(records[0]["params"]["eps"]) if eps is None else float(eps)
    omegas, deltas, width, jump, chosen = _grid(records, eps)
    if not chosen:
        raise ValueError(f"eps = {eps:g} is not among the records' couplings")
    fig = Figure(figsize=(13.5, 4.2), layout="constrained")
    axes = fig.subplots(1, 3)
    for ax, data, title, label, cmap in (
        (axes[0], width, "hysteresis width", "α range with two attractors [deg]", "viridis"),
        (axes[1], jump, "jump size", "peak-roll jump [deg]", "magma"),
    ):
        if deltas.size > 1 and omegas.size > 1:
            mesh = ax.pcolormesh(_edges(omegas), _edges(deltas), np.ma.masked_invalid(data), cmap=cmap, shading="flat")
            fig.colorbar(mesh, ax=ax, label=label)
            ax.set_ylabel("oscillator damping δ [1/s]")
        else:
            for i, d in enumerate(deltas):
                ax.plot(omegas, data[i], marker="o", ms=3, label=f"δ = {d:g}")
            ax.set_ylabel(label)
            ax.legend(fontsize=8)
        ax.set_xlabel("oscillator frequency ω [rad/s]")
        ax.set_title(f"{title} (ε = {eps:g})")
    ax = axes[2]
    for d in deltas:
        rows = sorted((r for r in chosen if r["params"]["delta"] == d), key=lambda r: r["params"]["omega"])
        n_slots = max((len(r["folds"]) for r in rows), default=0)
        for s in range(n_slots):
            w = [r["params"]["omega"] for r in rows]
            a = [r["folds"][s]["alpha_deg"] if len(r["folds"]) > s else math.nan for r in rows]
            ax.plot(w, a, marker=".", ms=4, label=f"fold {s + 1}, δ = {d:g}")
    hopf = [r["hopf"]["alpha_deg"] for r in chosen if r.get("hopf")]
    if hopf:
        ax.axhline(float(np.median(hopf)), color="0.4", ls=":", lw=1, label="Hopf point")
    ax.set_xlabel("oscillator frequency ω [rad/s]")
    ax.set_ylabel("fold of cycles α [deg]")
    ax.set_title(f"folds of cycles (ε = {eps:g})")
    ax.legend(fontsize=7)
    return fig


def plot_design_chart(records, path, eps: float | None = None) -> Path:
    """Draw :func:`design_chart` of ``records`` and save it to ``path`` (format from the suffix)."""
    path = Path(path)
    design_chart(records, eps).savefig(path, dpi=130)
    return path
