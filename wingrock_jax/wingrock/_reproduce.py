"""Reproduce the paper (Ananthkrishnan & Sudhakar 1996): every figure, a summary and a table.

:func:`compute` runs every computation once (stage by stage, with progress), :func:`write_figures`
draws Figs. 1–10 from those results, :func:`summary` condenses them into a JSON-ready dict and
:func:`reproduce` does all three and writes ``summary.json``. Each branch is computed once and
drawn as often as needed; the compiled programs are shared between branches (the oscillator
parameters are array leaves, so ω = 4.2, 4.5, 4.8, 5.04 reuse one compiled continuation) and kept
in JAX's persistent compilation cache between runs (see :mod:`wingrock_jax._jax_setup`).

Branches (α window 12 to 16.5 deg, δ = 0.2, ε = 1.0):
- basic (lateral) model, phase p(0) = 0: Figs. 2, 3; its cycle at 14.3 deg for the summary;
- augmented model, phase p(0) = 0, ω = 4.8, 4.5, 4.2 (Figs. 4, 6, 9, 10) and ω = 5.04 (the
  paper's "a 5 % increase of ω does not remove the fold", summary only);
- augmented model, phase τ2(0) = 0, ω = 4.8 (Fig. 5, as the paper does): the same family of
  cycles with another phase point, so its folds must sit at the same α (the summary records the
  distance).

Beyond the paper, Fig. 11 is the design chart of a batch detuning sweep over (ω, δ) at ε = 1
(:mod:`wingrock_jax.wingrock._sweep`, :mod:`wingrock_jax.wingrock.sweep_plots`): hysteresis width, jump size and
fold α from 64 whole branches; where the small cycle is lost at a torus point before its fold
(ω ≳ 5.06 at δ = 0.2, ω ≳ 4.87 at δ = 0.1) the jump comes from one batched quasi-static
simulation of those members (:func:`wingrock_jax.wingrock.orbit.quasi_static_jumps`).
"""

import dataclasses
import math
import re
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import jax.numpy as jnp
import numpy as np
from rich import box
from rich.console import Console
from rich.markup import escape
from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn
from rich.table import Table

from ..bifurcations import point_on_branch
from ..branch import Branch
from ..console import console as wide_when_piped
from ..equilibria import sorted_eigenvalues
from ..errors import SolverError
from ..outputs import check_output, check_replaceable_folder, json_text, save_figure, staged_folder, write_text
from ..program_store import package_digest, stored_call
from ..shooting import PeriodicOrbitProblem, peak_abs
from . import figures as aircraft_figures
from . import sweep_plots
from ._sweep import grid, sweep
from .branch_program import MAX_FOLDS, wing_rock_branch, wing_rock_hopf_record
from .jump import hysteresis_window
from .models import NOMINAL_DELTA, NOMINAL_EPS, NOMINAL_OMEGA, get_model, wing_rock_params
from .problem import DEG, model_program, wing_rock_problem
from .records import special_record

# Design-chart members per compiled call: 1 runs them through the single-branch program that the
# other stages compile anyway (as fast per member on a CPU as a batch, and no batch program to
# compile).
DEFAULT_CHUNK = 1

FORMATS = ("png", "pdf", "svg")
DETUNING_OMEGAS = (4.2, 4.5, 4.8)  # Figs. 9 and 10
SUMMARY_OMEGAS = (4.2, 4.5, 4.8, 5.04)  # 5.04 = 4.8 + 5 %
ORBIT_ALPHA_DEG = 14.3  # the paper's reference angle of attack
ROOT_LOCUS_DEG = (0.0, 20.0, 201)  # α from, to [deg], number of values (Fig. 1)
DESIGN_OMEGAS = tuple(np.round(np.linspace(4.2, 5.2, 16), 6))  # Fig. 11: 16 x 4 = 64 branches
DESIGN_DELTAS = (0.1, 0.2, 0.3, 0.4)

# AUTO-07p (NTST=100, self-converged, benchmarks/auto07p/reference_output.txt) and the paper, for
# the printed table. Folds in branch order (the first one met from the Hopf point first).
REFERENCE = {
    "hopf_alpha_deg": 13.461465877,
    "hopf_frequency_rad_s": 2.313004027,
    "basic_cycle": {"period_s": 2.585232381, "peak_beta_deg": 4.908588, "peak_roll_deg": 34.258529},
    "folds_alpha_deg": {
        4.2: [],
        4.5: [13.380265043],
        4.8: [13.890320011, 13.075179883],
        5.04: [14.773172629, 12.961074564],
    },
}


@dataclasses.dataclass
class Cycle:
    """One periodic orbit of a wing-rock branch (:func:`cycle_on_branch`).

    **Attributes:**
    - ``z``: (x0 (n), T [s], α [deg]), (n + 2,).
    - ``trajectory``: the states over one period from x0, (n_samples, n), radians.
    - ``peaks``: the peak |x_i| over the period, (n,) [rad].
    - ``stable``: whether all branch points next to it (the nearest one and its two neighbours)
      are stable.
    - ``converged``: whether Newton converged.
    - ``residual``: the max-norm shooting residual."""

    z: np.ndarray
    trajectory: np.ndarray
    peaks: np.ndarray
    stable: bool
    converged: bool
    residual: float


@dataclasses.dataclass
class PaperResults:
    """Everything the figures and the summary are drawn from (computed once by :func:`compute`).

    ``root_locus_alpha_deg`` (k,), ``root_locus_pair`` (k,) complex upper Dutch-roll eigenvalue;
    ``lateral_hopf`` the basic model's Hopf record; ``lateral`` its branch; ``augmented`` ω ->
    branch (phase p(0) = 0); ``augmented_tau2`` the ω = 4.8 branch with τ2(0) = 0;
    ``basic_cycle`` / ``augmented_cycle``: the cycles at 14.3 deg (augmented: the stable, large
    one of ω = 4.8); ``design_records``: the sweep records of the (ω, δ) design grid at ε = 1
    (Fig. 11); ``timings`` stage -> seconds.
    """

    root_locus_alpha_deg: np.ndarray
    root_locus_pair: np.ndarray
    lateral_hopf: dict
    lateral: Branch
    augmented: dict[float, Branch]
    augmented_tau2: Branch
    basic_cycle: Cycle
    augmented_cycle: Cycle
    design_records: list[dict]
    timings: dict[str, float]


def _cycle_at(problem: PeriodicOrbitProblem, params, z_guess, row, n_samples: int):
    """Newton with ``row · z = row · z_guess`` pinned (:func:`~wingrock_jax.bifurcations.point_on_branch`),
    then the orbit: (z, converged, trajectory (n_samples, n), peaks (n,), max-norm residual)."""
    z, _, ok = point_on_branch(problem, params, z_guess, row, row @ z_guess, 1e-12)
    trajectory = problem.trajectory(z, params, n_samples)
    return z, ok, trajectory, peak_abs(trajectory), jnp.max(jnp.abs(problem.residual(z, params)))


def cycle_on_branch(
    problem: PeriodicOrbitProblem, params, branch: Branch, alpha_deg: float, n_samples: int = 512
) -> Cycle:
    """The stable cycle of ``branch`` at ``alpha_deg``: Newton at fixed α from the nearest stable
    branch point, then the orbit sampled at ``n_samples`` times.

    **Arguments:**
    - ``problem``: the branch's shooting problem (:func:`wing_rock_problem`).
    - ``params``: the aircraft's parameters (:func:`wing_rock_params`).
    - ``branch``: a wing-rock :class:`~wingrock_jax.Branch` (λ = α [deg]).
    - ``alpha_deg``: the angle of attack [deg], within 0.5 deg of a stable part of the branch.
    - ``n_samples``: the number of samples over one period.

    **Returns:** the :class:`Cycle`.

    **Raises:** ``ValueError`` when the branch has no stable point within 0.5 deg of
    ``alpha_deg``; ``SolverError`` when Newton fails."""
    candidates = np.nonzero(branch.stable & (np.abs(branch.lam - alpha_deg) < 0.5))[0]
    if candidates.size == 0:
        raise ValueError(f"alpha_deg must lie within 0.5 deg of a stable part of the branch, got {alpha_deg:g}")
    k = int(candidates[np.argmin(np.abs(branch.lam[candidates] - alpha_deg))])
    z_guess = jnp.asarray(np.concatenate([branch.x0[k], [branch.period[k], alpha_deg]]))
    row = jnp.zeros(problem.n + 2).at[-1].set(1.0)
    # Newton on the shooting system with α pinned (row and value are array arguments: one
    # compiled corrector per problem serves every α).
    z, ok, traj, peaks, residual = model_program("cycle-on-branch", _cycle_at, problem, params, z_guess, row, n_samples)
    if not bool(ok):
        raise SolverError(f"shooting Newton did not converge at alpha_deg = {alpha_deg:g}")
    stable = bool(np.all(branch.stable[max(k - 1, 0) : k + 2]))
    return Cycle(np.asarray(z), np.asarray(traj), np.asarray(peaks), stable, bool(ok), float(residual))


STAGES = {  # key: description; a stage uses only results of earlier stages in its chain
    "root_locus": "root locus of the Dutch-roll pair (Fig. 1)",
    "lateral": "basic model: Hopf point and periodic branch (Figs. 2-3)",
    "basic_cycle": "basic model: cycle at 14.3 deg",
    "aug_tau2": "augmented model, ω = 4.8, phase τ2(0) = 0 (Fig. 5)",
    "aug_4.8": "augmented model, ω = 4.8: branch and folds (Figs. 4, 6)",
    "aug_cycle": "augmented model, ω = 4.8: cycle at 14.3 deg (Figs. 7-8)",
    "detuning": "augmented model, ω = 4.5, 4.2, 5.04: detuning (Figs. 9-10)",
    "design": "design chart: 64 branches over (ω, δ), jumps simulated past torus points (Fig. 11)",
}
# Two chains of stages of about equal cost, independent of each other: run side by side in two
# threads, the XLA compilations (which release the GIL; most of a cold run) of one overlap the
# other (two worker processes, which would also overlap the Python tracing, are not faster).
CHAINS = (("root_locus", "lateral", "basic_cycle", "aug_tau2"), ("aug_4.8", "aug_cycle", "detuning", "design"))


def check_chunk_size(chunk_size) -> int:
    """``chunk_size`` as an int >= 1, or a one-line ``ValueError``."""
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, (int, np.integer)) or chunk_size < 1:
        raise ValueError(f"chunk-size must be an integer >= 1, got {chunk_size!r}")
    return int(chunk_size)


def compute(console: Console | None = None, *, threads: bool = True, chunk_size: int = DEFAULT_CHUNK) -> PaperResults:
    """Every computation of the paper, once, with a progress line per stage.

    ``threads``: run the two chains of stages (basic model and τ2 branch; augmented model) in two
    threads (default), else one after the other. ``chunk_size``: members per compiled call of the
    design-chart sweep (:func:`wingrock_jax.wingrock.sweep`; 1, the default, reuses the
    single-branch program; a larger batch compiles its own program, and needs more memory).
    """
    check_chunk_size(chunk_size)
    settings = {"chunk_size": int(chunk_size)}
    console = console or Console()
    timings, results = {}, {}
    columns = (SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn())
    with Progress(*columns, console=console, transient=False) as progress:
        tasks = {key: progress.add_task(text, total=1, start=False) for key, text in STAGES.items()}

        def report(event: str, key: str) -> None:
            if event == "start":
                progress.start_task(tasks[key])
            else:
                progress.update(tasks[key], completed=1)
                progress.stop_task(tasks[key])

        if threads:
            with ThreadPoolExecutor(max_workers=len(CHAINS)) as pool:
                chain_outputs = list(pool.map(lambda chain: _run_chain(chain, report, settings), CHAINS))
        else:
            chain_outputs = [_run_chain(chain, report, settings) for chain in CHAINS]
    for chain_results, chain_timings in chain_outputs:
        results.update(chain_results)
        timings.update(chain_timings)
    augmented = {NOMINAL_OMEGA: results["aug_4.8"], **results["detuning"]}
    alpha_deg, pair, hopf = results["root_locus"]
    return PaperResults(
        root_locus_alpha_deg=alpha_deg,
        root_locus_pair=pair,
        lateral_hopf=hopf,
        lateral=results["lateral"],
        augmented={w: augmented[w] for w in SUMMARY_OMEGAS},
        augmented_tau2=results["aug_tau2"],
        basic_cycle=results["basic_cycle"],
        augmented_cycle=results["aug_cycle"],
        design_records=results["design"],
        timings=timings,
    )


def _run_chain(chain, report, settings) -> tuple[dict, dict]:
    """Run the stages of ``chain`` in order; ``report(event, key)`` with event "start" / "done".
    Returns (results, timings [s]) by stage."""
    results, timings = {}, {}
    for key in chain:
        report("start", key)
        start = time.perf_counter()
        results[key] = _stage(key, results, settings)
        timings[key] = time.perf_counter() - start
        report("done", key)
    return results, timings


def _stage(key: str, done: dict, settings: dict):
    delta, eps = NOMINAL_DELTA, NOMINAL_EPS
    if key == "root_locus":
        info = get_model("lateral")
        alpha_deg = np.linspace(*ROOT_LOCUS_DEG)
        args = (info.vector_field, jnp.zeros(info.dim), wing_rock_params(ORBIT_ALPHA_DEG), "alpha", alpha_deg * DEG)
        eigs = stored_call("root_locus", package_digest(), sorted_eigenvalues, args)  # the package's model
        return alpha_deg, np.asarray(eigs)[:, -1], wing_rock_hopf_record("lateral")
    if key == "lateral":
        return wing_rock_branch("lateral")
    if key == "basic_cycle":
        return cycle_on_branch(
            wing_rock_problem("lateral"), wing_rock_params(ORBIT_ALPHA_DEG), done["lateral"], ORBIT_ALPHA_DEG
        )
    if key == "aug_4.8":
        return wing_rock_branch("augmented", NOMINAL_OMEGA, delta, eps)
    if key == "aug_cycle":
        params = wing_rock_params(ORBIT_ALPHA_DEG, NOMINAL_OMEGA, delta, eps)
        return cycle_on_branch(wing_rock_problem("augmented"), params, done["aug_4.8"], ORBIT_ALPHA_DEG)
    if key == "aug_tau2":
        return wing_rock_branch("augmented", NOMINAL_OMEGA, delta, eps, phase="tau2")
    if key == "detuning":
        return {w: wing_rock_branch("augmented", w, delta, eps) for w in SUMMARY_OMEGAS if w != NOMINAL_OMEGA}
    if key == "design":
        design = grid(DESIGN_OMEGAS, DESIGN_DELTAS, (eps,))
        return sweep(*design, chunk_size=settings["chunk_size"], max_folds=MAX_FOLDS).records()
    raise ValueError(f"unknown stage {key!r}")


# --------------------------------------------------------------------------- figures

ROLL = aircraft_figures.peak_deg(1, r"roll $\varphi$")
TAU1 = aircraft_figures.peak_deg(4, r"$\tau_1$")
OMEGA_COLORS = {4.2: "tab:blue", 4.5: "tab:green", 4.8: "black"}
ALPHA_WINDOW_DEG = (12.0, 16.5)  # the continuation window, also the figures' α range
ZOOM_OMEGA_45_DEG = (13.3, 13.5)  # Fig. 9's inset: the ω = 4.5 branch, from its fold to the Hopf point


def write_figures(res: PaperResults, out: Path, fmt: str = "png") -> list[Path]:
    """Draw Figs. 1–10 into ``out`` as ``fig01_*.<fmt>`` … ``fig10_*.<fmt>``, and the design chart
    as ``fig11_design_chart.<fmt>``; returns the paths."""
    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in figures(res).items():
        path = out / f"{name}.{fmt}"
        save_figure(fig, path)
        paths.append(path)
    return paths


def figures(res: PaperResults) -> dict:
    """Figs. 1–11 as matplotlib Figures, by file name (without suffix)."""
    nominal = res.augmented[NOMINAL_OMEGA]
    w = NOMINAL_OMEGA
    win = dict(xlim=ALPHA_WINDOW_DEG)
    detuned = [res.augmented[v] for v in DETUNING_OMEGAS]
    detuned_labels = [_omega_label(v, res.augmented[v]) for v in DETUNING_OMEGAS]
    detuned_colors = [OMEGA_COLORS[v] for v in DETUNING_OMEGAS]
    return {
        "fig01_root_locus": aircraft_figures.root_locus_figure(
            res.root_locus_alpha_deg,
            res.root_locus_pair,
            res.lateral_hopf["alpha_deg"],
            res.lateral_hopf["frequency_rad_s"],
            title=r"Fig. 1  Root locus of the Dutch-roll poles (basic model), $\alpha$ = 0 to 20 deg",
        ),
        "fig02_basic_peak_roll": aircraft_figures.bifurcation_figure(
            [res.lateral], ROLL, **win, title="Fig. 2  Basic model: peak roll amplitude (normal wing rock)"
        ),
        "fig03_basic_frequency": aircraft_figures.bifurcation_figure(
            [res.lateral], aircraft_figures.FREQUENCY, **win, title="Fig. 3  Basic model: limit-cycle frequency"
        ),
        "fig04_augmented_peak_roll": aircraft_figures.bifurcation_figure(
            [nominal],
            ROLL,
            jumps=True,
            **win,
            title=f"Fig. 4  Augmented model (ω = {w}, δ = 0.2, ε = 1): peak roll amplitude",
        ),
        "fig05_augmented_peak_tau1": aircraft_figures.bifurcation_figure(
            [res.augmented_tau2],
            TAU1,
            **win,
            title=rf"Fig. 5  Augmented model (ω = {w}): peak $\tau_1$, phase condition $\tau_2(0) = 0$",
        ),
        "fig06_augmented_frequency": aircraft_figures.bifurcation_figure(
            [nominal],
            aircraft_figures.FREQUENCY,
            **win,
            hlines=[(w / 2, "tab:red", f"ω/2 = {w / 2:g} rad/s")],
            title=f"Fig. 6  Augmented model (ω = {w}): limit-cycle frequency",
        ),
        "fig07_orbit_p_beta": _orbit(res.augmented_cycle, 0, r"sideslip $\beta$ [deg]", r"Fig. 7  $p$–$\beta$"),
        "fig08_orbit_p_tau1": _orbit(res.augmented_cycle, 4, r"oscillator $\tau_1$ [deg]", r"Fig. 8  $p$–$\tau_1$"),
        "fig09_detuning_peak_roll": aircraft_figures.bifurcation_figure(
            detuned,
            ROLL,
            jumps=True,
            labels=detuned_labels,
            colors=detuned_colors,
            **win,
            zoom=(DETUNING_OMEGAS.index(4.5), ZOOM_OMEGA_45_DEG),
            title="Fig. 9  Detuning the oscillator (δ = 0.2, ε = 1): peak roll amplitude",
        ),
        "fig10_detuning_twice_frequency": aircraft_figures.bifurcation_figure(
            detuned,
            aircraft_figures.TWICE_FREQUENCY,
            labels=detuned_labels,
            colors=detuned_colors,
            **win,
            hlines=[(v, OMEGA_COLORS[v], f"ω = {v} rad/s") for v in DETUNING_OMEGAS],
            title=r"Fig. 10  Detuning: twice the limit-cycle frequency $2\,\omega_{LC}$; dotted lines: each $\omega$",
        ),
        "fig11_design_chart": sweep_plots.design_chart(res.design_records, eps=NOMINAL_EPS),
    }


OUTPUT_NAME = re.compile(r"(summary\.json|fig\d\d_\w+\.(png|pdf|svg))")


def is_output(name: str) -> bool:
    """Whether a file name is one :func:`reproduce` writes (``summary.json``, ``figNN_*.<fmt>``)."""
    return OUTPUT_NAME.fullmatch(name) is not None


def _omega_label(omega: float, branch: Branch) -> str:
    n = len(branch.folds)
    return f"ω = {omega}: {branch.metadata['hopf']['criticality']} Hopf, {n} fold{'s' if n != 1 else ''}"


def _orbit(cycle: Cycle, x_index: int, x_label: str, number: str):
    alpha, period = cycle.z[-1], cycle.z[-2]
    return aircraft_figures.orbit_figure(
        cycle.trajectory,
        x_index,
        2,
        x_label=x_label,
        y_label="roll rate $p$ [deg/s]",
        title=f"{number} projection of the stable large cycle, augmented model\n"
        f"(ω = {NOMINAL_OMEGA}, δ = 0.2, ε = 1) at α = {alpha:g} deg, period T = {period:.3f} s",
    )


# --------------------------------------------------------------------------- summary


def _maxima_per_period(signal: np.ndarray) -> int:
    """Number of local maxima of a periodic sampled signal over one period."""
    return int(np.sum((signal > np.roll(signal, 1)) & (signal >= np.roll(signal, -1))))


def _cycle_record(cycle: Cycle, state_names) -> dict:
    info = get_model("lateral")
    n = cycle.trajectory.shape[1]
    return {
        "alpha_deg": float(cycle.z[n + 1]),
        "period_s": float(cycle.z[n]),
        "frequency_rad_s": 2.0 * math.pi / float(cycle.z[n]),
        "peak_roll_deg": math.degrees(float(cycle.peaks[info.roll_index])),
        "peak_beta_deg": math.degrees(float(cycle.peaks[info.beta_index])),
        "stable": cycle.stable,
        "converged": cycle.converged,
        "shooting_residual": cycle.residual,
        "maxima_per_period": {name: _maxima_per_period(cycle.trajectory[:, i]) for i, name in enumerate(state_names)},
    }


def summary(res: PaperResults) -> dict:
    """The numbers the paper's argument rests on, in degrees, seconds and rad/s."""
    per_omega = []
    for w, branch in res.augmented.items():
        folds = [special_record(sp) | {"two_omega_lc_rad_s": 4.0 * math.pi / sp.period} for sp in branch.folds]
        per_omega.append(
            {
                "omega": w,
                "delta": NOMINAL_DELTA,
                "eps": NOMINAL_EPS,
                "hopf": branch.metadata["hopf"],
                "folds": folds,
                "n_folds": len(folds),
                "hysteresis_deg": hysteresis_window(branch),
                "branch": {
                    "n_points": len(branch),
                    "alpha_min_deg": float(branch.lam.min()),
                    "alpha_max_deg": float(branch.lam.max()),
                    "termination": branch.termination,
                },
            }
        )
    nominal_folds = res.augmented[NOMINAL_OMEGA].folds
    tau2_folds = res.augmented_tau2.folds
    first = nominal_folds[0] if nominal_folds else None
    return {
        "paper": "Ananthkrishnan & Sudhakar, J. Guidance 19(3), 1996",
        "units": {"alpha": "deg", "period": "s", "frequency": "rad/s", "peaks": "deg"},
        "hopf": res.lateral_hopf,
        "basic_cycle": _cycle_record(res.basic_cycle, res.lateral.state_names),
        "augmented_cycle": _cycle_record(res.augmented_cycle, res.augmented[NOMINAL_OMEGA].state_names),
        "augmented": per_omega,
        "first_fold_resonance": None
        if first is None
        else {
            "omega": NOMINAL_OMEGA,
            "alpha_deg": first.lam,
            "two_omega_lc_rad_s": 4.0 * math.pi / first.period,
            "ratio_to_omega": 4.0 * math.pi / first.period / NOMINAL_OMEGA,
        },
        "tau2_phase_branch": {
            "folds_alpha_deg": [sp.lam for sp in tau2_folds],
            "max_distance_from_p_phase_deg": (
                max(abs(a.lam - b.lam) for a, b in zip(tau2_folds, nominal_folds))
                if len(tau2_folds) == len(nominal_folds) and nominal_folds
                else None
            ),
        },
        "design_sweep": {
            "eps": NOMINAL_EPS,
            "records": [_design_entry(r) for r in res.design_records],
        },
        "timings_s": res.timings,
    }


def _design_entry(rec: dict) -> dict:
    """A sweep record cut down for the summary: parameters, fold α, hysteresis and jump (and why
    they are missing, where they are)."""
    return {
        "omega": rec["params"]["omega"],
        "delta": rec["params"]["delta"],
        "folds_alpha_deg": [f["alpha_deg"] for f in rec["folds"]],
        "criticality": (rec.get("hopf") or {}).get("criticality"),
        "hysteresis_width_deg": rec["hysteresis_width_deg"],
        "jump": rec["jump"],
        "jump_size_deg": rec["jump_size_deg"],
        "termination": rec["termination"],
        "jump_alpha_deg": rec.get("jump_alpha_deg"),
        "jump_from": rec.get("jump_from"),
        "first_loss": rec.get("first_loss"),
        "missing_reason": rec.get("missing_reason"),
    }


class _EscapedTable(Table):
    """A rich Table whose cells are plain text: "[deg]" is a unit, not a markup tag."""

    def add_row(self, *cells, **kwargs) -> None:
        super().add_row(*(escape(c) for c in cells), **kwargs)


def print_table(record: dict, console: Console) -> None:
    """The summary as a readable table, with the AUTO-07p / paper reference where there is one."""
    table = _EscapedTable(title="wing rock: key numbers (δ = 0.2, ε = 1.0)", box=box.SIMPLE_HEAD)
    for col, style in (("quantity", "bold"), ("computed", "cyan"), ("AUTO-07p / paper", "green")):
        table.add_column(col, style=style)
    h = record["hopf"]
    table.add_row("Hopf point α [deg]", f"{h['alpha_deg']:.6f}", f"{REFERENCE['hopf_alpha_deg']:.6f}")
    table.add_row("Hopf frequency [rad/s]", f"{h['frequency_rad_s']:.6f}", f"{REFERENCE['hopf_frequency_rad_s']:.6f}")
    table.add_row(
        "basic model, l1 / criticality", f"{h['lyapunov_coefficient']:.4g}  {h['criticality']}", "normal wing rock"
    )
    c, ref = record["basic_cycle"], REFERENCE["basic_cycle"]
    table.add_row("basic cycle at 14.3°: T [s]", f"{c['period_s']:.6f}", f"{ref['period_s']:.6f} (paper 2.6)")
    table.add_row(
        "   peak β / peak φ [deg]",
        f"{c['peak_beta_deg']:.4f} / {c['peak_roll_deg']:.4f}",
        f"{ref['peak_beta_deg']:.4f} / {ref['peak_roll_deg']:.4f} (paper ~5 / ~35)",
    )
    for entry in record["augmented"]:
        w = entry["omega"]
        hh = entry["hopf"]
        folds = ", ".join(f"{f['alpha_deg']:.6f}" for f in entry["folds"]) or "none"
        refs = ", ".join(f"{a:.6f}" for a in REFERENCE["folds_alpha_deg"].get(w, [])) or "none"
        table.add_row(f"ω = {w}: l1 / criticality", f"{hh['lyapunov_coefficient']:.4g}  {hh['criticality']}", "")
        table.add_row(f"ω = {w}: folds α [deg]", folds, refs)
    ff = record["first_fold_resonance"]
    if ff:
        table.add_row("first fold (ω = 4.8): 2ω_LC [rad/s]", f"{ff['two_omega_lc_rad_s']:.4f}", "≈ ω = 4.8 (paper)")
    console.print(table)


def reproduce(out, fmt: str = "png", console: Console | None = None, *, chunk_size: int = DEFAULT_CHUNK) -> dict:
    """Reproduce the paper: compute everything, write the eleven figures and ``summary.json``.

    It prints the table of key numbers next to AUTO-07p's and where the files are. Everything
    is checked before computing. The new set is drawn into a temporary folder beside ``out``
    that then replaces ``out`` as a whole (:func:`wingrock_jax.outputs.staged_folder`): an
    interrupted or failed run leaves the old set whole, and no temporary folder.

    **Arguments:**
    - ``out``: the output folder: new, empty, or holding only outputs of an earlier run
      (:func:`is_output`), in a parent folder that exists and is writable.
    - ``fmt``: the figures' format, ``"png"``, ``"pdf"`` or ``"svg"``.
    - ``console``: the ``rich`` console for the progress and the table; ``None`` for one that
      stays wide when piped.
    - ``chunk_size``: members per compiled call of the design-chart sweep, an integer ≥ 1 (see
      :func:`compute`).

    **Returns:** the summary dict written to ``summary.json`` (with ``figures``, the file
    names, and ``timings_s``, the stage times of this run in seconds).

    **Raises:** ``ValueError`` (one line) for another format, a ``chunk_size`` < 1, or an
    ``out`` that cannot be written or holds other files.
    """
    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    check_chunk_size(chunk_size)
    console = console or wide_when_piped()
    out = Path(out)
    check_output("out", out, "dir")
    check_replaceable_folder("out", out, is_output)
    start = time.perf_counter()
    res = compute(console, chunk_size=chunk_size)
    with console.status("drawing figures"), staged_folder(out) as staging:
        t = time.perf_counter()
        paths = write_figures(res, staging, fmt)
        res.timings["figures"] = time.perf_counter() - t
        record = summary(res)
        record["figures"] = [p.name for p in paths]
        record["timings_s"]["total"] = time.perf_counter() - start
        write_text(staging / "summary.json", json_text(record))
    print_table(record, console)
    console.print(
        f"[bold]{len(paths)} figures and summary.json written to[/bold] {out.resolve()} "
        f"({record['timings_s']['total']:.1f} s)"
    )
    return record
