"""Periodic branches: start at a Hopf point, continue, detect and locate bifurcations.

The core, :func:`continue_periodic`, is a pure jitted function of (problem, params, start), so a
batch of branches is ``jax.vmap`` of it over ``params`` (see :mod:`wingrock_jax._field_sweep`).
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._continuation import ORDINARY, ContinuationOptions, Past, RawBranch, continuation, newton_corrector
from .bifurcations import KINDS, LocatedPoints, complex_critical, interpolate_guess, is_inside_bracket, locate_jit
from .branch import Branch, SpecialPoint, trivial_multiplier_error
from .branch_points import branch_point_vector
from .errors import SolverError
from .hopf import HopfPoint, hopf_cycle_guess
from .integrators import FixedStepRK
from .results import Status
from .shooting import (
    PeriodicOrbitProblem,
    peak_abs,
    period_doubling_test,
    torus_test,
)

STABILITY_TOL = 1e-7  # |μ| above 1 + tol counts as unstable (the trivial multiplier excluded)
START_AMPLITUDE = 1e-3  # largest state component of the first small cycle (as start_from_hopf)


def is_stable(multipliers):
    """The one stability rule: every nontrivial Floquet multiplier (the trivial one is first)
    inside |μ| < 1 + :data:`STABILITY_TOL`. ``multipliers`` (..., n) -> bool (...); NumPy in,
    NumPy out; traceable."""
    xp = jnp if isinstance(multipliers, jax.Array) else np
    return xp.all(xp.abs(multipliers[..., 1:]) < 1.0 + STABILITY_TOL, axis=-1)


TRIVIAL_TOL = 1e-6  # |μ_trivial − 1| above this at a special point's bracket: status "inaccurate"
INTEGRATION_TOL = 1e-8  # step-doubling estimate of the flow's error, relative to 1 + max|x0|: the same
MAX_INTEGRATION_ERROR = 1e-6  # that estimate above this ends a branch (Status.INACCURATE)
MAX_TRIVIAL_ERROR = 1e-4  # |μ_trivial − 1| above this ends a branch (Status.INACCURATE_MULTIPLIER): the
# monodromy, hence every multiplier and test function, is no longer accurate, whatever the closing error says
START_TOL = 1e-10  # Newton tolerance of the first orbit (start_from_hopf, start_from_orbit), as newton_tol
# of the continuation (an absolute bound: 1e-12 sat at the round-off of a state of size 3 near a
# Hopf point, where the λ column of the Jacobian is as small as the cycle)


class CycleArgs(eqx.Module):
    """What the periodic continuation carries besides z: ``params`` (the field's), ``reference``
    z_r (n + 2,), the last accepted orbit (the reference of the integral phase condition, moved
    to every accepted orbit; ignored by the ``"component"`` one), ``max_period`` (scalar) and
    ``centre`` (n,), the Hopf equilibrium a branch from a Hopf point starts at (:class:`CycleStop`)."""

    params: object
    reference: jax.Array
    max_period: jax.Array
    centre: jax.Array


class CycleResidual(eqx.Module):
    """G(z) of ``problem`` with ``args.reference`` as its phase condition's reference orbit."""

    problem: PeriodicOrbitProblem

    def __call__(self, z, args: CycleArgs):
        return self.problem.with_reference(args.reference).residual(z, args.params)


def next_reference(z, args: CycleArgs) -> CycleArgs:
    """The accepted orbit z becomes the reference of the next step."""
    return CycleArgs(args.params, z, args.max_period, args.centre)


class PeriodicMonitor(eqx.Module):
    """What the continuation stores at every accepted periodic orbit: Floquet multipliers, the
    test functions, peaks, the orbit's ``amplitude`` (its peak Euclidean distance from
    ``args.centre``, the Hopf equilibrium, over the samples), its ``extent`` (its largest
    peak-to-peak range of a state, wherever it lies) and an estimate of the integration
    error (the samples and the estimate from one integration at the refined resolution: the
    problem's ``trajectory_and_error``); with ``branch_points``, the branch-point test's vector
    (:func:`~wingrock_jax.branch_points.branch_point_vector`), so that the branch is tested for
    branch points of cycles too."""

    problem: PeriodicOrbitProblem
    n_samples: int = eqx.field(static=True, default=64)
    branch_points: bool = eqx.field(static=True, default=False)

    def __call__(self, z, jac, args: CycleArgs):
        params = args.params
        monodromy = self.problem.monodromy_from_jacobian(jac)
        mu = self.problem.multipliers_from_jacobian(jac)
        samples, error = self.problem.trajectory_and_error(z, params, self.n_samples)
        return {
            "multipliers": mu,
            "pd_test": period_doubling_test(monodromy),
            "ns_test": torus_test(mu),
            "peaks": peak_abs(samples),
            "amplitude": jnp.max(jnp.linalg.norm(samples - args.centre, axis=1)),
            "extent": jnp.max(jnp.max(samples, axis=0) - jnp.min(samples, axis=0)),
            "integration_error": error,
        } | ({"bp_vector": branch_point_vector(jac)} if self.branch_points else {})


class CycleTests(eqx.Module):
    """The test functions of a cycle branch at a point, in :data:`~wingrock_jax.bifurcations.KINDS`
    order: the λ-component of the unit tangent (fold), det(M + I) (period doubling), Π(μ_i μ_j − 1)
    (torus: NaN unless the nontrivial multiplier nearest the unit circle is complex, so that a
    real pair with μ_i μ_j = 1 is no bracket) and, with ``branch_points``, the tangent dotted
    with the monitor's ``bp_vector`` (branch point). The continuation locates their zeros.
    Traced, or on NumPy arrays of a whole branch (a leading point axis on every argument): the
    test values of a finished branch without compiling anything."""

    branch_points: bool = eqx.field(static=True, default=False)

    def __call__(self, z, tangent, monitor, args):
        xp = np if isinstance(tangent, np.ndarray) else jnp
        torus = xp.where(complex_critical(monitor["multipliers"]), monitor["ns_test"], np.nan)
        values = [tangent[..., -1], monitor["pd_test"], torus]
        if self.branch_points:
            values.append(xp.sum(tangent * monitor["bp_vector"], axis=-1))
        return xp.stack(values, axis=-1)


RETURN_BAND = 2.0  # near the Hopf point: an orbit amplitude below this many times the start's
RETURN_PERIOD_TOL = 0.1  # ... and a period within this fraction of the start's (2π/ω_H)
SHRUNK = 0.05  # an orbit of less than this fraction of the branch's largest extent has shrunk onto a point
NEAR_ONE = 0.1  # ... with a nontrivial multiplier μ this near the unit circle (|ln|μ||), as next to a Hopf point


def reached_another_hopf(monitor, past: Past):
    """Whether a branch from a Hopf point has come to another one: its orbit has shrunk to
    under :data:`SHRUNK` of the largest extent on the branch (so onto an equilibrium, a Hopf
    point of the cycles' family), with a nontrivial Floquet multiplier within :data:`NEAR_ONE`
    of the unit circle (the radial one of a small cycle next to a Hopf point), and that
    equilibrium is not its own (the orbit lies away from the Hopf equilibrium it was born at:
    farther than twice its extent).

    Without this stop the continuation passes through the other Hopf point, where the family
    of cycles meets the equilibrium's, and goes back along the same cycles (their phase
    shifted): it reports branch points and folds that are none, until it runs out of points.
    Traceable."""
    largest = jnp.maximum(jnp.nanmax(past.monitor["extent"]), monitor["extent"])
    shrunk = monitor["extent"] < SHRUNK * largest
    radial = jnp.min(jnp.abs(jnp.log(jnp.abs(monitor["multipliers"][1:]))))
    return shrunk & (radial < NEAR_ONE) & (monitor["amplitude"] > 2.0 * monitor["extent"])


def first_cycle_of(raw: RawBranch) -> list:
    """``[amplitude, period]`` of a branch's first point (NaN where it has none): for a branch
    from a Hopf point, the cycle its test of a return there measures against
    (:func:`returned_to_hopf`; the amplitude is the monitor's, the orbit's peak Euclidean distance
    from the Hopf equilibrium)."""
    if int(raw.count) == 0:
        return [math.nan, math.nan]
    return [float(raw.monitor["amplitude"][0]), float(raw.z[0, -2])]


def returned_to_hopf(z, monitor, past: Past, n: int, origin=None):
    """Whether a branch from a Hopf point has come back to it: the orbit itself has shrunk
    there, at z and at the previous point, after the branch had left.

    "Near" is an orbit amplitude (the monitor's peak distance from the Hopf equilibrium over
    the orbit) below RETURN_BAND times the start's, with the period within RETURN_PERIOD_TOL of
    the start's; "left" an amplitude above twice that band at some earlier point. The phase
    point alone cannot say it: under the integral phase condition it slides along the orbit,
    and one of its components passes the equilibrium's on a large cycle. ``origin``: the
    (amplitude, period) of the branch's first cycle, for a continuation that goes on from a
    later point of the branch (None, or NaN in a program that may restart: its own first
    point). Traceable."""
    amplitudes = past.monitor["amplitude"]
    a0, t0 = amplitudes[0], past.z[0, n]
    if origin is not None:  # NaN: its own first point
        a0 = jnp.where(jnp.isnan(origin[0]), a0, origin[0])
        t0 = jnp.where(jnp.isnan(origin[1]), t0, origin[1])

    def near(amplitude, period):
        return (amplitude < RETURN_BAND * a0) & (jnp.abs(period - t0) < RETURN_PERIOD_TOL * t0)

    left = jnp.nanmax(amplitudes) > 2.0 * RETURN_BAND * a0
    previous = near(past.previous(amplitudes), past.previous(past.z)[n])
    return left & previous & near(monitor["amplitude"], z[n])


class CycleStop(eqx.Module):
    """Ends a branch of cycles: ``Status.INACCURATE`` once the integration error estimate
    (relative to 1 + max|x0|) exceeds ``max_error``, ``Status.INACCURATE_MULTIPLIER`` once the
    trivial multiplier's error |μ_0 − 1| exceeds ``max_trivial_error`` (the point is kept either
    way: its special points are "inaccurate" above INTEGRATION_TOL and TRIVIAL_TOL already);
    ``Status.PERIOD_BOUND`` once the period passes
    ``args.max_period``; ``Status.RETURNED`` when the orbit has shrunk back to its Hopf point
    (:func:`returned_to_hopf`), ``Status.REACHED_HOPF`` when it has shrunk onto another
    equilibrium (:func:`reached_another_hopf`; ``from_hopf`` False: neither test, for a start
    from an orbit)."""

    from_hopf: bool = eqx.field(static=True, default=False)
    max_error: float = eqx.field(static=True, default=MAX_INTEGRATION_ERROR)
    max_trivial_error: float = eqx.field(static=True, default=MAX_TRIVIAL_ERROR)
    origin: jax.Array | None = None  # (2,) the first cycle's (amplitude, period): returned_to_hopf

    def __call__(self, z, monitor, args: CycleArgs, past: Past):
        n = z.shape[0] - 2
        error = monitor["integration_error"] / (1.0 + jnp.max(jnp.abs(z[:n])))
        code = jnp.where(z[-2] > args.max_period, Status.PERIOD_BOUND, Status.RUNNING)
        code = jnp.where(error > self.max_error, Status.INACCURATE, code)
        trivial_error = jnp.abs(monitor["multipliers"][0] - 1.0)
        code = jnp.where(trivial_error > self.max_trivial_error, Status.INACCURATE_MULTIPLIER, code)
        if self.from_hopf:
            code = jnp.where(reached_another_hopf(monitor, past), Status.REACHED_HOPF, code)
            code = jnp.where(returned_to_hopf(z, monitor, past, n, self.origin), Status.RETURNED, code)
        return code.astype(jnp.int32)


def state_scale(centre):
    """The states' units (n,) of a cycle branch born at the equilibrium ``centre`` (n,): 1 + |centre_i|
    (AUTO-07p's |δu| / (1 + |u|)); None for ``centre`` None (units of 1)."""
    return None if centre is None else 1.0 + jnp.abs(jnp.asarray(centre, dtype=jnp.float64))


def cycle_weights(z0, n: int, width, centre=None):
    """The step norm's weights of a cycle branch from z0; traceable.

    z0 in either layout of the shooting problems, T at index n, λ last: (x_0, T, λ) for single
    shooting, (x_0, T, x_1, ..., x_{m-1}, λ) for multiple shooting.

    The states weigh n / (their number) / (1 + |centre_i|)², so that the phase points of any
    number of shooting segments weigh as one orbit, each state in units of its equilibrium's size
    (``centre`` (n,), the equilibrium the cycles are born at; None: units of 1), as AUTO-07p
    measures its corrections, ``|δu| / (1 + |u|)``: a field in millivolts steps by millivolts, not
    by 1/20 of one; the period weighs 1/T0² (a step counts its relative change);
    λ weighs 1/width², ``width`` the length of the parameter range (a step counts its fraction
    of the range). As AUTO-07p's weighted norm of the whole orbit, the norm weighs the orbit's
    size and period against the parameter: a branch whose amplitude or period grows several
    times over over a small parameter interval (a canard, an approach to a homoclinic orbit)
    takes steps of the orbit's own size there, instead of steps of the parameter range's."""
    size = z0.shape[0]
    period = jnp.abs(z0[n])
    period = jnp.where(jnp.isfinite(period) & (period > 0), period, 1.0)
    width = jnp.where(jnp.isfinite(width) & (width > 0), width, 1.0)
    scale = state_scale(centre)
    scale = jnp.ones(n) if scale is None else scale
    states = (n / (size - 2)) / jnp.tile(scale, (size - 2) // n) ** 2
    return jnp.concatenate([states[:n], (1.0 / period**2)[None], states[n:], (1.0 / width**2)[None]])


def periodic_branch(
    problem: PeriodicOrbitProblem,
    params,
    z0,
    direction,
    options: ContinuationOptions,
    amplitude_index: int | None,
    max_period=jnp.inf,
    centre=None,
    weights=None,
    branch_points: bool = False,
    finish=None,
    origin=None,
) -> RawBranch:
    """Continue cycles from z0 (n + 2,) along ``direction``; traceable (jit, vmap).

    The monitor is :class:`PeriodicMonitor`, the stop :class:`CycleStop` (``centre`` (n,): the
    Hopf equilibrium, default the origin); the integral phase condition's reference moves to
    every accepted orbit (:func:`next_reference`), starting from z0 itself. ``weights``: the
    step norm's (:func:`cycle_weights`, with ``options``' ds in that norm; None: Euclidean in z);
    ``branch_points``: test for branch points of cycles as well (:class:`PeriodicMonitor`);
    ``finish``: the continuation's final solve (:func:`~wingrock_jax.continuation`);
    ``origin`` (2,): the (amplitude, period) of the branch's first cycle, where z0 is a later
    point of a branch from a Hopf point (:func:`returned_to_hopf`; None: z0 is its first)."""
    z0 = jnp.asarray(z0, dtype=jnp.float64)
    centre = jnp.zeros(problem.n) if centre is None else jnp.asarray(centre, dtype=jnp.float64)
    args = CycleArgs(params, z0, jnp.asarray(max_period, dtype=jnp.float64), centre)
    return continuation(
        CycleResidual(problem),
        z0,
        direction,
        args,
        options,
        monitor=PeriodicMonitor(problem, branch_points=branch_points),
        stop=CycleStop(amplitude_index is not None, origin=origin),
        update=next_reference,
        weights=weights,
        tests=CycleTests(branch_points),
        finish=finish,
        bound=PeriodBound(problem.n),
    )


class PeriodBound(eqx.Module):
    """The period bound of a cycle branch as a bound of its continuation: a step whose predictor
    passes T = ``max_period`` is corrected onto it, and the branch ends there with
    ``Status.PERIOD_BOUND``, its last orbit of that period exactly (as AUTO-07p's user zero of
    the period): a branch approaching a homoclinic orbit ends at the parameter of that period,
    not one step past it. ``index``: where T sits in z (n, for single and multiple shooting);
    ``max_period``: the bound (None: the continuation's ``args.max_period``, a
    :class:`CycleArgs`)."""

    index: int = eqx.field(static=True)
    max_period: jax.Array | None = None

    def __call__(self, z, args):
        bound = args.max_period if self.max_period is None else self.max_period
        row = jnp.zeros_like(z).at[self.index].set(1.0)
        return z[self.index] > bound, row, bound, jnp.asarray(Status.PERIOD_BOUND, dtype=jnp.int32)


def start_from_hopf(
    problem: PeriodicOrbitProblem,
    params,
    hopf: HopfPoint,
    amplitude: float = 1e-3,
    *,
    tol: float = START_TOL,
    max_iter: int = 30,
):
    """A corrected small periodic orbit near the Hopf point, and the direction away from it.

    The guess comes from the critical eigenvector; Newton then solves the shooting system with
    λ free and the largest state component of x0 pinned at its guess (an integral phase
    condition's reference is the guess).

    **Arguments:**
    - ``problem``: the :class:`~wingrock_jax.shooting.PeriodicOrbitProblem`; ``params``: its
      parameter pytree.
    - ``hopf``: the :class:`~wingrock_jax.hopf.HopfPoint`.
    - ``amplitude``: the guess's largest state component (state units).
    - ``tol``, ``max_iter``: Newton's tolerance on the update and residual, and its iterations
      (loosen ``tol`` to about the tolerances of an adaptive integrator).

    **Returns:** ``(z0 (n + 2,), direction (n + 2,), amplitude_index)`` for
    :func:`continue_periodic`.

    **Raises:** :class:`~wingrock_jax.errors.SolverError` if Newton fails.
    """
    x0, period, lam = hopf_cycle_guess(hopf, amplitude, problem.phase_index)
    lam_z = lam / problem.parameter_scale
    lam_h = float(hopf.lam) / problem.parameter_scale
    lam_z = lam_h + float(np.clip(lam_z - lam_h, -0.05, 0.05))  # near a Bautin point l1 -> 0
    z_guess = jnp.asarray(np.concatenate([x0, [period, lam_z]]))
    j = int(np.argmax(np.abs(x0 - np.asarray(hopf.x))))
    row = jnp.zeros(problem.n + 2).at[j].set(1.0)
    z0, ok, _, _ = _start_newton(
        problem.with_reference(z_guess).residual, z_guess, row, z_guess[j], params, float(tol), int(max_iter)
    )
    if not bool(ok):
        raise SolverError(
            f"could not converge on a small cycle near the Hopf point to tol = {tol:g}; try another "
            "amplitude, a looser tol (adaptive integrators), or the integral phase condition"
        )
    direction = row * jnp.sign(z0[j] - float(np.asarray(hopf.x)[j]))
    return z0, direction, j


def start_from_orbit(
    problem: PeriodicOrbitProblem,
    params,
    x0,
    period,
    lam,
    *,
    direction: float = 1.0,
    tol: float = START_TOL,
    max_iter: int = 30,
):
    """A user's periodic orbit corrected at its λ, and the direction to continue it in.

    Newton solves the shooting system with λ pinned; the integral phase condition's reference
    is the guess. The guess may be rough (a point of a long simulation once on its cycle and a
    period estimate).

    **Arguments:**
    - ``problem``: the :class:`~wingrock_jax.PeriodicOrbitProblem`.
    - ``params``: the parameter pytree.
    - ``x0``: a point on the orbit, (n,).
    - ``period``: its period T (> 0, in the field's time unit).
    - ``lam``: the continuation parameter's value, in z units.
    - ``direction``: > 0 to continue towards increasing λ, < 0 towards decreasing λ.
    - ``tol``, ``max_iter``: Newton's tolerance and iteration cap.

    **Returns:** ``(z0 (n + 2,), direction (n + 2,))``, for :func:`continue_periodic` with
    ``amplitude_index=None``.

    **Raises:** ``SolverError`` if Newton fails; ``ValueError`` for a guess of the wrong shape, a
    period that is not positive or a zero ``direction``.
    """
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (problem.n,):
        raise ValueError(f"x0 must have shape ({problem.n},) for this {problem.n}-state problem, got {x0.shape}")
    if not (np.isfinite(period) and period > 0):
        raise ValueError(f"period must be finite and > 0, got {period}")
    if not np.isfinite(lam) or not np.all(np.isfinite(x0)) or direction == 0:
        raise ValueError("lam and x0 must be finite and direction nonzero")
    z_guess = jnp.asarray(np.concatenate([x0, [float(period), float(lam)]]))
    row = jnp.zeros(problem.n + 2).at[-1].set(1.0)
    z0, ok, _, _ = _start_newton(
        problem.with_reference(z_guess).residual, z_guess, row, z_guess[-1], params, float(tol), int(max_iter)
    )
    if not bool(ok):
        raise SolverError(
            f"the orbit guess did not converge to a periodic orbit at lam = {lam:g} (tol = {tol:g}); "
            "give a point closer to the cycle or a better period"
        )
    return z0, row * np.sign(direction)


@eqx.filter_jit
def _start_newton(residual, z_guess, row, value, params, tol, max_iter):
    return newton_corrector(residual, z_guess, row, value, params, tol, max_iter)[:4]


def continue_periodic(
    problem,
    params,
    z0,
    direction,
    options: ContinuationOptions,
    amplitude_index: int | None,
    max_period: float = np.inf,
    centre=None,
) -> RawBranch:
    """Continue a branch of cycles: the jitted :func:`periodic_branch`.

    Stores multipliers, test functions, peaks and the integration error at every point, and
    locates the folds, period doublings and torus points on the way (:class:`CycleTests`).

    **Arguments:**
    - ``problem``: a :class:`~wingrock_jax.shooting.PeriodicOrbitProblem`; ``params``: its
      parameter pytree.
    - ``z0`` (n + 2,), ``direction`` (n + 2,): the start and the sense of travel
      (:func:`start_from_hopf` or :func:`start_from_orbit`).
    - ``options``: :class:`~wingrock_jax.ContinuationOptions` (its bounds end the
      branch).
    - ``amplitude_index``: the pinned component of :func:`start_from_hopf` (the branch may then
      end back at its Hopf point), or None for a start from an orbit.
    - ``max_period``: the branch ends once the period passes it ("period bound reached"; a
      runtime value: changing it does not recompile).
    - ``centre`` (n,): the Hopf equilibrium (default the origin).

    **Returns:** a :class:`~wingrock_jax.RawBranch` (:func:`raw_to_branch` turns it
    into a :class:`~wingrock_jax.branch.Branch`).

    **Raises:** ``ValueError`` when ``max_period`` is not positive.
    """
    if not max_period > 0:
        raise ValueError(f"max_period must be > 0, got {max_period}")
    centre = jnp.zeros(problem.n) if centre is None else jnp.asarray(centre, dtype=jnp.float64)
    return _continue_periodic(problem, params, z0, direction, options, amplitude_index, jnp.asarray(max_period), centre)


@eqx.filter_jit
def _continue_periodic(problem, params, z0, direction, options, amplitude_index, max_period, centre):
    return periodic_branch(problem, params, z0, direction, options, amplitude_index, max_period, centre)


def raw_to_branch(
    problem: PeriodicOrbitProblem,
    params,
    raw: RawBranch,
    *,
    state_names=None,
    metadata: dict | None = None,
    located: LocatedPoints | None = None,
) -> Branch:
    """Trim a :class:`RawBranch`, classify stability, and report its special points.

    The special points are the zeros of the test functions that the continuation located as
    points of the branch (``raw.special``; :class:`CycleTests`): each becomes a
    :class:`~wingrock_jax.branch.SpecialPoint` at its own index, with status "converged" (or
    "inaccurate", below). A sign change that the continuation could not locate, or a zero at
    the start point, is listed in ``metadata["unconfirmed"]`` (``kind``, ``index`` of the
    segment's first point, the interpolated ``lam``, ``reason``), never reported as a point;
    but not one on the last segment of a branch that ended on a Hopf point (``Status.RETURNED``,
    ``Status.REACHED_HOPF``), whose last step may pass through that point, where every test
    changes sign.
    Each point's ``extra`` holds the accuracy estimates of its orbit and the orbits on either
    side: ``integration_error`` (step doubling, relative to 1 + max|x0|) and
    ``trivial_multiplier_error`` (|μ_trivial − 1|, at a fold for its double multiplier), and
    ``tangent``, the branch's unit tangent there in the layout of z (where a restart goes on:
    :func:`~wingrock_jax.restart_cycles`); its
    status is "inaccurate" where either exceeds INTEGRATION_TOL or TRIVIAL_TOL. A parameter
    that turns between stored points without a fold there is a fold candidate too
    (:func:`_turning_folds`): located, or listed as unconfirmed.

    **Arguments:**
    - ``problem``, ``params``: the branch's problem and parameters.
    - ``raw``: the :class:`RawBranch` of :func:`continue_periodic` (or a compiled program).
    - ``state_names``: names of the state components (default ``x0``, ``x1``, ...).
    - ``metadata``: a dict copied into the branch's ``metadata``.
    - ``located``: the peaks (and ``extra``) of the located points computed inside a compiled
      branch program (:func:`located_points`); without it each point's orbit is integrated here.

    **Returns:** a :class:`~wingrock_jax.branch.Branch`; ``metadata["integration_error"]`` holds
    the first estimate at every point.
    """
    in_program = {} if located is None else located.by_index()
    count = int(raw.count)
    z = np.asarray(raw.z[:count])
    mon = jax.tree.map(lambda a: np.asarray(a[:count]), raw.monitor)
    codes = np.asarray(raw.special[:count])
    mu = mon["multipliers"]
    stable = is_stable(mu)
    tangents = np.asarray(raw.tangent[:count])
    tangent_lam = tangents[:, -1]
    n = problem.n
    integration_error = mon.get("integration_error", np.full(count, np.nan)) / (1.0 + np.max(np.abs(z[:, :n]), axis=1))
    trivial_error = trivial_multiplier_error(mu, codes == KINDS.index("fold"))
    tests = CycleTests("bp_vector" in mon)(z, tangents, mon, None)
    specials, unconfirmed, fold_at = [], [], []
    # A branch that ended on a Hopf point ended where its orbit shrank onto an equilibrium: its
    # last step may have passed through that point, where every test changes sign (the family
    # of cycles meets the equilibrium's there), so a sign change on the last segment is no bracket.
    on_hopf = Status(int(raw.status)) in (Status.RETURNED, Status.REACHED_HOPF)
    for i in np.nonzero(codes != ORDINARY)[0]:
        if on_hopf and codes[i] < 0 and i == count - 1:
            continue
        test = int(codes[i]) if codes[i] >= 0 else -2 - int(codes[i])
        kind = KINDS[test]
        if kind == "fold":
            fold_at.append(int(i))
        reason = None
        if codes[i] < 0:
            reason = "its test function changed sign on this segment but was not located there"
        elif np.linalg.norm(z[i] - z[0]) <= 1e-9 * (1.0 + np.linalg.norm(z[0])):
            reason = "at the start point"
        if reason:
            k = max(int(i) - 1, 0)
            lam = interpolate_guess(z, tests[:, test], k)[n + 1] if codes[i] < 0 else z[i, -1]
            unconfirmed.append({"kind": kind, "index": k, "lam": float(lam), "reason": reason})
            continue
        peaks, extra = in_program.get(int(i), (None, {}))
        peaks = _peaks_at(problem, jnp.asarray(z[i]), params) if peaks is None else peaks
        extra = {**extra, "tangent": [float(v) for v in tangents[i]]}  # where a restart goes on
        point = _point(kind, i, n, z[i], peaks, Status.CONVERGED.label, abs(tests[i, test]), extra)
        specials.append(_with_accuracy(point, i, integration_error, trivial_error, fold_point=kind == "fold"))
    if count > 2:
        turned, missed = _turning_folds(problem, params, z, fold_at)
        for point in turned:  # between points k and k + 1: the tangent at k
            point.extra.setdefault("tangent", [float(v) for v in tangents[point.index]])
        specials += [_with_accuracy(point, point.index, integration_error, trivial_error) for point in turned]
        unconfirmed += missed
    specials.sort(key=lambda sp: sp.index)
    meta = dict(metadata or {})
    meta.update(integration_error=[float(e) for e in integration_error], unconfirmed=unconfirmed)
    return Branch(
        lam=z[:, -1],
        period=z[:, n],
        x0=z[:, :n],
        peaks=mon["peaks"],
        multipliers=mu,
        stable=stable,
        tangent_lam=tangent_lam,
        special_points=specials,
        termination=Status(int(raw.status)).ended(count),
        state_names=tuple(state_names or (f"x{i}" for i in range(n))),
        metadata=meta,
        problem=problem,
        params=params,
    )


def _with_accuracy(point: SpecialPoint, k: int, integration_error, trivial_error, fold_point=False) -> SpecialPoint:
    """``point`` (at or next to branch point k) with the accuracy estimates of the orbits k − 1
    to k + 1 in its ``extra``, and status "inaccurate" where either passes its tolerance.

    ``fold_point``: the point is a fold located at branch point k, whose trivial-multiplier
    check is the better of two: its own double multiplier's, or its neighbours' |μ_0 − 1|. Each
    is the same monodromy's error plus its own round-off: the double multiplier's pair is a
    Jordan block, whose eigenvalues a large multiplier elsewhere in M makes ill conditioned (a
    fold next to |μ| = 1e5 reads 1e-6 where its neighbours read 1e-8), and a neighbour's μ_0
    is ill conditioned where the fold's multiplier passes within √ε of it; the better one bounds
    the error."""
    near = slice(max(k - 1, 0), k + 2)
    e_int = float(np.max(integration_error[near]))
    e_triv = float(np.max(trivial_error[near]))
    sides = [j for j in (k - 1, k + 1) if 0 <= j < len(trivial_error)]
    if fold_point and sides:
        e_triv = min(float(trivial_error[k]), float(np.max(trivial_error[sides])))
    point.extra.update(integration_error=e_int, trivial_multiplier_error=e_triv)
    if point.status == Status.CONVERGED.label and (e_int > INTEGRATION_TOL or e_triv > TRIVIAL_TOL):
        point.status = Status.INACCURATE.label
    return point


TURN_MAX_MOVE = 0.25  # a fold located from a turning point may move this far (relative size, period)


def _turning_folds(problem, params, z, fold_at):
    """Folds where the parameter turns at a stored point k (between k − 1 and k + 1) with no
    fold of the continuation's at k − 1, k or k + 1 (a tangent inaccurate where the
    multipliers are large, or two folds within one step): the second fold trigger.

    Each is located from point k by Newton on the fold's extended system
    (:func:`~wingrock_jax.bifurcations.locate`); one that converges onto either segment is a
    fold (``extra["trigger"]`` "parameter turn"), the others are listed as unconfirmed.
    ``fold_at``: the indices of the branch's folds (located or not). Returns ``(points,
    unconfirmed records)``."""
    n = problem.n
    lam = z[:, -1]
    step = np.diff(lam)
    turns = np.nonzero(step[:-1] * step[1:] < 0)[0] + 1
    points, missed = [], []
    for k in (int(k) for k in turns):
        if any(abs(k - i) <= 1 for i in fold_at):
            continue
        sol = locate_jit("fold", problem.with_reference(z[k]), jnp.asarray(z[k]), params, max_move=TURN_MAX_MOVE)
        z_loc = np.asarray(sol.value)
        located = int(sol.result) == Status.CONVERGED and np.all(np.isfinite(z_loc))
        inside = [j for j in (k - 1, k) if located and is_inside_bracket(z_loc, z, j)]
        if not inside:
            missed.append(
                {
                    "kind": "fold",
                    "index": k - 1,
                    "lam": float(lam[k]),
                    "reason": "the parameter turns between points "
                    f"{k - 1} and {k + 1}, but the tangent does not change sign and the fold was not "
                    "located there",
                }
            )
            continue
        peaks = _peaks_at(problem, jnp.asarray(z_loc), params)
        points.append(
            _point(
                "fold", inside[0], n, z_loc, peaks, Status.CONVERGED.label, sol.residual, {"trigger": "parameter turn"}
            )
        )
    return points, missed


PEAK_SAMPLES = 256  # samples per period for the peaks of a located point's orbit


def located_slots(raw: RawBranch, size: int):
    """The first ``size`` points that the continuation located on a branch, folds first (in
    branch order), then period doublings, torus points and branch points; traceable.

    **Arguments:** ``raw``: the branch; ``size``: the number of slots (static).

    **Returns:** ``(codes (size,), index (size,) (−1: unused), z (size, n + 2) (NaN: unused),
    used (size,))``."""
    cap = raw.special.shape[0]
    found = raw.special >= 0
    order = jnp.argsort(jnp.where(found, raw.special * cap + jnp.arange(cap), jnp.iinfo(jnp.int32).max))[:size]
    used = found[order]
    z = jnp.where(used[:, None], raw.z[order], jnp.nan)
    return jnp.where(used, raw.special[order], 0), jnp.where(used, order, -1), z, used


def orbit_peaks(problem, params, z):
    """Peak |x_i| (k, n) of the orbits z (k, n + 2), ``PEAK_SAMPLES`` samples each: one vmapped
    integration; traceable."""
    return jax.vmap(lambda z: peak_abs(problem.trajectory(z, params, PEAK_SAMPLES)))(z)


def located_points(problem, params, raw: RawBranch, size: int) -> LocatedPoints:
    """The first ``size`` special points that the continuation located on a branch, in padded
    slots (:func:`located_slots`), with the peaks of their orbits (:func:`orbit_peaks`);
    traceable. Unused slots have ``index`` −1 and NaN values.

    **Arguments:** ``problem``, ``params``: the branch's; ``raw``: the branch; ``size``: slots.

    **Returns:** a :class:`~wingrock_jax.bifurcations.LocatedPoints`."""
    codes, index, z, used = located_slots(raw, size)
    return LocatedPoints(codes, index, z, used, orbit_peaks(problem, params, z), {})


def located_jacobians(raw: RawBranch, index):
    """∂G/∂z (k, m, m+1) at the located points ``index`` (k,) of a branch, from the
    continuation's Jacobian slots (NaN where a point has none); traceable."""
    match = raw.special_index[None, :] == index[:, None]
    jac = raw.special_jacobian[jnp.argmax(match, axis=1)]
    return jnp.where(jnp.any(match, axis=1)[:, None, None], jac, jnp.nan)


def _point(kind, k, n, z_point, peaks, status, residual, extra=None) -> SpecialPoint:
    """The :class:`SpecialPoint` of ``kind`` at z_point (n + 2,), branch index k, with its
    orbit's ``peaks`` (n,): the one place a branch's special point is assembled."""
    return SpecialPoint(
        kind=kind,
        index=int(k),
        lam=float(z_point[-1]),
        period=float(z_point[n]),
        x0=z_point[:n],
        peaks=np.asarray(peaks),
        status=status,
        residual=float(residual),
        z=z_point,
        extra=dict(extra or {}),
    )


@eqx.filter_jit
def _peaks_at(problem, z, params):
    return peak_abs(problem.trajectory(z, params, PEAK_SAMPLES))


def hopf_start(problem: PeriodicOrbitProblem, params, hopf, amplitude_index: int, amplitude: float = START_AMPLITUDE):
    """The guess of a small cycle next to the Hopf point; traceable (jit / vmap).

    Same construction as :func:`start_from_hopf` (the normal-form guess of
    :func:`wingrock_jax.hopf.hopf_cycle_guess`, λ offset clipped to 0.05), written in
    ``jax.numpy`` so that it runs inside the batch program. The continuation's first pass
    corrects it with the state component ``amplitude_index`` (static) pinned: ``direction`` is
    that component's unit vector, so the same compiled corrector serves the start and every step.

    **Returns:** ``(z_guess (n + 2,), direction (n + 2,), ok)``; ``ok`` is False when
    ``amplitude_index`` is not this member's component of largest amplitude.
    """
    j = amplitude_index
    shape = cycle_shape(hopf.q, problem.phase_index)
    index_ok = jnp.argmax(jnp.abs(shape)) == j
    shape = jnp.where(shape[j] < 0, -shape, shape)
    r = amplitude / jnp.abs(shape[j])
    speed = hopf.crossing_speed
    safe_speed = jnp.where(speed != 0, speed, 1.0)
    dlam = jnp.where(speed != 0, -(r**2) * hopf.lyapunov_coefficient * hopf.frequency / safe_speed, 0.0)
    x0 = hopf.x + r * shape
    lam_h = hopf.lam / problem.parameter_scale
    lam_z = (hopf.lam + dlam) / problem.parameter_scale
    lam_z = lam_h + jnp.clip(lam_z - lam_h, -0.05, 0.05)
    z_guess = jnp.concatenate([x0, jnp.stack([2.0 * jnp.pi / hopf.frequency, lam_z])])
    direction = jnp.zeros(problem.n + 2).at[j].set(1.0)
    return z_guess, direction, index_ok


STIFF_STEP = 2.0  # a first cycle's step (in time) times the largest |eigenvalue| at its Hopf point: at most this
MAX_START_DOUBLINGS = 4  # ... reached by at most this many doublings of the resolution
START_AMPLITUDES = (START_AMPLITUDE, START_AMPLITUDE / 10, START_AMPLITUDE / 100)  # the first cycle's, tried in turn


def start_doublings(problem: PeriodicOrbitProblem, params, hopf: HopfPoint) -> int:
    """How many doublings of the resolution (:func:`~wingrock_jax.shooting.refined`) the first
    cycle from ``hopf`` needs, from the cycle's period and the stiffness of the flow there.

    A fixed step h = T_H / n_steps (T_H = 2π/ω_H) must resolve the fastest direction of the
    flow too: the fewest doublings, at least one, with h·max|λ_i| ≤ :data:`STIFF_STEP`, λ_i the
    eigenvalues of the Jacobian at the Hopf equilibrium (a slow–fast system: ω_H small against
    its fast eigenvalues), at most :data:`MAX_START_DOUBLINGS`; one for an integrator without a
    fixed step count.

    **Arguments:** ``problem``: the cycles' problem (its field's state relative to
    ``hopf.x`` where ``params`` says so); ``params``: its parameters; ``hopf``: the Hopf point,
    ``hopf.x`` in ``problem``'s coordinates.

    **Returns:** the number of doublings, an ``int`` in [1, MAX_START_DOUBLINGS].
    """
    integrator = problem.integrator
    if not isinstance(integrator, FixedStepRK):
        return 1
    at = problem.params_at(params, jnp.asarray(hopf.lam) / problem.parameter_scale)
    jac = jax.jacfwd(problem.vector_field)(jnp.asarray(hopf.x), at)
    fastest = float(np.max(np.abs(np.linalg.eigvals(np.asarray(jac)))))
    steps = 2.0 * np.pi / float(hopf.frequency) * fastest / STIFF_STEP / integrator.n_steps
    if not np.isfinite(steps):
        return 1
    return int(np.clip(np.ceil(np.log2(max(steps, 1.0))), 1, MAX_START_DOUBLINGS))


def cycle_shape(q, phase_index: int):
    """2·Re(q·e^{iθ}) with θ putting the phase component's peak at t = 0: the shape of the
    first small cycle (as :func:`wingrock_jax.hopf.hopf_cycle_guess`); traceable."""
    theta = jnp.pi / 2 - jnp.angle(q[phase_index])
    return 2.0 * jnp.real(q * jnp.exp(1j * theta))


def amplitude_index(phase_index: int, q) -> int:
    """The state component of largest amplitude in the first small cycle (pinned by the start)."""
    return int(jnp.argmax(jnp.abs(cycle_shape(jnp.asarray(q), phase_index))))
