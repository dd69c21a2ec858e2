"""Periodic branches: start at a Hopf point, continue, detect and locate bifurcations.

The core, :func:`continue_periodic`, is a pure jitted function of (problem, params, start), so a
batch of branches is ``jax.vmap`` of it over ``params`` (see :mod:`wingrock_jax.field_sweep`).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .bifurcations import brackets, fold_on_segment_jit, interpolate_guess, is_inside_bracket, locate_jit
from .branch import Branch, SpecialPoint
from .continuation import ContinuationOptions, RawBranch, Status, continuation, newton_corrector
from .errors import SolverError
from .hopf import HopfPoint, hopf_cycle_guess
from .shooting import (
    PeriodicOrbitProblem,
    floquet_multipliers,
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


class PeriodicMonitor(eqx.Module):
    """What the continuation stores at every accepted periodic orbit."""

    problem: PeriodicOrbitProblem
    n_samples: int = eqx.field(static=True, default=64)

    def __call__(self, z, jac, params):
        monodromy = self.problem.monodromy_from_jacobian(jac)
        mu = floquet_multipliers(monodromy)
        peaks = peak_abs(self.problem.trajectory(z, params, self.n_samples))
        return {
            "multipliers": mu,
            "pd_test": period_doubling_test(monodromy),
            "ns_test": torus_test(mu),
            "peaks": peaks,
        }


class ReturnToStart(eqx.Module):
    """Stop when the amplitude component falls below ``fraction`` of its starting value: the
    branch has come back to the Hopf point, where it meets the trivial family."""

    index: int = eqx.field(static=True)
    fraction: float = eqx.field(static=True, default=0.5)

    def __call__(self, z, monitor, params, z_start):
        return jnp.abs(z[self.index]) < self.fraction * jnp.abs(z_start[self.index])


def start_from_hopf(problem: PeriodicOrbitProblem, params, hopf: HopfPoint, amplitude: float = 1e-3):
    """A corrected small periodic orbit near the Hopf point, and the direction away from it.

    The guess comes from the critical eigenvector; Newton then solves the shooting system with
    λ free and the largest state component of x0 pinned at its guess. Returns
    ``(z0, direction, amplitude_index)``; ``ValueError`` if Newton fails.
    """
    x0, period, lam = hopf_cycle_guess(hopf, amplitude, problem.phase_index)
    lam_z = lam / problem.parameter_scale
    lam_h = float(hopf.lam) / problem.parameter_scale
    lam_z = lam_h + float(np.clip(lam_z - lam_h, -0.05, 0.05))  # near a Bautin point l1 -> 0
    z_guess = jnp.asarray(np.concatenate([x0, [period, lam_z]]))
    j = int(np.argmax(np.abs(x0 - np.asarray(hopf.x))))
    row = jnp.zeros(problem.n + 2).at[j].set(1.0)
    z0, ok, _, _ = _start_newton(problem.residual, z_guess, row, z_guess[j], params)
    if not bool(ok):
        raise SolverError("could not converge on a small cycle near the Hopf point; try a smaller amplitude")
    direction = row * jnp.sign(z0[j])
    return z0, direction, j


@eqx.filter_jit
def _start_newton(residual, z_guess, row, value, params):
    return newton_corrector(residual, z_guess, row, value, params, 1e-12, 30)[:4]


@eqx.filter_jit
def continue_periodic(problem, params, z0, direction, options: ContinuationOptions, amplitude_index: int) -> RawBranch:
    """The jitted periodic continuation (monitor: multipliers, test functions, peaks)."""
    return continuation(
        problem.residual,
        z0,
        direction,
        params,
        options,
        monitor=PeriodicMonitor(problem),
        stop=ReturnToStart(amplitude_index),
    )


def raw_to_branch(
    problem: PeriodicOrbitProblem,
    params,
    raw: RawBranch,
    *,
    state_names=None,
    locate_special: bool = True,
    metadata: dict | None = None,
    located_folds: dict | None = None,
) -> Branch:
    """Trim a :class:`RawBranch`, classify stability, detect and locate special points.

    ``located_folds``: folds located elsewhere (inside a compiled branch program), by bracket
    index k: ``(z (n + 2,), converged, residual, peaks (n,), extra)``, ``extra`` a dict for
    :attr:`SpecialPoint.extra` (e.g. ``dlam_dparams``); those brackets are not located again
    (unless that failed).
    """
    count = int(raw.count)
    z = np.asarray(raw.z[:count])
    mon = jax.tree.map(lambda a: np.asarray(a[:count]), raw.monitor)
    mu = mon["multipliers"]
    stable = is_stable(mu)
    tangents = np.asarray(raw.tangent[:count])
    tangent_lam = tangents[:, -1]
    n = problem.n
    specials = []
    tests = {"fold": tangent_lam, "period_doubling": mon["pd_test"], "torus": mon["ns_test"]}
    for kind, values in tests.items():
        for k in brackets(values):
            if kind == "torus" and not _complex_pair_crosses(mu[k], mu[k + 1]):
                continue
            point = None
            if kind == "fold" and located_folds and k in located_folds:
                point = _located_fold(problem, k, z, *located_folds[k])
            specials.append(point or _special_point(kind, k, problem, params, z, tangents, values, locate_special))
    specials.sort(key=lambda sp: sp.index)
    return Branch(
        lam=z[:, -1],
        period=z[:, n],
        x0=z[:, :n],
        peaks=mon["peaks"],
        multipliers=mu,
        stable=stable,
        tangent_lam=tangent_lam,
        special_points=specials,
        termination=Status(int(raw.status)).message,
        state_names=tuple(state_names or (f"x{i}" for i in range(n))),
        metadata=dict(metadata or {}),
    )


def _complex_pair_crosses(mu_a, mu_b) -> bool:
    """Whether the nontrivial multiplier nearest the unit circle is complex on both sides."""
    ok = True
    for mu in (mu_a, mu_b):
        rest = mu[1:]
        critical = rest[np.argmin(np.abs(np.abs(rest) - 1.0))]
        ok &= abs(critical.imag) > 1e-8
    return bool(ok)


def _located_fold(problem, k, z, z_fold, converged, residual, peaks, extra) -> SpecialPoint | None:
    """The fold located elsewhere at bracket k, or None when it failed or left its bracket."""
    n = problem.n
    z_fold = np.asarray(z_fold)
    if not (converged and np.all(np.isfinite(z_fold)) and is_inside_bracket(z_fold, z, k)):
        return None
    return SpecialPoint(kind="fold", index=int(k), lam=float(z_fold[-1]), period=float(z_fold[n]),
                        x0=z_fold[:n], peaks=np.asarray(peaks), status="converged", residual=float(residual),
                        z=z_fold, extra=dict(extra))


def _special_point(kind, k, problem, params, z, tangents, values, do_locate) -> SpecialPoint:
    """The special point bracketed by points k, k + 1: located (folds on their segment by
    :func:`fold_on_segment`, the others by :func:`locate`) or, if that fails or is not asked
    for, the linear-interpolation guess with status "guess"."""
    n = problem.n
    guess = interpolate_guess(z, values, k)
    status, residual, z_sp = "guess", float("nan"), guess
    if do_locate:
        if kind == "fold":
            z_loc, ok, res, _ = fold_on_segment_jit(problem, params, jnp.asarray(z[k]), jnp.asarray(tangents[k]),
                                                 jnp.asarray(z[k + 1]))
        else:
            z_loc, ok, res = locate_jit(kind, problem, jnp.asarray(guess), params)
        z_loc = np.asarray(z_loc)
        if bool(ok) and np.all(np.isfinite(z_loc)) and is_inside_bracket(z_loc, z, k):
            status, residual, z_sp = "converged", float(res), z_loc
    peaks = np.asarray(_peaks_at(problem, jnp.asarray(z_sp), params))
    return SpecialPoint(
        kind=kind,
        index=int(k),
        lam=float(z_sp[-1]),
        period=float(z_sp[n]),
        x0=z_sp[:n],
        peaks=peaks,
        status=status,
        residual=residual,
        z=z_sp,
    )


@eqx.filter_jit
def _peaks_at(problem, z, params, n_samples: int = 256):
    return peak_abs(problem.trajectory(z, params, n_samples))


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
    dlam = jnp.where(speed != 0, -(r**2) * hopf.lyapunov * hopf.omega / safe_speed, 0.0)
    x0 = hopf.x + r * shape
    lam_h = hopf.lam / problem.parameter_scale
    lam_z = (hopf.lam + dlam) / problem.parameter_scale
    lam_z = lam_h + jnp.clip(lam_z - lam_h, -0.05, 0.05)
    z_guess = jnp.concatenate([x0, jnp.stack([2.0 * jnp.pi / hopf.omega, lam_z])])
    direction = jnp.zeros(problem.n + 2).at[j].set(1.0)
    return z_guess, direction, index_ok


def cycle_shape(q, phase_index: int):
    """2·Re(q·e^{iθ}) with θ putting the phase component's peak at t = 0: the shape of the
    first small cycle (as :func:`wingrock_jax.hopf.hopf_cycle_guess`); traceable."""
    theta = jnp.pi / 2 - jnp.angle(q[phase_index])
    return 2.0 * jnp.real(q * jnp.exp(1j * theta))


def amplitude_index(phase_index: int, q) -> int:
    """The state component of largest amplitude in the first small cycle (pinned by the start)."""
    return int(jnp.argmax(jnp.abs(cycle_shape(jnp.asarray(q), phase_index))))
