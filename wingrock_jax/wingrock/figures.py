"""The aircraft's figures, in the paper's conventions: angles in degrees, frequencies in rad/s.

The generic diagrams of :mod:`wingrock_jax.plotting` with α [deg] on the x axis and fold labels
in degrees (:func:`bifurcation_figure`, :func:`draw_branch`, which read the λ of a wing-rock
branch's Hopf record from its ``alpha_deg``), the quantities of the figures (peak angles in
degrees, the cycle frequency ω_LC), the root locus of the Dutch-roll pair (Fig. 1) and the
phase-plane projection of a cycle (Figs. 7-8).
"""

import math

import numpy as np
from matplotlib.figure import Figure

from .. import plotting
from ..branch import Branch
from ..plotting import FIGSIZE, Quantity
from .records import in_branch_units

ALPHA_LABEL = r"angle of attack $\alpha$ [deg]"


def bifurcation_figure(branches: list[Branch], quantity: Quantity, **kwargs) -> Figure:
    """:func:`wingrock_jax.plotting.bifurcation_figure` against α [deg] (same keywords)."""
    kwargs.setdefault("xlabel", ALPHA_LABEL)
    kwargs.setdefault("lam_unit", "°")
    return plotting.bifurcation_figure([in_branch_units(b) for b in branches], quantity, **kwargs)


def draw_branch(ax, branch: Branch, quantity: Quantity, **kwargs) -> None:
    """:func:`wingrock_jax.plotting.draw_branch` with fold labels in degrees (same keywords)."""
    kwargs.setdefault("lam_unit", "°")
    plotting.draw_branch(ax, in_branch_units(branch), quantity, **kwargs)


def peak_deg(index: int, symbol: str) -> Quantity:
    """Peak |x_index| over the cycle in degrees (of an angle; deg/s for a rate)."""
    unit = "deg/s" if symbol in ("p", "r") else "deg"
    return Quantity(f"peak {symbol} [{unit}]", lambda period, peaks: np.degrees(peaks[..., index]), 0.0)


FREQUENCY = Quantity(r"cycle frequency $\omega_{LC}$ [rad/s]", lambda period, peaks: 2.0 * np.pi / period)
TWICE_FREQUENCY = Quantity(r"$2\,\omega_{LC}$ [rad/s]", lambda period, peaks: 4.0 * np.pi / period)


def root_locus_figure(
    alpha_deg: np.ndarray,
    eigenvalues: np.ndarray,
    hopf_alpha_deg: float,
    hopf_omega: float,
    *,
    marked_deg=(0.0, 5.0, 10.0, 12.0, 14.0, 16.0, 18.0, 20.0),
    title: str = "",
):
    """Root locus of a complex pair: Re against Im of ``eigenvalues`` (k,) along ``alpha_deg`` (k,).

    Both members of the pair are drawn (the lower one mirrored); the α values ``marked_deg`` are
    marked and written along the upper branch, the imaginary-axis crossing (the Hopf point at
    ``hopf_alpha_deg``, frequency ``hopf_omega`` rad/s) is marked and labelled.
    """
    fig = Figure(figsize=FIGSIZE, layout="constrained")
    ax = fig.subplots()
    ev = np.asarray(eigenvalues)
    ax.plot(ev.real, ev.imag, color="black", lw=1.6, label="Dutch-roll pair")
    ax.plot(ev.real, -ev.imag, color="black", lw=1.6)
    ax.axvline(0.0, color="gray", lw=0.8)
    ax.axhline(0.0, color="gray", lw=0.8)
    for a in marked_deg:
        if not alpha_deg.min() <= a <= alpha_deg.max():
            continue
        e = complex(np.interp(a, alpha_deg, ev.real), np.interp(a, alpha_deg, ev.imag))
        for s in (1, -1):
            ax.plot(e.real, s * e.imag, marker="o", ms=4, color="black")
        ax.annotate(f"{a:g}°", (e.real, e.imag), xytext=(-6, 6), textcoords="offset points", fontsize=8, ha="right")
    for s in (1, -1):
        ax.plot(
            0.0,
            s * hopf_omega,
            marker="s",
            ms=8,
            mfc="white",
            mec="tab:red",
            mew=1.8,
            ls="none",
            label="Hopf crossing" if s == 1 else None,
        )
    ax.annotate(
        f"crossing: α = {hopf_alpha_deg:.2f}°\nω = {hopf_omega:.3f} rad/s",
        (0.0, hopf_omega),
        xytext=(12, -30),
        textcoords="offset points",
        fontsize=8,
        color="tab:red",
        arrowprops=dict(arrowstyle="-", color="tab:red", lw=0.8),
    )
    ax.set_xlabel("real part [1/s]")
    ax.set_ylabel("imaginary part [rad/s]")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="center left")
    return fig


def orbit_figure(
    trajectory: np.ndarray,
    x_index: int,
    y_index: int,
    *,
    x_label: str,
    y_label: str,
    title: str,
    x_scale: float = 180.0 / math.pi,
    y_scale: float = 180.0 / math.pi,
    arrow: bool = True,
):
    """Phase-plane projection of a sampled closed orbit ``trajectory`` (n_samples, n).

    Coordinates are multiplied by ``x_scale`` / ``y_scale`` (default rad -> deg). The start (the
    phase point, t = 0) is marked and the direction of motion shown by an arrow.
    """
    fig = Figure(figsize=FIGSIZE, layout="constrained")
    ax = fig.subplots()
    xs = np.append(trajectory[:, x_index], trajectory[0, x_index]) * x_scale
    ys = np.append(trajectory[:, y_index], trajectory[0, y_index]) * y_scale
    ax.plot(xs, ys, color="black", lw=1.4)
    ax.plot(xs[0], ys[0], marker="o", ms=6, color="tab:red", ls="none", label="t = 0 (phase point)")
    if arrow:
        k = len(xs) // 8
        ax.annotate(
            "",
            xy=(xs[k + 1], ys[k + 1]),
            xytext=(xs[k], ys[k]),
            arrowprops=dict(arrowstyle="-|>", color="black", lw=1.2, mutation_scale=14),
        )
    ax.axhline(0.0, color="gray", lw=0.6)
    ax.axvline(0.0, color="gray", lw=0.6)
    ax.set_xlabel(x_label)
    ax.set_ylabel(y_label)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    return fig
