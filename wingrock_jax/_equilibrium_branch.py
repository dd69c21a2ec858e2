"""Branches of equilibria of any vector field: continuation, Hopf points and folds on them.

The equilibria of ``dx/dt = f(x, params)`` form the solution curve of ``G(z) = f(x, params(λ))``,
z = (x, λ) of shape (n + 1,), traced by the core's pseudo-arclength
:func:`~wingrock_jax.continuation` from a start corrected by Newton with λ pinned (or from a point of a branch, ``start``).
At every point the monitor stores the eigenvalues of ∂f/∂x and the Hopf test function
(Re ∏ (λ_i + λ_j) over the pairs of eigenvalues, :func:`hopf_test`). The continuation locates the zeros of two
tests as points of the branch (:class:`EquilibriumTests`), all traceable (jit / vmap):

- **Folds** (limit points): the λ-component of the tangent;
- **Hopf points**: the Hopf test, where the located zero has a complex pair (else it is a
  neutral saddle, which is not reported); each then refined by Newton on
  the extended Hopf system (:func:`wingrock_jax.hopf.locate_hopf`) from the located equilibrium
  and its eigenvector, which also gives its frequency and first Lyapunov coefficient (and its
  derivative in the parameters).

Both go into fixed, padded slots (``max_hopf``, ``max_folds``), so a whole branch with its special
points is one fixed-shape program: :mod:`wingrock_jax._field_sweep` runs it under ``vmap``. Unlike
:func:`~wingrock_jax.hopf.find_hopf`, the equilibrium may move with the parameter.
"""

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._continuation import ContinuationOptions, RawBranch, continuation, newton_corrector, sign_changes
from ._params_access import set_param
from .hopf import HopfPoint, locate_hopf
from .integrators import traced_once
from .program_store import exportable

COMPLEX_TOL = 1e-9  # |Im μ| above this counts as a complex eigenvalue


class EquilibriumProblem(eqx.Module):
    """Equilibria of ``vector_field(x, params)`` continued in the scalar leaf ``parameter``.

    **Arguments:** ``vector_field`` (``f(x, params) -> dx/dt``, x of shape (n,); kept under
    ``jit`` (:func:`~wingrock_jax.integrators.traced_once`), so that the nested derivatives of
    the Hopf system and the Lyapunov coefficient reuse one traced jaxpr of it); ``n`` the
    state dimension; ``parameter`` the name of the continued leaf of ``params``.
    """

    vector_field: Callable = eqx.field(static=True, converter=traced_once)
    n: int = eqx.field(static=True)
    parameter: str = eqx.field(static=True)

    def params_at(self, params, lam):
        """``params`` with the continued leaf set to λ.

        **Arguments:** ``params`` the parameter pytree; ``lam`` the value (scalar).

        **Returns:** the parameter pytree."""
        return set_param(params, self.parameter, lam)

    def residual(self, z, params):
        """G(z) = f(x, params(λ)).

        **Arguments:** ``z`` = (x, λ) of shape (n + 1,); ``params`` the parameter pytree.

        **Returns:** (n,) the vector field there."""
        return self.vector_field(z[: self.n], self.params_at(params, z[self.n]))

    def with_reference(self, z_ref):
        """The problem itself: equilibria have no phase condition (the locators ask every
        problem for its reference, as the periodic ones have).

        **Arguments:** ``z_ref`` (n + 1,), ignored.

        **Returns:** this problem."""
        return self


def hopf_test(eigenvalues):
    """ψ = Re ∏_{i<j} (λ_i + λ_j), of the eigenvalues (n,) of ∂f/∂x.

    It vanishes where two eigenvalues sum to zero: a complex pair on the imaginary axis (a Hopf
    point), or a real pair ±r (a neutral saddle, told apart where it is located: it has no
    complex pair, :func:`hopf_points`). Unlike the real part of a complex pair, it is defined
    and continuous where there is none: a pair born from two real eigenvalues with its real
    part already past zero, which crosses back within one step, still brackets its Hopf point.
    The product is real, its factors coming in conjugate pairs, and linear in the critical
    pair's real part near a Hopf point (unnormalised: a factor divided by the eigenvalues' size
    saturates at ±1 far from the zero, and regula falsi then crawls across a wide bracket). For
    a large system with large eigenvalues it may overflow to ±inf, which keeps its sign (the
    location then bisects).
    """
    i, j = np.triu_indices(eigenvalues.shape[-1], 1)
    return jnp.real(jnp.prod(eigenvalues[i] + eigenvalues[j]))


class EquilibriumMonitor(eqx.Module):
    """Stored at every equilibrium: eigenvalues (n,) complex and the Hopf test."""

    n: int = eqx.field(static=True)

    def __call__(self, z, jac, params):
        eig = jnp.linalg.eigvals(jac[:, : self.n])
        return {"eigenvalues": eig, "hopf_test": hopf_test(eig)}


FOLD, HOPF = 0, 1  # the tests of an equilibrium branch (RawBranch.special codes)


class EquilibriumTests(eqx.Module):
    """The test functions of an equilibrium branch at a point: the λ-component of the unit
    tangent (fold) and the monitor's Hopf test."""

    def __call__(self, z, tangent, monitor, params):
        return jnp.stack([tangent[-1], monitor["hopf_test"]])


def first_located(raw: RawBranch, test: int, size: int):
    """The indices of the first ``size`` points located as zeros of ``test`` (padded with −1),
    and how many sign changes of it the branch had (located or not); traceable."""
    index = jnp.nonzero(raw.special == test, size=size, fill_value=-1)[0]
    return index, sign_changes(raw, test)


def hopf_points(raw: RawBranch, size: int):
    """The indices of the first ``size`` located zeros of the Hopf test that have a complex
    eigenvalue pair (Hopf points; the others are neutral saddles), padded with −1, and how many
    sign changes of the test the branch had, its located neutral saddles left out; traceable."""
    paired = jnp.any(jnp.abs(jnp.imag(raw.monitor["eigenvalues"])) > COMPLEX_TOL, axis=-1)
    located = raw.special == HOPF
    index = jnp.nonzero(located & paired, size=size, fill_value=-1)[0]
    return index, sign_changes(raw, HOPF) - jnp.sum(located & ~paired)


def equilibrium_options(lam_min: float, lam_max: float, **overrides) -> ContinuationOptions:
    """Continuation settings for an equilibrium branch over [lam_min, lam_max].

    Steps from 1/200 to 1/20 of the range (in the norm of z = (x, λ)), 300 points, Newton up to
    12 iterations.

    **Arguments:** ``lam_min``, ``lam_max``: the parameter range; ``overrides``: any other
    :class:`~wingrock_jax.ContinuationOptions` field.

    **Returns:** the :class:`~wingrock_jax.ContinuationOptions`."""
    width = float(lam_max) - float(lam_min)
    settings = dict(
        ds=width / 200,
        ds_min=width * 1e-8,
        ds_max=width / 20,
        max_points=300,
        newton_max_iter=12,
        lam_min=float(lam_min),
        lam_max=float(lam_max),
    )
    settings.update(overrides)
    return ContinuationOptions(**settings)


@exportable  # stored (exported) programs return it
class EquilibriumBranch(eqx.Module):
    """Result of :func:`equilibrium_branch` (fixed shapes; slots padded, ``*_ok`` False there).

    ``raw``: the :class:`~wingrock_jax.RawBranch` (monitor: ``eigenvalues`` (cap, n),
    ``hopf_test`` (cap,)); ``hopf``: a :class:`~wingrock_jax.hopf.HopfPoint` with a leading slot
    axis (max_hopf,); ``hopf_ok`` (max_hopf,): located, converged and inside its bracket;
    ``n_hopf_brackets``: how many brackets there were (more than the slots: the rest are not
    located); ``fold_z`` (max_folds, n + 1) located folds (x, λ); ``fold_tangent``
    (max_folds, n + 1) the branch's unit tangent there, the way it went (to restart from a fold:
    :func:`equilibrium_branch`'s ``start``); ``fold_ok`` (max_folds,); ``n_fold_brackets``.
    """

    raw: RawBranch
    hopf: HopfPoint
    hopf_ok: jax.Array
    n_hopf_brackets: jax.Array
    fold_z: jax.Array
    fold_tangent: jax.Array
    fold_ok: jax.Array
    n_fold_brackets: jax.Array


def _hopf_at(problem: EquilibriumProblem, params, z):
    """The Hopf point at the located equilibrium z (x, λ) (n + 1,), by Newton on the Hopf system
    from z and the eigenvector of its critical pair; and whether it converged there."""
    n = problem.n
    a = jax.jacfwd(problem.vector_field)(z[:n], problem.params_at(params, z[n]))
    w, v = jnp.linalg.eig(a)
    pick = jnp.argmin(jnp.where(jnp.imag(w) > COMPLEX_TOL, jnp.abs(jnp.real(w)), jnp.inf))
    hopf = locate_hopf(problem.vector_field, params, problem.parameter, z[:n], z[n], jnp.imag(w[pick]), v[:, pick])
    near = jnp.abs(hopf.lam - z[n]) <= 1e-6 * (1.0 + jnp.abs(z[n]))
    finite = jnp.isfinite(hopf.lam) & jnp.isfinite(hopf.lyapunov_coefficient)
    return hopf, hopf.converged & near & (hopf.frequency > 0) & finite


def equilibrium_start(x0, lam_min):
    """The start of a branch from the guess ``x0`` (n,) at λ = ``lam_min``: ``(z0, direction)``,
    z0 = (x0, lam_min) and direction e_λ, (n + 1,) each (:func:`equilibrium_branch`'s ``start``)."""
    n = jnp.shape(x0)[0]
    z0 = jnp.concatenate([jnp.asarray(x0, dtype=jnp.float64), jnp.asarray(lam_min, dtype=jnp.float64)[None]])
    return z0, jnp.zeros(n + 1).at[n].set(1.0)


def equilibrium_branch(
    problem: EquilibriumProblem,
    params,
    x0,
    options: ContinuationOptions,
    *,
    max_hopf: int = 2,
    max_folds: int = 2,
    start=None,
) -> EquilibriumBranch:
    """Correct the equilibrium near ``x0`` at λ = ``options.lam_min``, continue it with λ
    increasing until it leaves [lam_min, lam_max] (or stops, with its reason), and locate its
    Hopf points and folds (module docstring); or, with ``start``, go on from a point of a branch
    the way it went there. Traceable: ``params``, ``x0`` and ``start`` may be traced.

    **Arguments:** ``problem``; ``params`` (pytree, ``problem.parameter`` one of its scalar
    leaves); ``x0`` (n,) guess of the equilibrium at lam_min; ``options``
    (:func:`equilibrium_options`); ``max_hopf``/``max_folds`` slots; ``start``: None, or
    ``(z, tangent)``, (n + 1,) each: a point (x, λ) of an equilibrium branch and its tangent
    there (a saved fold's ``fold_z`` and ``fold_tangent``, say, as AUTO-07p restarts from a
    labelled point); the branch starts at ``z``, corrected on the hyperplane through it normal
    to ``tangent`` (well posed at a fold), and its first step goes along ``tangent``. ``x0`` is
    then not used. With ``start = ((x0, lam_min), e_λ)`` the branch is the one without it.

    **Returns:** an :class:`EquilibriumBranch`. A start that does not converge gives a branch
    with ``raw.count == 0`` and no special points.
    """
    n = problem.n
    if start is None:
        start = equilibrium_start(x0, options.lam_min)
    z0, direction = (jnp.asarray(v, dtype=jnp.float64) for v in start)
    direction = direction / jnp.linalg.norm(direction)
    # Corrected apart (on the hyperplane through the start normal to its direction: λ pinned at
    # lam_min for a branch from x0) rather than by the continuation's first pass, which rejects
    # a corrected point farther than max_rel_change from its guess: a user's x0 may be far.
    z0, ok, _, _, _ = newton_corrector(problem.residual, z0, direction, direction @ z0, params, options.newton_tol, 40)
    z0 = jnp.where(ok, z0, jnp.nan)  # no equilibrium found: the branch ends at once (count 0)
    raw = continuation(
        problem.residual, z0, direction, params, options, monitor=EquilibriumMonitor(n), tests=EquilibriumTests()
    )
    slots, n_hopf = hopf_points(raw, max_hopf)
    hopf, ok = jax.vmap(lambda z: _hopf_at(problem, params, z))(raw.z[jnp.maximum(slots, 0)])
    folds, n_folds = first_located(raw, FOLD, max_folds)
    fold_ok = folds >= 0
    fold_z = jnp.where(fold_ok[:, None], raw.z[jnp.maximum(folds, 0)], jnp.nan)
    fold_tangent = jnp.where(fold_ok[:, None], raw.tangent[jnp.maximum(folds, 0)], jnp.nan)
    return EquilibriumBranch(raw, hopf, (slots >= 0) & ok, n_hopf, fold_z, fold_tangent, fold_ok, n_folds)


equilibrium_branch_jit = eqx.filter_jit(equilibrium_branch)

__all__ = [
    "EquilibriumBranch",
    "EquilibriumMonitor",
    "EquilibriumProblem",
    "EquilibriumTests",
    "equilibrium_branch",
    "equilibrium_branch_jit",
    "equilibrium_options",
    "equilibrium_start",
    "hopf_test",
]
