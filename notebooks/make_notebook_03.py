"""Build ``03_gradient_tuning.ipynb`` from the cell sources below and execute it (outputs committed).

    python notebooks/make_notebook_03.py              # build and execute (a few minutes cold)
    python notebooks/make_notebook_03.py --no-execute # sources only

Exact sensitivities of the folds and the Hopf point, the two-parameter fold curves with the
Bautin points on the Hopf line and a cusp, the gradient-based tuning of ω that suppresses the
jump, and the branches either side of the answer. tests/test_notebook_03.py executes it.
"""

import argparse
import sys
from pathlib import Path

import nbformat

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # the shared helpers of make_notebooks.py, also when loaded by path
from make_notebooks import code, execute, md, new_notebook  # noqa: E402

NAME = "03_gradient_tuning.ipynb"


CELLS = [
    md("""
# Gradients of bifurcation points, fold curves, and tuning the oscillator by Newton

The augmented wing-rock model (Ananthkrishnan & Sudhakar 1996, Eqs. 6–9) at the nominal
ω = 4.8 rad/s, δ = 0.2, ε = 1 has two folds of cycles: a jump to large-amplitude wing rock and
hysteresis. Every located bifurcation point is the root of a smooth extended system, so its
derivative with respect to any parameter follows from the implicit function theorem (IFT):
exact, not finite differences, and `jax.grad` / `jax.jacfwd` / `jax.vmap` work through it.

Units: α in degrees, ω in rad/s, δ in 1/s, ε in 1/(rad·s), periods in s.
"""),
    code("""
%matplotlib inline
import math

import numpy as np
import optax
from matplotlib.figure import Figure

from wingrock_jax.wingrock import (
    fold_jacobian, hopf_jacobian, jump_objective, locate_bautin, minimize, tune, wing_rock_branch,
    wing_rock_fold_curve, wing_rock_params, wing_rock_problem,
)
from wingrock_jax.wingrock import figures
from wingrock_jax.wingrock.defaults import OSCILLATOR

params = wing_rock_params(14.3, 4.8, 0.2, 1.0)
problem = wing_rock_problem("augmented")
branch = wing_rock_branch("augmented", 4.8, 0.2, 1.0)
for sp in branch.folds:
    print(f"fold ({sp.status}): alpha = {sp.lam:.9f} deg, T = {sp.period:.6f} s")
"""),
    md("""
## 1. Exact sensitivities

`fold_jacobian` re-locates the fold with the parameters traced and differentiates α, the period
and the peak roll by the IFT. The check beside it: central differences of folds located
separately at ω ± h, δ ± h, ε ± h.
"""),
    code("""
H = 1e-4
NOMINAL = {"omega": 4.8, "delta": 0.2, "eps": 1.0}


def shifted(leaf, h):
    return wing_rock_params(14.3, **{**NOMINAL, leaf: NOMINAL[leaf] + h})


print(f"{'fold':>10} {'quantity':>14} {'leaf':>6} {'exact':>14} {'central diff':>14} {'rel. diff':>9}")
for sp in branch.folds:
    exact = fold_jacobian(sp, problem, params)
    for leaf in OSCILLATOR:
        up = fold_jacobian(sp, problem, shifted(leaf, H))["value"]
        dn = fold_jacobian(sp, problem, shifted(leaf, -H))["value"]
        for q in ("alpha_deg", "period_s", "peak_roll_deg"):
            fd = (up[q] - dn[q]) / (2 * H)
            d = exact["jacobian"][q][leaf]
            print(f"{sp.lam:10.4f} {q:>14} {leaf:>6} {d:14.8f} {fd:14.8f} {abs(d - fd) / abs(fd):9.1e}")
"""),
    code("""
hopf = hopf_jacobian("augmented", params, OSCILLATOR)
print("Hopf point:", {k: round(v, 9) for k, v in hopf["value"].items()})
for q, row in hopf["jacobian"].items():
    print(f"  d {q:>20} / d(omega, delta, eps) =", [round(row[k], 6) for k in OSCILLATOR])
"""),
    md("""
The Hopf point itself does not move with the oscillator (its Jacobian at the trivial state does
not contain ω, δ, ε: the coupling terms τ₁p and εβp are quadratic), but its criticality does:
dl1/dω > 0. Where l1 crosses zero the Hopf point changes from super- to subcritical and a fold of
cycles is born from it: a Bautin (generalised Hopf) point.

## 2. Fold curves in (α, ω) and the Bautin points

Each fold continued in (α, ω): towards smaller ω both curves run into the Hopf line
(α = 13.4615 deg) as the fold cycle shrinks to zero amplitude. The continuation stops cleanly at
1 deg of roll and the end is located on the Hopf line by Newton on l1(ω) = 0 with the exact dl1/dω.
"""),
    code("""
curves = {(k, d): wing_rock_fold_curve(sp, params, "omega", d) for k, sp in enumerate(branch.folds) for d in (-1, +1)}
for (k, d), c in curves.items():
    e = c.end
    where = f"omega = {e['omega']:.9f}" if e["kind"] == "bautin" else f"omega = {e['omega']:.6f}, alpha = {e['alpha_deg']:.6f} deg"
    print(f"fold {branch.folds[k].lam:.4f} deg, direction {d:+d}: {len(c)} points, ends: {e['kind']} at {where}")
bautin = sorted({round(c.end["omega"], 12) for c in curves.values() if c.end["kind"] == "bautin"})
print("Bautin points (AUTO-07p: 4.342632998, 4.571883314):", [f"{w:.9f}" for w in bautin])
"""),
    code("""
fig = Figure(figsize=(7.5, 4.8), layout="constrained")
ax = fig.subplots()
alpha_h = hopf["value"]["alpha_deg"]
for lo, hi, ls in ((4.2, bautin[0], "-"), (bautin[0], bautin[1], "--"), (bautin[1], 6.5, "-")):
    ax.plot([lo, hi], [alpha_h, alpha_h], color="tab:gray", lw=1.4, ls=ls)
ax.plot([], [], color="tab:gray", lw=1.4, label="Hopf line (solid: supercritical, dashed: subcritical)")
colors = {0: "tab:blue", 1: "tab:red"}
for (k, d), c in curves.items():
    label = f"fold curve from the {branch.folds[k].lam:.3f} deg fold" if d < 0 else None
    ax.plot(c.p2, c.alpha_deg, color=colors[k], lw=1.8, label=label)
ax.plot(bautin, [alpha_h] * 2, "o", ms=8, mfc="gold", mec="black", label="Bautin points (l1 = 0)")
ax.plot([4.8, 4.8], [sp.lam for sp in branch.folds], "x", color="black", ms=8, label="nominal folds, ω = 4.8")
ax.set_xlabel(r"oscillator frequency $\\omega$ [rad/s]")
ax.set_ylabel(r"fold angle of attack $\\alpha$ [deg]")
ax.set_title("Folds of cycles in (α, ω), augmented model, δ = 0.2, ε = 1", fontsize=10)
ax.grid(alpha=0.3)
ax.legend(fontsize=8, loc="upper left")
fig
"""),
    md("""
Below the lower Bautin point there is no fold and the Hopf point is supercritical: wing rock
grows gently from zero amplitude, without jump. Between the two Bautin points only the
large-amplitude fold is left (subcritical Hopf, a jump onto large wing rock).

The same call continues a fold in any other pair. In (α, ε) the two nominal folds approach each
other as the coupling weakens and annihilate in a cusp, where ε turns along the curve; it is
located from either fold:
"""),
    code("""
for sp in branch.folds:
    e = wing_rock_fold_curve(sp, params, "eps", -1).end
    print(f"from the {sp.lam:.4f} deg fold: {e['kind']} at eps = {e['eps']:.9f}, alpha = {e['alpha_deg']:.9f} deg, "
          f"peak roll {e['peak_roll_deg']:.3f} deg")
"""),
    md("""
## 3. Tuning ω to suppress the jump

`tune` brackets the sign changes of l1 on a coarse ω grid, polishes each by Newton with the exact
dl1/dω, keeps the Bautin points beyond which the Hopf point is supercritical and verifies the
nearest by recomputing the branch just before and just beyond it. The command line equivalent is
`wingrock tune --omega-start 4.8 --json -`.
"""),
    code("""
result = tune(4.8, 0.2, 1.0)
print(f"omega_critical = {result['omega_critical']:.9f} rad/s ({result['direction']}), "
      f"{result['iterations']} Newton steps, verified: {result['verified']}")
for side, v in result["verification"].items():
    print(f"  {side:6s} omega = {v['omega']:.6f}: Hopf {v['criticality']}, folds at alpha = {v['folds_alpha_deg']}")
"""),
    code("""
roll = figures.peak_deg(1, r"roll $\\varphi$")
before, beyond = result["branches"]["before"], result["branches"]["beyond"]
fig = figures.bifurcation_figure(
    [branch, before, beyond], roll, xlim=(12.9, 14.4), jumps=True, colors=["black", "tab:red", "tab:blue"],
    labels=["ω = 4.8 (nominal: two folds, jump and hysteresis)",
            f"ω = {result['verification']['before']['omega']:.4f} (just before ω_critical: one fold)",
            f"ω = {result['verification']['beyond']['omega']:.4f} (just beyond: no fold, no jump)"],
    title=f"Before and after tuning: ω_critical = {result['omega_critical']:.6f} rad/s", legend_loc="upper left",
)
fig
"""),
    md("""
## 4. A user objective, minimised with bounds

`minimize` takes any differentiable function of the parameters. Here: the hysteresis width
α_fold,1 − α_fold,2 (the α interval over which the jump can happen; each fold re-located by the
IFT locator at every step) plus a penalty 20·(ω − 4.8)² on detuning, over ω ∈ [4.65, 5] and
δ ∈ [0.2, 0.3], by projected Adam.
"""),
    code("""
objective = jump_objective(4.8, 20.0, [sp.z for sp in branch.folds], problem)
res = minimize(objective, params, ("omega", "delta"), {"omega": (4.65, 5.0), "delta": (0.2, 0.3)},
               optimizer=optax.adam(0.01), steps=150)
print(f"start: objective = {res['history'][0]:.6f}; end: omega = {res['values']['omega']:.6f}, "
      f"delta = {res['values']['delta']:.6f}, objective = {res['objective']:.6f}")
print("gradient at the end:", {k: round(v, 6) for k, v in res["gradient"].items()},
      "(delta at its upper bound with a negative gradient: the KKT condition)")
"""),
]


def build(execute_cells: bool = True, timeout: int = 900) -> nbformat.NotebookNode:
    """The notebook from its cell sources, executed in the repository root if asked."""
    nb = new_notebook(CELLS)
    if execute_cells:
        execute(nb, timeout)
    return nb


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-execute", action="store_true", help="write the sources without running them")
    args = parser.parse_args()
    nbformat.write(build(execute_cells=not args.no_execute), HERE / NAME)
    print(f"wrote {HERE / NAME}")


if __name__ == "__main__":
    main()
