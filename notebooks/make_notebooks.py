"""Build the research notebooks from the cell sources below and execute them (outputs committed).

    python notebooks/make_notebooks.py              # build and execute both (a few minutes cold)
    python notebooks/make_notebooks.py --no-execute # sources only

``01_reproduce_paper.ipynb`` walks through the paper section by section with the Python API;
``02_your_own_model.ipynb`` continues the cycles of a user-defined system (the Bautin normal
form) and compares them with the closed form. The tests execute the committed notebooks and
check that their sources are the ones written here.
"""

import argparse
import hashlib
from pathlib import Path

import nbformat
from nbclient import NotebookClient

HERE = Path(__file__).resolve().parent
KERNEL = {"display_name": "Python 3", "language": "python", "name": "python3"}


def md(text: str):
    return nbformat.v4.new_markdown_cell(text.strip())


def code(text: str):
    return nbformat.v4.new_code_cell(text.strip())


REPRODUCE_PAPER = [
    md("""
# Wing rock, reproduced: Ananthkrishnan & Sudhakar (1996) with wingrock-jax

*Characterization of Periodic Motions in Aircraft Lateral Dynamics*, J. Guidance 19(3), 1996.

This notebook follows the paper section by section with the Python API: the basic lateral model and
its root locus, the periodic branch of normal wing rock, the augmented model with its two folds
(large-amplitude wing rock, jump and hysteresis), the orbit projections and the detuning study.
`wingrock reproduce` does all of it in one command and writes the figures and `summary.json`.

Units: α in degrees on branches and axes (radians inside the vector fields), periods in seconds,
frequencies in rad/s, peaks in degrees on the plots (radians in `Branch.peaks`).
"""),
    code("""
%matplotlib inline
import math

import jax.numpy as jnp
import numpy as np

import wingrock_jax as wr
from wingrock_jax.wingrock import (
    cycle_on_branch, get_model, wing_rock_branch, wing_rock_hopf, wing_rock_params, wing_rock_problem,
)
from wingrock_jax.wingrock import figures

ROLL = figures.peak_deg(1, r"roll $\\varphi$")
TAU1 = figures.peak_deg(4, r"$\\tau_1$")
WINDOW = (12.0, 16.5)  # α window of the continuation [deg]
"""),
    md("""
## 1. The basic model, Eq. (1)

Four states x = (β, φ, p, r), ẋ = F(α)x + g(x, α), with the aircraft data of Table 2. The trivial
state is an equilibrium for every α; its Jacobian comes from `jax.jacfwd`.
"""),
    code("""
lateral = get_model("lateral")
params = wing_rock_params(14.3)  # α = 14.3 deg, the paper's reference condition
print("states:", ", ".join(f"{n} [{u}]" for n, u in zip(lateral.state_names, lateral.state_units)))
eigs = np.linalg.eigvals(np.asarray(wr.jacobian(lateral.vector_field, jnp.zeros(4), params)))
print("eigenvalues at 14.3 deg:", np.round(np.sort_complex(eigs), 4))
"""),
    md("""
At 14.3 deg the Dutch-roll pair already has a positive real part: the trivial state is unstable
and the aircraft is in wing rock.

## 2. Root locus of the Dutch-roll poles (Fig. 1) and the Hopf point

The paper: "the complex eigenvalue pair is seen to cross the imaginary axis for α ≈ 14 deg".
The Hopf point is located by Newton on the extended system, with the first Lyapunov coefficient
l1 from autodiff'd second and third derivatives (l1 < 0: supercritical, a gradual onset).
"""),
    code("""
alpha_deg = np.linspace(0.0, 20.0, 201)
locus = wr.root_locus(lateral.vector_field, jnp.zeros(4), params, "alpha", np.radians(alpha_deg))
hopf = wing_rock_hopf("lateral")
alpha_h = hopf.alpha_deg
print(f"Hopf point: alpha = {alpha_h:.6f} deg, omega = {hopf.frequency_rad_s:.6f} rad/s, "
      f"l1 = {float(hopf.lyapunov_coefficient):.4g} ({hopf.criticality})")
"""),
    code("""
figures.root_locus_figure(alpha_deg, locus[:, -1], alpha_h, hopf.frequency_rad_s,
                           title="Fig. 1  Root locus of the Dutch-roll poles (basic model)")
"""),
    md("""
## 3. Tracking periodic orbits: normal wing rock (Figs. 2 and 3)

Shooting on the rescaled period with the phase condition p(0) = 0 (the paper's choice),
pseudo-arclength continuation in α from the Hopf point, Floquet multipliers from the monodromy
matrix (forward-mode autodiff through the integrator). One call:
"""),
    code("""
basic = wing_rock_branch("lateral")
print(f"{len(basic)} points, alpha {basic.lam.min():.3f} to {basic.lam.max():.3f} deg, "
      f"all stable: {bool(basic.stable.all())}, folds: {len(basic.folds)}, end: {basic.termination}")
"""),
    md("""
The paper quotes, at α = 14.3 deg, "nearly 5 deg in sideslip and about 35 deg in roll with a
period of 2.6 s". Newton at fixed α from the nearest branch point:
"""),
    code("""
cycle = cycle_on_branch(wing_rock_problem("lateral"), params, basic, 14.3)
print(f"T = {cycle.z[-2]:.6f} s, peak beta = {math.degrees(cycle.peaks[0]):.4f} deg, "
      f"peak roll = {math.degrees(cycle.peaks[1]):.4f} deg, stable: {cycle.stable}")
print("AUTO-07p: T = 2.585232 s, peak beta = 4.9086 deg, peak roll = 34.2585 deg")
"""),
    code("""
figures.bifurcation_figure([basic], ROLL, xlim=WINDOW,
                            title="Fig. 2  Basic model: peak roll amplitude (normal wing rock)")
"""),
    code("""
figures.bifurcation_figure([basic], figures.FREQUENCY, xlim=WINDOW,
                            title="Fig. 3  Basic model: limit-cycle frequency")
"""),
    md("""
The amplitude grows gradually from the Hopf point and the frequency increases with α: normal
wing rock, as in the paper.

## 4. The augmented model: large-amplitude wing rock (Figs. 4 to 6)

A damped oscillator τ̈1 + δτ̇1 + ω²τ1 = −εβp parametrically excites the sideslip equation through
τ1·p (Eqs. 6 to 9; ω = 4.8, δ = 0.2, ε = 1). The trivial state and its Hopf point are unchanged.
"""),
    code("""
aug = wing_rock_branch("augmented", 4.8, 0.2, 1.0)
print("Hopf:", aug.metadata["hopf"]["criticality"], f"l1 = {aug.metadata['hopf']['lyapunov_coefficient']:.4g}")
for sp in aug.folds:
    print(f"fold ({sp.status}): alpha = {sp.lam:.9f} deg, T = {sp.period:.6f} s, "
          f"peak roll = {math.degrees(sp.peaks[1]):.4f} deg, 2*omega_LC = {4 * math.pi / sp.period:.4f} rad/s")
"""),
    code("""
figures.bifurcation_figure([aug], ROLL, jumps=True, xlim=WINDOW,
                            title="Fig. 4  Augmented model (ω = 4.8): peak roll, jumps and hysteresis")
"""),
    md("""
Two saddle-node (fold) bifurcations of the periodic branch: on increasing α the small cycles born
at the Hopf point end at the fold at 13.89 deg and the motion jumps to the large cycle; on
decreasing α the large cycle survives down to the fold at 13.08 deg, then drops to rest: a
hysteresis loop 0.8 deg wide.

The paper switches to the phase condition τ2(0) = 0 to read the peak of τ1 (Fig. 5). Peaks here
are taken over the whole sampled orbit, so the phase condition does not change them: the same
branch serves. (`wingrock reproduce` does recompute Fig. 5 with τ2(0) = 0, as the paper does, and
its folds coincide.)
"""),
    code("""
figures.bifurcation_figure([aug], TAU1, xlim=WINDOW, title="Fig. 5  Augmented model (ω = 4.8): peak τ1")
"""),
    code("""
figures.bifurcation_figure([aug], figures.FREQUENCY, xlim=WINDOW, hlines=[(2.4, "tab:red", "ω/2 = 2.4 rad/s")],
                            title="Fig. 6  Augmented model (ω = 4.8): limit-cycle frequency")
"""),
    md("""
"The first saddle-node bifurcation with increasing α occurs when the limit cycle frequency is close
to half the oscillator frequency": at the fold at 13.89 deg, 2·ω_LC = 4.76 rad/s against ω = 4.8.

## 5. Orbit projections (Figs. 7 and 8)

The stable large cycle at 14.3 deg: one loop in the p–β plane, two in p–τ1 (τ1 oscillates at
twice the cycle frequency).
"""),
    code("""
big = cycle_on_branch(wing_rock_problem("augmented"), wing_rock_params(14.3, 4.8, 0.2, 1.0), aug, 14.3)
print(f"T = {big.z[-2]:.4f} s, peak roll = {math.degrees(big.peaks[1]):.2f} deg, stable: {big.stable}")
figures.orbit_figure(big.trajectory, 0, 2, x_label=r"sideslip $\\beta$ [deg]", y_label="roll rate $p$ [deg/s]",
                      title="Fig. 7  p–β projection, stable large cycle at 14.3 deg")
"""),
    code("""
figures.orbit_figure(big.trajectory, 4, 2, x_label=r"oscillator $\\tau_1$ [deg]", y_label="roll rate $p$ [deg/s]",
                      title="Fig. 8  p–τ1 projection: two loops")
"""),
    md("""
## 6. Detuning the oscillator (Figs. 9 and 10)

The oscillator parameters are array leaves of the parameter pytree, so ω = 4.5 and 4.2 reuse the
compiled continuation of ω = 4.8 (each branch then takes about a second).
"""),
    code("""
branches = {4.2: wing_rock_branch("augmented", 4.2, 0.2, 1.0),
            4.5: wing_rock_branch("augmented", 4.5, 0.2, 1.0),
            4.8: aug}
for w, b in branches.items():
    folds = ", ".join(f"{sp.lam:.4f}" for sp in b.folds) or "none"
    print(f"omega = {w}: Hopf {b.metadata['hopf']['criticality']:13s} folds at alpha = {folds} deg")
colors = ["tab:blue", "tab:green", "black"]
labels = [f"ω = {w}" for w in branches]
"""),
    code("""
figures.bifurcation_figure(list(branches.values()), ROLL, jumps=True, labels=labels, colors=colors, xlim=WINDOW,
                            zoom=(1, (13.3, 13.5)),  # ω = 4.5 lives between its fold and the Hopf point
                            title="Fig. 9  Detuning: peak roll for ω = 4.2, 4.5, 4.8")
"""),
    code("""
figures.bifurcation_figure(list(branches.values()), figures.TWICE_FREQUENCY, labels=labels, colors=colors,
                            xlim=WINDOW, hlines=[(w, c, f"ω = {w} rad/s") for w, c in zip(branches, colors)],
                            title="Fig. 10  Detuning: twice the limit-cycle frequency")
"""),
    md("""
As the paper describes: at ω = 4.5 one fold has merged into the Hopf point, which has turned
subcritical (a jump already at onset); at ω = 4.2 both folds and the unstable cycles are gone and
wing rock is normal again. Lowering ω away from 2·ω_LC removes the large-amplitude wing rock.
"""),
]


YOUR_OWN_MODEL = [
    md("""
# Your own model: periodic orbits of any vector field

Nothing in the continuation machinery knows about aircraft. A system is a pure function
`f(x, params) -> dx/dt` with `params` any pytree (an `equinox.Module`, a `NamedTuple` or a dict)
holding the parameter to continue in. Here: the **Bautin normal form** in Cartesian coordinates,

ẋ = x·(μ + r² − r⁴) − y,   ẏ = y·(μ + r² − r⁴) + x,   r² = x² + y²,

whose cycles are circles with μ = r⁴ − r² and period exactly 2π. The Hopf point at μ = 0 is
subcritical, and the branch of cycles turns at a fold at **μ = −1/4, r² = 1/2**.
"""),
    code("""
%matplotlib inline
import equinox as eqx
import jax.numpy as jnp
import numpy as np

import wingrock_jax as wr
from wingrock_jax import plotting


class BautinParams(eqx.Module):
    mu: float


def bautin(x, p):
    r2 = x[0] ** 2 + x[1] ** 2
    g = p.mu + r2 - r2**2
    return jnp.stack([x[0] * g - x[1], x[1] * g + x[0]])


params = BautinParams(mu=jnp.asarray(0.0))
"""),
    md("""
## The Hopf point

`find_hopf` scans the eigenvalues of the Jacobian (autodiff) and refines the crossing by Newton;
the first Lyapunov coefficient comes from nested forward-mode derivatives.
"""),
    code("""
hopf = wr.find_hopf(bautin, jnp.zeros(2), params, "mu", -0.5, 0.5)
print(f"Hopf at mu = {float(hopf.lam):.3e}, frequency {float(hopf.frequency):.12f}, "
      f"l1 = {float(hopf.lyapunov_coefficient):.4f} ({hopf.criticality})")
"""),
    md("""
## The periodic branch

A shooting problem (phase condition y(0) = 0), a small starting cycle from the critical
eigenvector, then the jitted continuation and the post-processing that classifies stability and
locates folds (minimally augmented system, Newton).
"""),
    code("""
problem = wr.PeriodicOrbitProblem(bautin, n=2, parameter="mu", phase_index=1, integrator=wr.FixedStepRK(32))
z0, direction, amp_index = wr.start_from_hopf(problem, params, hopf)
options = wr.ContinuationOptions(ds=0.01, ds_max=0.02, max_points=300, lam_min=-0.5, lam_max=0.3)
raw = wr.continue_periodic(problem, params, z0, direction, options, amp_index)
branch = wr.raw_to_branch(problem, params, raw, state_names=("x", "y"),
                          metadata={"hopf": plotting.hopf_metadata(hopf)})
print(f"{len(branch)} points, mu in [{branch.lam.min():.3f}, {branch.lam.max():.3f}], end: {branch.termination}")
for sp in branch.special_points:
    print(f"{sp.kind} ({sp.status}): mu = {sp.lam:.15f}, r^2 = {sp.x0[0] ** 2:.15f}, T = {sp.period:.15f}")
"""),
    md("""
## Against the closed form

With y(0) = 0 the phase point is (±r, 0), so r = |x0|. Every cycle must satisfy μ = r⁴ − r² and
T = 2π; its nontrivial Floquet multiplier is exp(2π · 2r²(1 − 2r²)) (the derivative of
r·(μ + r² − r⁴) in r on the cycle): inner cycles (r² < 1/2) unstable, outer ones stable.
"""),
    code("""
r = np.abs(branch.x0[:, 0])
fold = branch.folds[0]
multiplier = np.exp(2 * np.pi * 2 * r**2 * (1 - 2 * r**2))
errors = {
    "fold mu - (-1/4)": fold.lam + 0.25,
    "fold r^2 - 1/2": fold.x0[0] ** 2 - 0.5,
    "max |mu - (r^4 - r^2)| on the branch": np.max(np.abs(branch.lam - (r**4 - r**2))),
    "max |T - 2 pi|": np.max(np.abs(branch.period - 2 * np.pi)),
    "max |multiplier - closed form|": np.max(np.abs(np.abs(branch.multipliers[:, 1]) - multiplier)),
}
for name, value in errors.items():
    print(f"{name:40s} {value: .2e}")
away = np.abs(r**2 - 0.5) > 1e-9  # at the fold itself a multiplier sits at 1: stability is marginal
print("stability as predicted (stable iff r^2 > 1/2):", bool(np.all(branch.stable[away] == (r[away] ** 2 > 0.5))))
"""),
    code("""
radius = plotting.Quantity("cycle radius r", lambda period, peaks: peaks[..., 0], at_equilibrium=0.0)
fig = plotting.bifurcation_figure([branch], radius, jumps=True, xlabel=r"$\\mu$", lam_unit="", xlim=(-0.5, 0.3),
                                  legend_loc="upper left",
                                  title=r"Bautin normal form: computed cycles (black), closed form $\\mu = r^4 - r^2$ (orange)")
rr = np.linspace(0.0, 1.12, 300)
fig.axes[0].plot(rr**4 - rr**2, rr, color="tab:orange", lw=5, alpha=0.35, zorder=0)
fig
"""),
    md("""
The computed branch (black) lies on the closed form (orange): unstable cycles from the
subcritical Hopf point down to the fold at μ = −1/4, stable ones beyond. The same calls continue
the wing-rock models; `jax.vmap` over `params` batches whole branches.
"""),
]

NOTEBOOKS = {
    "01_reproduce_paper.ipynb": REPRODUCE_PAPER,
    "02_your_own_model.ipynb": YOUR_OWN_MODEL,
}


def with_stable_ids(cells) -> list:
    """Copies of ``cells`` with ids that depend only on their source and position (a hash of the
    source, made unique by the index where two cells are the same), so that rebuilding a
    notebook changes only the cells whose source or output changed."""
    cells = [nbformat.from_dict(c) for c in cells]
    seen = set()
    for i, cell in enumerate(cells):
        digest = hashlib.sha1(cell.source.encode()).hexdigest()[:12]
        cell.id = digest if digest not in seen else f"{digest}-{i}"
        seen.add(cell.id)
    return cells


def new_notebook(cells) -> nbformat.NotebookNode:
    """A notebook of ``cells`` (stable ids) for the Python 3 kernel."""
    return nbformat.v4.new_notebook(
        cells=with_stable_ids(cells), metadata={"kernelspec": KERNEL, "language_info": {"name": "python"}}
    )


def execute(nb: nbformat.NotebookNode, timeout: int = 900) -> None:
    """Run ``nb`` top to bottom in a fresh kernel, working directory the repository root. The
    cells' execution timestamps are dropped, so that a rebuild changes only outputs."""
    NotebookClient(
        nb, timeout=timeout, kernel_name="python3", resources={"metadata": {"path": str(HERE.parent)}}
    ).execute()
    for cell in nb.cells:
        cell.metadata.pop("execution", None)


def build(name: str, execute_cells: bool = True, timeout: int = 900) -> nbformat.NotebookNode:
    """The notebook ``name`` from its cell sources, executed (in the repository root) if asked."""
    nb = new_notebook(NOTEBOOKS[name])
    if execute_cells:
        execute(nb, timeout)
    return nb


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-execute", action="store_true", help="write the sources without running them")
    parser.add_argument("names", nargs="*", default=list(NOTEBOOKS), help="which notebooks (default both)")
    args = parser.parse_args()
    for name in args.names:
        nb = build(name, execute_cells=not args.no_execute)
        nbformat.write(nb, HERE / name)
        print(f"wrote {HERE / name}")


if __name__ == "__main__":
    main()
