"""Detect and locate bifurcations of periodic orbits (and folds of equilibria) along a branch.

Detection brackets sign changes of test functions stored at every point: the λ-component of the
tangent (fold, LPC), det(M + I) (period doubling, a multiplier through −1), Π(μ_i μ_j − 1)
over nontrivial multipliers (torus / Neimark–Sacker, a complex pair through the unit circle)
and, on branches whose monitor stores it (:mod:`wingrock_jax.branch_points`), the determinant
of the corrector's bordered matrix [∂G/∂z; tᵀ] (branch point of cycles, where ∂G/∂z loses rank).

Detection and location happen inside the continuation itself
(:func:`~wingrock_jax.continuation`'s ``tests``): a sign change between two points
is followed by regula-falsi steps in arclength onto the zero, each corrected by the
continuation's own corrector, and the zero is stored as a point of the branch (first
derivatives only: one copy of the corrector and its Jacobian per program). This module holds
the other way in, :func:`locate`: Newton from a single point on the square extended system
``[G(z); g(z)] = 0``; for folds and period doublings g is the minimally augmented test function,
the last component of the solution of the bordered system

    [[A, b], [cᵀ, 0]] [v; g] = [0; 1],     A = ∂G/∂u (fold)  or  M + I (period doubling),

which vanishes exactly where A is singular (b, c: singular vectors of A at the guess; at the
root g's derivative does not depend on them, so holding them constant is exact). The point is
differentiable in the parameters by the implicit function theorem on the extended system
(:mod:`wingrock_jax.roots`), whose second derivatives are traced only when it is differentiated.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._continuation import bordered_tangent, newton_corrector
from .program_store import exportable
from .results import MESSAGES, Status
from .roots import Solution, newton
from .shooting import PeriodicOrbitProblem, floquet_multipliers, torus_test
from .validation import positive_number

KINDS = ("fold", "period_doubling", "torus", "branch_point")
# kinds whose extended system is regular at the point (an IFT derivative, :func:`locate`); every
# cycle branch runs their tests (a branch point's needs the monitor's "bp_vector")
REGULAR_KINDS = KINDS[:3]


def _bordered_g(a, b, c):
    m = a.shape[0]
    big = jnp.zeros((m + 1, m + 1)).at[:m, :m].set(a).at[:m, m].set(b).at[m, :m].set(c)
    return jnp.linalg.solve(big, jnp.zeros(m + 1).at[m].set(1.0))[m]


def _fold_matrix(problem, z, params):
    n1 = z.shape[0] - 1
    return jax.jacfwd(lambda u: problem.residual(jnp.concatenate([u, z[n1:]]), params))(z[:n1])


def _pd_matrix(problem, z, params):
    return problem.monodromy(z, params) + jnp.eye(problem.n)


def _test_value(kind, problem, z, params, b, c):
    if kind == "fold":
        return _bordered_g(_fold_matrix(problem, z, params), b, c)
    if kind == "period_doubling":
        return _bordered_g(_pd_matrix(problem, z, params), b, c)
    return torus_test(floquet_multipliers(problem.monodromy(z, params)))


def extended_system(kind: str, problem: PeriodicOrbitProblem, z, params, b, c):
    """The square extended system [G(z); g(z)] of ``kind`` at z (n + 2,), shape (n + 2,), with
    the bordering vectors (b, c) of :func:`bordering_vectors`: the located point is its root."""
    g = _test_value(kind, problem, z, params, b, c)
    return jnp.concatenate([problem.residual(z, params), g[None]])


def _system(z, args):
    kind, problem, params, b, c = args
    return extended_system(kind, problem, z, params, b, c)


def bordering_vectors(kind: str, problem: PeriodicOrbitProblem, z, params):
    """(b, c): left/right singular vectors of the smallest singular value at z (or zeros)."""
    if kind == "torus":
        m = problem.n + 1
        return jnp.zeros(m), jnp.zeros(m)
    a = _fold_matrix(problem, z, params) if kind == "fold" else _pd_matrix(problem, z, params)
    u, _, vt = jnp.linalg.svd(a)
    return u[:, -1], vt[-1]


def _moved(problem, z, z_guess, max_move):
    """Whether z is another root than the guess's point: the point's identity by continuity is
    its orbit's size ‖x0‖ (invariant under a symmetry x -> -x, which moves the phase point by
    half a period) and its period, each allowed to change by at most ``max_move`` (relative)."""
    n = problem.n
    size, size0 = jnp.linalg.norm(z[:n]), jnp.linalg.norm(z_guess[:n])
    move = jnp.maximum(jnp.abs(size - size0) / size0, jnp.abs(z[n] - z_guess[n]) / jnp.abs(z_guess[n]))
    return move > max_move


def locate(
    kind,
    problem: PeriodicOrbitProblem,
    z_guess,
    params,
    *,
    max_move: float | None = None,
    tol: float = 1e-12,
    max_steps: int = 40,
    throw: bool = False,
) -> Solution:
    """Locate a special point of ``kind`` (fold, period doubling, torus) near ``z_guess``
    (n + 2,), by Newton on its extended system (module docstring). A continuation locates the
    special points of its branch by itself; this is for a point known only roughly (a turning
    parameter, a point of a saved branch, a member of a family) and for its derivative.

    **Arguments:**
    - ``kind``: "fold", "period_doubling" or "torus".
    - ``problem``: the branch's problem (a shooting problem; for folds any problem with a
      ``residual``, e.g. an equilibrium problem).
    - ``z_guess``: (n + 2,) the guess (carries no derivative, nor do the bordering vectors).
    - ``params``: parameter pytree; every float leaf may be traced and differentiated.
    - ``max_move``: if given, a converged point whose orbit's size or period differs from the
      guess's by more than this (relative) is another root: result ``Status.MOVED`` (a Newton
      solve can land on another fold family where the guess's no longer exists). A positive
      finite number (one-line ``ValueError`` otherwise: NaN would accept any root).
    - ``tol``, ``max_steps``: on the Newton update and its iterations; ``throw``: raise (also
      under ``jit``) with the result's message instead.

    **Returns:** a :class:`~wingrock_jax.roots.Solution`: ``value`` z (n + 2,), ``result``
    (``Status.CONVERGED``, ``MAX_STEPS``, ``SOLVE_NON_FINITE`` or ``MOVED``), ``iterations``,
    ``residual`` max|[G; g]| and ``jacobian`` ∂G/∂z (n + 1, n + 2) at the last iterate (within
    ``tol`` of z). ``value`` is differentiable in ``params`` (IFT); traceable under
    ``jit``/``vmap``/``shard_map``.

    **Raises:** ``ValueError`` for an unknown ``kind`` or a ``max_move`` that is not a positive
    finite number.
    """
    if kind not in REGULAR_KINDS:
        raise ValueError(f"kind must be one of {', '.join(REGULAR_KINDS)}, got {kind!r}")
    if max_move is not None:
        max_move = positive_number("max_move", max_move)
    z_guess = jax.lax.stop_gradient(jnp.asarray(z_guess, dtype=jnp.float64))
    b, c = jax.lax.stop_gradient(bordering_vectors(kind, problem, z_guess, params))
    sol = newton(_system, z_guess, (kind, problem, params, b, c), tol=tol, max_steps=max_steps)
    sol = eqx.tree_at(lambda s: s.jacobian, sol, sol.jacobian[:-1])
    if max_move is not None:
        moved = (sol.result == Status.CONVERGED) & _moved(problem, sol.value, z_guess, max_move)
        sol = eqx.tree_at(lambda s: s.result, sol, jnp.where(moved, Status.MOVED, sol.result).astype(jnp.int32))
    if throw:
        value = eqx.branched_error_if(sol.value, sol.result != Status.CONVERGED, sol.result, MESSAGES)
        sol = eqx.tree_at(lambda s: s.value, sol, value)
    return sol


locate_jit = eqx.filter_jit(locate)


@eqx.filter_jit  # the problem may hold arrays (multiple shooting's segments, the integral phase
# condition's reference orbit): traced, not hashed
def point_on_branch(problem, params, w_guess, row, value, tol):
    """Newton on ``[G(w); row·w − value] = 0`` (30 iterations at most, ``tol`` on the update);
    returns ``(w (n + 2,), λ-component of the unit tangent at w, converged)``.

    Jitted (one trace shared by every use inside a program)."""
    w, ok, _, _, jac = newton_corrector(problem.residual, w_guess, row, value, params, tol, 30)
    return w, bordered_tangent(jac, row)[-1], ok


def complex_critical(mu):
    """Whether the nontrivial multiplier nearest the unit circle is complex (a torus point can
    be bracketed there; else μ_i μ_j = 1 is a real pair). ``mu`` (..., n) multipliers, the trivial
    one first; -> bool (...); traceable, and NumPy in, NumPy out."""
    xp = np if isinstance(mu, np.ndarray) else jnp
    rest = mu[..., 1:]
    pick = xp.argmin(xp.abs(xp.abs(rest) - 1.0), axis=-1)
    return xp.abs(xp.take_along_axis(rest, pick[..., None], axis=-1)[..., 0].imag) > 1e-8


@exportable
class LocatedPoints(eqx.Module):
    """Special points that a continuation located on a branch, gathered in padded slots inside a
    compiled program (:func:`~wingrock_jax.periodic.located_points`).

    ``kind`` (k,) codes (index into KINDS); ``index`` (k,) the point's index on the branch (−1:
    an unused slot); ``z`` (k, n + 2) the points; ``ok`` (k,) a used slot; ``peaks`` (k, n)
    peak |x_i| of the point's orbit; ``extra``: a pytree of (k, ...) arrays, slot by slot the
    :attr:`~wingrock_jax.branch.SpecialPoint.extra` of the fold slots (e.g.
    ``{"dlam_dparams": {name: (k,)}}``; ignored in slots of other kinds). A batch has a leading
    member axis on every array.
    """

    kind: jax.Array
    index: jax.Array
    z: jax.Array
    ok: jax.Array
    peaks: jax.Array
    extra: dict

    def by_index(self) -> dict:
        """The used slots of one branch (concrete arrays) as {branch index: (peaks, extra)},
        ``extra`` in Python floats."""
        out = {}
        for s in range(int(np.shape(self.index)[0])):
            k = int(self.index[s])
            if k >= 0:
                fold = KINDS[int(self.kind[s])] == "fold"
                out[k] = (np.asarray(self.peaks[s]), jax.tree.map(lambda a: float(a[s]), self.extra) if fold else {})
        return out


def interpolate_guess(z: np.ndarray, values: np.ndarray, k: int) -> np.ndarray:
    """Linear interpolation between branch points k, k+1 at the zero of the test function."""
    a, b = values[k], values[k + 1]
    theta = a / (a - b)
    return z[k] + theta * (z[k + 1] - z[k])


def is_inside_bracket(z_loc: np.ndarray, z: np.ndarray, k: int) -> bool:
    """Whether a located point lies near the bracketing segment (guards against converging to
    a different special point): closer to the segment than the segment is long."""
    a, b = z[k], z[k + 1]
    seg = b - a
    length = np.linalg.norm(seg)
    theta = np.clip(np.dot(z_loc - a, seg) / length**2, 0.0, 1.0)
    return bool(np.linalg.norm(z_loc - (a + theta * seg)) <= max(length, 1e-9))
