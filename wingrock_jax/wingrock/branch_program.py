"""The whole periodic branch of a wing-rock model as one compiled, stored program.

For one oscillator parameter set (ω, δ, ε) the program

1. locates the Hopf point of the trivial state (:func:`hopf_newton`, from one guess shared by
   every parameter set: the trivial state's Hopf α and frequency do not depend on the
   oscillator, its first Lyapunov coefficient does);
2. builds and corrects a small cycle next to it (:func:`hopf_start`, a traceable equivalent of
   :func:`~wingrock_jax.periodic.start_from_hopf`);
3. continues the periodic branch (:func:`~wingrock_jax.periodic.continue_periodic`, adaptive
   steps);
   locating its special points on the way (folds, period doublings, torus points: zeros of
   their test functions, found by the continuation's own corrector), and gathers the first
   ``max_folds`` into padded slots, folds first (:func:`~wingrock_jax.periodic.located_points`);
5. finds the jump: the α where the small-amplitude attractor disappears with α increasing (the
   Hopf point when it is subcritical, else the first fold) and the stable large cycle at that α
   on the branch after the last fold, corrected with α pinned by the continuation's own
   corrector once the branch has ended (:class:`UpperCycle`: one copy of the corrector and its
   Jacobian in the program).

:func:`wing_rock_branch` runs it for one parameter set; :mod:`wingrock_jax.wingrock._sweep` runs it under
``jax.vmap`` for batches, one batch per device at a time. One program for both means batch members equal
single branches by construction.

Why one program, exported: tracing and lowering these nested loops around the integrator and its
forward derivatives takes seconds per program even when JAX's persistent cache holds the
compiled code. So each program is traced once, exported with ``jax.export``
and stored beside the compilation cache (:mod:`wingrock_jax.program_store`: jax.export's own
serialisation, a header with key, format version and checksum), keyed by its configuration,
shapes, devices and a hash of this package's source; a fresh process loads it and skips
tracing. A damaged or mismatched entry is dropped with a warning and rebuilt; a store that
cannot be written falls back to tracing.
"""

import dataclasses
import functools
import io
import math
import zipfile

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import linalg
from .._continuation import ContinuationOptions, Past, sign_changes
from .._params_access import set_param
from ..bifurcations import KINDS, LocatedPoints
from ..branch import Branch
from ..errors import SolverError
from ..hopf import HopfPoint, lyapunov_coefficient, solve_hopf_system
from ..parameter_derivatives import fold_parameter_derivatives, growth_rate_gradient, hopf_parameter_derivatives
from ..periodic import (
    amplitude_index,
    first_cycle_of,
    hopf_start,
    is_stable,
    located_jacobians,
    located_slots,
    orbit_peaks,
    periodic_branch,
    raw_to_branch,
)
from ..program_store import load_checked, package_digest, store_dir, store_entry, stored_call
from ..results import Status
from ..shooting import PeriodicOrbitProblem
from ..validation import first_cycle_values, point_and_tangent, point_start
from .defaults import OSCILLATOR
from .jump import jump_alpha
from .models import get_model, wing_rock_params
from .problem import N_STEPS, default_options, wing_rock_hopf, wing_rock_problem
from .ranges import ALPHA_MAX_DEG, ALPHA_MIN_DEG, check_alpha_window
from .records import hopf_record_from_values


class HopfGuess(eqx.Module):
    """The shared starting guess of the Hopf system: x (n,), λ [rad], frequency, q (n,) complex."""

    x: jax.Array
    lam: jax.Array
    omega: jax.Array
    q: jax.Array


def hopf_newton(
    vector_field,
    params,
    parameter: str,
    guess: HopfGuess,
    leaves: tuple[str, ...] = (),
    *,
    tol: float = 1e-13,
    max_iter: int = 40,
):
    """The Hopf point near ``guess`` (the core's :func:`~wingrock_jax.hopf.solve_hopf_system`),
    and dλ/dθ there for the parameter ``leaves`` (:func:`hopf_parameter_derivatives`, a dict).

    The Lyapunov coefficient and the derivatives (LAPACK solves, once per member) run member by
    member under ``vmap`` (:func:`wingrock_jax.linalg.one_by_one`: batched LAPACK calls
    deadlocked sharded sweeps).
    """
    x, lam, frequency, q, sol = solve_hopf_system(
        vector_field, params, parameter, guess.x, guess.lam, guess.omega, guess.q, tol=tol, max_steps=max_iter
    )
    p_at = set_param(params, parameter, lam)

    @linalg.one_by_one
    def coefficients(x, p_at, frequency, q):
        l1, q, p = lyapunov_coefficient(vector_field, x, p_at, frequency, q)
        return l1, q, p, growth_rate_gradient(vector_field, x, p_at, q, p, (parameter, *leaves))

    l1, q, p, gradient = coefficients(x, p_at, frequency, q)
    hopf = HopfPoint(x, lam, frequency, q, p, l1, gradient[parameter], sol.result)
    return hopf, hopf_parameter_derivatives(gradient, parameter)


class Restart(eqx.Module):
    """Where the branch starts (inputs of the program, so a restart loads the same program): NaN
    everywhere for the small cycle next to the Hopf point; else a point of a branch and the
    branch's unit tangent there, (n + 2,) each in the program's unknowns (x0 [rad, rad/s], T [s],
    α [deg]), and ``first_cycle`` (2,), the (amplitude, period) of that branch's first cycle
    from its Hopf point, which its test of a return to the Hopf point measures against."""

    z: jax.Array
    tangent: jax.Array
    first_cycle: jax.Array

    @classmethod
    def from_hopf(cls, n: int) -> "Restart":
        """No restart: the branch of an ``n``-state model starts next to its Hopf point."""
        return cls(np.full(n + 2, np.nan), np.full(n + 2, np.nan), np.full(2, np.nan))


class Config(eqx.Module):
    """The program's configuration. Its array leaves (the continuation options' float settings:
    step sizes, α window, tolerances; the :class:`Restart`) are inputs of the program; the rest
    is static, and its repr is part of the stored program's key, so a new α window, step size or
    start loads the same stored program."""

    problem: PeriodicOrbitProblem
    options: ContinuationOptions
    amplitude_index: int = eqx.field(static=True)
    max_folds: int = eqx.field(static=True)
    restart: Restart
    derivative_leaves: tuple = eqx.field(static=True, default=OSCILLATOR)  # dλ/dθ of folds and Hopf
    part: str = eqx.field(static=True, default="branch")  # the whole branch, or "hopf": its Hopf point


class UpperCycle(eqx.Module):
    """The jump of a branch from its Hopf point (``subcritical``: its first Lyapunov coefficient
    is positive; ``hopf_alpha`` [deg]), as the continuation's ``finish``: the guess of the stable
    large cycle at the jump α on the branch after its last fold, and the row pinning α there."""

    subcritical: jax.Array
    hopf_alpha: jax.Array

    def jump(self, past: Past):
        """``(jump α [deg], has_jump, found, guess (n + 2,))``: the jump α (:func:`jump_alpha`),
        whether there is one, whether a stable segment after the last fold crosses it, and the
        interpolated point there. Traceable."""
        cap = past.special.shape[0]
        index = jnp.arange(cap)
        is_fold = (past.special == KINDS.index("fold")) & (index < past.count)
        n_folds = jnp.sum(is_fold)
        first, last = jnp.argmax(is_fold), cap - 1 - jnp.argmax(is_fold[::-1])
        jump, has_jump = jump_alpha(self.subcritical, self.hopf_alpha, past.z[first, -1], n_folds)
        last = jnp.where(n_folds > 0, last, 0)
        lam = past.z[:, -1]
        stable = is_stable(past.monitor["multipliers"])
        k = index[:-1]
        cross = (k >= last) & (k + 1 < past.count) & ((lam[:-1] - jump) * (lam[1:] - jump) <= 0)
        cross = cross & stable[:-1] & stable[1:]
        k_up = jnp.argmax(cross)
        s = jnp.clip((jump - lam[k_up]) / (lam[k_up + 1] - lam[k_up]), 0.0, 1.0)
        return jump, has_jump, jnp.any(cross), past.z[k_up] + s * (past.z[k_up + 1] - past.z[k_up])

    def __call__(self, past: Past, args):
        jump, has_jump, found, guess = self.jump(past)
        e_lam = jnp.zeros(guess.shape[0]).at[-1].set(1.0)
        return jnp.where(has_jump & found, guess, jnp.nan), e_lam, jump


def _hopf(config: Config, params, guess: HopfGuess):
    """The Hopf point from the shared guess, its dλ/dθ in degrees, and whether it converged
    next to the guess."""
    problem = config.problem
    hopf, derivatives = hopf_newton(problem.vector_field, params, problem.parameter, guess, config.derivative_leaves)
    ok = hopf.converged & jnp.isfinite(hopf.lam) & (jnp.abs(hopf.lam - guess.lam) < 1e-3)
    return hopf, {k: d / problem.parameter_scale for k, d in derivatives.items()}, ok


def hopf_member(config: Config, params, guess: HopfGuess):
    """The Hopf point alone, the branch program's first step (``Config.part`` "hopf", for
    ``wingrock hopf``): a dict of arrays."""
    hopf, hopf_derivatives, ok = _hopf(config, params, guess)
    return {
        "hopf_alpha_deg": hopf.lam / config.problem.parameter_scale,
        "hopf_frequency": hopf.frequency,
        "lyapunov_coefficient": hopf.lyapunov_coefficient,
        "hopf_derivatives": hopf_derivatives,
        "outcome": jnp.where(ok, Status.CONVERGED, Status.HOPF_FAILED),
    }


def member(config: Config, params, guess: HopfGuess):
    """The whole computation for one parameter set (module docstring); a dict of arrays."""
    problem, opts = config.problem, config.options
    hopf, hopf_derivatives, hopf_ok = _hopf(config, params, guess)
    z_guess, direction, index_ok = hopf_start(problem, params, hopf, config.amplitude_index)
    restart = config.restart
    restarted = jnp.all(jnp.isfinite(restart.z))  # from a point of a branch, the way it went there
    z_guess = jnp.where(restarted, restart.z, z_guess)
    direction = jnp.where(restarted, restart.tangent, direction)
    index_ok = index_ok | restarted
    z_guess = jnp.where(hopf_ok & index_ok, z_guess, jnp.nan)  # a failed start ends that branch at once
    subcritical = hopf.lyapunov_coefficient > 0
    alpha_h = hopf.lam / problem.parameter_scale
    upper = UpperCycle(subcritical, alpha_h)
    raw = periodic_branch(
        problem, params, z_guess, direction, opts, config.amplitude_index, origin=restart.first_cycle, finish=upper
    )
    start_ok = hopf_ok & index_ok & (raw.count > 0)

    codes, index, z_fold, used = located_slots(raw, config.max_folds)
    fold = KINDS.index("fold")
    fold_derivatives = jax.vmap(
        linalg.one_by_one(  # an SVD per fold: see hopf_newton
            lambda z, jac, params: fold_parameter_derivatives(
                problem.residual, z, jac, params, config.derivative_leaves
            )
        ),
        in_axes=(0, 0, None),
    )(z_fold, located_jacobians(raw, index), params)

    # The jump: where the small attractor disappears as α increases, and the stable large
    # cycle at that α on the branch after the last fold (the continuation's final solve).
    jump, has_jump, up_found, _ = upper.jump(Past(raw.z, raw.monitor, raw.special, raw.count))
    has_jump = start_ok & has_jump
    z_up = raw.final
    up_ok = has_jump & up_found & raw.final_converged
    # the peaks of the located points and of the upper cycle: one vmapped integration
    peaks = orbit_peaks(problem, params, jnp.concatenate([z_fold, z_up[None]]))
    # A member's outcome (``SweepResult.outcome``): a Status code.
    outcome = jnp.where(~hopf_ok, Status.HOPF_FAILED, jnp.where(~start_ok, Status.START_FAILED, Status.CONVERGED))
    return {
        "hopf_alpha_deg": alpha_h,
        "hopf_frequency": hopf.frequency,
        "lyapunov_coefficient": hopf.lyapunov_coefficient,
        "hopf_derivatives": hopf_derivatives,
        "outcome": outcome,
        "raw": raw,
        "n_fold_brackets": sign_changes(raw, fold),
        "points": LocatedPoints(codes, index, z_fold, used, peaks[:-1], {"dlam_dparams": fold_derivatives}),
        "jump_alpha_deg": jump,
        "has_jump": has_jump,
        "upper_z": z_up,
        "upper_ok": up_ok,
        "upper_peaks": peaks[-1],
    }


def split(config: Config) -> tuple[Config, Config]:
    """(static, runtime) parts of ``config``: ``runtime`` holds its array leaves (the program's
    inputs), ``static`` the rest (the program's key)."""
    runtime, static = eqx.partition(config, eqx.is_array)
    return static, runtime


def traced_program(static: Config, batched: bool):
    """The jitted program on ``(params, guess, runtime)``: one parameter set, or a batch (leading
    axis of params and guess; one ``runtime`` for all) under ``vmap``. A batch runs on the device
    its inputs are on; :mod:`wingrock_jax.wingrock._sweep` feeds every device its own batches
    (one thread per device), so no program spans devices."""

    part = hopf_member if static.part == "hopf" else member

    def body(params, guess, runtime):
        return part(eqx.combine(runtime, static), params, guess)

    return jax.jit(jax.vmap(body, in_axes=(0, 0, None)) if batched else body)


def run(config: Config, batched: bool, args, place=lambda leaves: leaves):
    """Run the program (:func:`traced_program`) on ``args = (params, guess)`` (batched along a
    leading axis when ``batched``) and the runtime part of ``config``; ``place`` puts the flat
    leaves on a device. Returns the output tree. The program is loaded from the store when it is
    there (module docstring), else traced and stored; the entry does not depend on the device
    (every device and process loads the same one), nor on the runtime values."""
    static, runtime = split(config)
    fingerprint = repr((static, bool(batched), package_digest()))
    return stored_call(static.part, fingerprint, traced_program(static, batched), (*args, runtime), store_dir(), place)


@functools.cache
def shared_guess(model: str) -> HopfGuess:
    """The trivial state's Hopf point at the nominal parameters (stored, per model and source;
    read once per process). Every parameter set starts its own Hopf Newton from it: the point
    does not depend on the oscillator. A stored guess is used only when it passes its checksum
    and :func:`check_guess`; else it is dropped with a warning and rebuilt."""
    info = get_model(model)
    store = store_dir()
    key = f"hopf-{model}-{package_digest()}"
    file = None if store is None else store / f"{key}.npz"
    if file is not None:
        guess = load_checked(file, key, lambda payload: check_guess(_guess_from_npz(payload), info.dim))
        if guess is not None:
            return guess
    hopf = wing_rock_hopf(model).point
    guess = check_guess(HopfGuess(*(np.asarray(v) for v in (hopf.x, hopf.lam, hopf.frequency, hopf.q))), info.dim)
    if file is not None:
        buffer = io.BytesIO()
        np.savez(buffer, x=guess.x, lam=guess.lam, omega=guess.omega, q=guess.q)
        store_entry(file, key, buffer.getvalue())
    return guess


def _guess_from_npz(payload: bytes) -> HopfGuess:
    try:
        with np.load(io.BytesIO(payload)) as d:
            return HopfGuess(d["x"], d["lam"], d["omega"], d["q"])
    except (zipfile.BadZipFile, OSError, KeyError, ValueError) as err:
        raise ValueError(f"unreadable Hopf guess ({type(err).__name__})") from None


def check_guess(guess: HopfGuess, n: int) -> HopfGuess:
    """``guess`` if its values are usable: x (n,) and q (n,) complex, λ and frequency scalars,
    all finite, λ inside the data's validity range (|α| < 20 deg), frequency > 0 and q non-zero;
    else ``ValueError`` saying which check failed."""
    x, lam, omega, q = (np.asarray(v) for v in (guess.x, guess.lam, guess.omega, guess.q))
    if x.shape != (n,) or q.shape != (n,) or lam.shape != () or omega.shape != ():
        raise ValueError(f"Hopf guess has shapes x {x.shape}, lam {lam.shape}, omega {omega.shape}, q {q.shape}")
    if not all(np.all(np.isfinite(v)) for v in (x, lam, omega, q)):
        raise ValueError("Hopf guess holds non-finite values")
    if not (ALPHA_MIN_DEG < math.degrees(float(lam)) < ALPHA_MAX_DEG and float(omega) > 0 and np.any(q != 0)):
        raise ValueError(
            f"Hopf guess out of range: alpha {math.degrees(float(lam)):g} deg, frequency {float(omega):g} rad/s"
        )
    return HopfGuess(x.astype(np.float64), lam.astype(np.float64), omega.astype(np.float64), q.astype(np.complex128))


def configure(
    model: str, phase: str, n_steps: int, options: ContinuationOptions, max_folds: int, hopf_in_window: bool = True
):
    """(Config, shared HopfGuess) of a model's program; with ``hopf_in_window``, ``ValueError``
    when the α window of ``options`` does not contain the Hopf point."""
    problem = wing_rock_problem(model, phase, n_steps)
    guess = shared_guess(model)
    alpha_h = math.degrees(float(guess.lam))
    if hopf_in_window and not options.lam_min < alpha_h < options.lam_max:
        raise ValueError(
            f"alpha window [{options.lam_min:g}, {options.lam_max:g}] deg must contain the Hopf point at {alpha_h:.4f} deg"
        )
    j = amplitude_index(problem.phase_index, guess.q)
    return Config(problem, options, j, int(max_folds), Restart.from_hopf(problem.n)), guess


def branch_from_output(config: Config, params, out: dict, state_names, metadata: dict) -> Branch:
    """A :class:`Branch` from one program output: the special points it located (folds, period
    doublings, torus points), checked; a bracket beyond the slots located as usual."""
    return raw_to_branch(
        config.problem, params, out["raw"], state_names=state_names, metadata=metadata, located=out["points"]
    )


MAX_FOLDS = 4  # special-point slots of a single branch (folds first); the peaks of more are integrated after it


def wing_rock_hopf_record(model: str = "augmented", omega: float = 4.8, delta: float = 0.2, eps: float = 1.0) -> dict:
    """The Hopf point of the trivial state of a wing-rock model as its JSON record, from the
    stored Hopf program (the branch program's first step: in a fresh process nothing is traced).

    **Arguments:** ``model`` ("augmented" or "lateral"); ``omega`` [rad/s], ``delta``, ``eps``:
    the oscillator's frequency, damping and coupling (their ranges as
    :func:`~wingrock_jax.wingrock.models.wing_rock_params`).

    **Returns:** the record of :func:`~wingrock_jax.wingrock.records.hopf_record_from_values`
    (α [deg], frequency [rad/s], period [s], l1, criticality, status).

    **Raises:** ``ValueError`` (one line) for an unknown model or a parameter out of its range.
    """
    get_model(model)
    params = wing_rock_params(14.3, omega, delta, eps)
    config, guess = configure(model, "p", N_STEPS, default_options(), MAX_FOLDS)
    config = dataclasses.replace(config, part="hopf")
    out = jax.tree.map(np.asarray, run(config, False, (params, guess)))
    return hopf_record_from_values(out["hopf_alpha_deg"], out["hopf_frequency"], out["lyapunov_coefficient"])


def wing_rock_branch(
    model: str = "augmented",
    omega: float = 4.8,
    delta: float = 0.2,
    eps: float = 1.0,
    alpha_min_deg: float = 12.0,
    alpha_max_deg: float = 16.5,
    *,
    phase: str = "p",
    n_steps: int = N_STEPS,
    options: ContinuationOptions | None = None,
    start: tuple | None = None,
) -> Branch:
    """The periodic branch born at the Hopf point, continued in α within the window; or, with
    ``start``, that branch continued again from one of its points, the way it went there (as
    AUTO-07p restarts from a labelled solution).

    **Arguments:**
    - ``model``: "augmented" (6 states) or "lateral" (4 states).
    - ``omega`` [rad/s], ``delta``, ``eps``: the oscillator's frequency, damping and coupling.
    - ``alpha_min_deg``, ``alpha_max_deg``: the α window [deg]; it must contain the Hopf point.
    - ``phase``: the phase condition's state ("p": p(0) = 0, the paper's).
    - ``n_steps``: the integrator's fixed steps per period.
    - ``options``: :class:`~wingrock_jax.ContinuationOptions` (default
      :func:`~wingrock_jax.wingrock.problem.default_options` of the window).
    - ``start``: None, or ``(point, first_cycle)``: a special point of a branch of the same
      model, parameters and phase condition (a :class:`~wingrock_jax.SpecialPoint` with ``z``,
      (n + 2,) in the program's unknowns: x0 [rad, rad/s], T [s], α [deg], and
      ``extra["tangent"]``, that branch's unit tangent there) and that branch's
      ``metadata["first_cycle"]``. The window must contain the point. The same stored program
      runs either way.

    **Returns:** a :class:`~wingrock_jax.branch.Branch` with ``lam`` = α [deg], periods [s],
    peaks [rad], Floquet multipliers, stability and its located folds, period doublings and
    torus points (points of the branch); its metadata holds the Hopf record and
    ``"first_cycle"``: the (amplitude, period) of the first cycle from the Hopf point
    (amplitude: the orbit's peak Euclidean distance from the trivial state [rad, rad/s]).

    **Raises:** ``ValueError`` (one line) for bad input;
    :class:`~wingrock_jax.errors.SolverError` when the Hopf point or the first small cycle
    does not converge.
    """
    alpha_min_deg, alpha_max_deg = check_alpha_window(alpha_min_deg, alpha_max_deg)
    info = get_model(model)
    params = wing_rock_params(14.3, omega, delta, eps)
    options = options or default_options(alpha_min_deg, alpha_max_deg)
    config, guess = configure(model, phase, n_steps, options, MAX_FOLDS, hopf_in_window=start is None)
    if start is not None:
        config = dataclasses.replace(config, restart=_restart(start, config.problem, alpha_min_deg, alpha_max_deg))
    out = jax.tree.map(np.asarray, run(config, False, (params, guess)))
    if int(out["outcome"]) != Status.CONVERGED:
        raise SolverError(
            f"{Status(int(out['outcome'])).message} (model {model}, omega {omega:g}, delta {delta:g}, eps {eps:g})"
        )
    hopf = hopf_record_from_values(out["hopf_alpha_deg"], out["hopf_frequency"], out["lyapunov_coefficient"])
    meta = {
        "model": model,
        "params": {"omega": float(omega), "delta": float(delta), "eps": float(eps)},
        "hopf": hopf,
        "phase": phase,
        "n_steps": n_steps,
        "lam_name": "alpha_deg",
        "hopf_dlam_dparams": {k: float(d) for k, d in out["hopf_derivatives"].items()},
        "first_cycle": _first_cycle(config.restart, out["raw"]),
    }
    return branch_from_output(config, params, out, info.state_names, meta)


def _restart(start: tuple, problem: PeriodicOrbitProblem, alpha_min_deg: float, alpha_max_deg: float) -> Restart:
    """The :class:`Restart` of ``wing_rock_branch``'s ``start``, checked (one-line ValueErrors)."""
    point, first_cycle = start
    z, tangent = point_and_tangent(*point_start(point, "start's "), problem.n + 2, "start's point ")
    first_cycle = first_cycle_values(first_cycle, "start's first_cycle")
    alpha = float(z[-1])
    if not alpha_min_deg < alpha < alpha_max_deg:
        raise ValueError(
            f"alpha window [{alpha_min_deg:g}, {alpha_max_deg:g}] deg must contain the start at {alpha:.6f} deg"
        )
    return Restart(z, tangent, first_cycle)


def _first_cycle(restart: Restart, raw) -> list:
    """``[amplitude, period]`` of the branch's first cycle from its Hopf point: the restart's, or
    the branch's own first point's (:func:`~wingrock_jax.periodic.first_cycle_of`)."""
    if np.all(np.isfinite(restart.first_cycle)):
        return [float(v) for v in restart.first_cycle]
    return first_cycle_of(raw)
