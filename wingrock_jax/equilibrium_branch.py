"""Branches of equilibria of any vector field: continuation, Hopf points and folds on them.

The equilibria of ``dx/dt = f(x, params)`` form the solution curve of ``G(z) = f(x, params(λ))``,
z = (x, λ) of shape (n + 1,), traced by the core's pseudo-arclength
:func:`~wingrock_jax.continuation.continuation` from a start corrected by Newton with λ pinned.
At every point the monitor stores the eigenvalues of ∂f/∂x and the Hopf test function
(the largest real part of a complex eigenvalue pair). Then, all traceable (jit / vmap):

- **Hopf points**: sign changes of the Hopf test between consecutive points, a complex pair on
  both sides; each refined by Newton on the extended Hopf system
  (:func:`wingrock_jax.hopf.locate_hopf`) from the interpolated point and its eigenvector, which
  also gives its frequency and first Lyapunov coefficient.
- **Folds** (limit points): sign changes of the λ-component of the tangent, each located on its
  bracketing segment as a root of [G; t_λ] (:func:`wingrock_jax.bifurcations.locate`).

Both go into fixed, padded slots (``max_hopf``, ``max_folds``), so a whole branch with its special
points is one fixed-shape program: :mod:`wingrock_jax.field_sweep` runs it under ``vmap``. Unlike
:func:`~wingrock_jax.hopf.find_hopf`, the equilibrium may move with the parameter.
"""

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp

from ._params_access import set_param
from .bifurcations import first_sign_changes, special_slots
from .continuation import ContinuationOptions, RawBranch, continuation, newton_corrector
from .hopf import HopfPoint, locate_hopf
from .integrators import traced_once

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
        return set_param(params, self.parameter, lam)

    def residual(self, z, params):
        """f(x, params(λ)), shape (n,), for z = (x, λ) of shape (n + 1,)."""
        return self.vector_field(z[: self.n], self.params_at(params, z[self.n]))

    def with_reference(self, z_ref):
        """The problem itself: equilibria have no phase condition (the locators ask every
        problem for its reference, as the periodic ones have)."""
        return self


def hopf_test(eigenvalues):
    """The largest real part of a complex eigenvalue, NaN without one (no bracket there)."""
    is_complex = jnp.abs(jnp.imag(eigenvalues)) > COMPLEX_TOL
    growth = jnp.max(jnp.where(is_complex, jnp.real(eigenvalues), -jnp.inf))
    return jnp.where(jnp.any(is_complex), growth, jnp.nan)


class EquilibriumMonitor(eqx.Module):
    """Stored at every equilibrium: eigenvalues (n,) complex and the Hopf test."""

    n: int = eqx.field(static=True)

    def __call__(self, z, jac, params):
        eig = jnp.linalg.eigvals(jac[:, : self.n])
        return {"eigenvalues": eig, "hopf_test": hopf_test(eig)}


def equilibrium_options(lam_min: float, lam_max: float, **overrides) -> ContinuationOptions:
    """Continuation settings for an equilibrium branch over [lam_min, lam_max]: steps from 1/200
    to 1/20 of the range (in the norm of z = (x, λ)), 300 points, Newton up to 12 iterations."""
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


class EquilibriumBranch(eqx.Module):
    """Result of :func:`equilibrium_branch` (fixed shapes; slots padded, ``*_ok`` False there).

    ``raw``: the :class:`~wingrock_jax.continuation.RawBranch` (monitor: ``eigenvalues`` (cap, n),
    ``hopf_test`` (cap,)); ``hopf``: a :class:`~wingrock_jax.hopf.HopfPoint` with a leading slot
    axis (max_hopf,); ``hopf_ok`` (max_hopf,): located, converged and inside its bracket;
    ``n_hopf_brackets``: how many brackets there were (more than the slots: the rest are not
    located); ``fold_z`` (max_folds, n + 1) located folds (x, λ); ``fold_ok`` (max_folds,);
    ``n_fold_brackets``.
    """

    raw: RawBranch
    hopf: HopfPoint
    hopf_ok: jax.Array
    n_hopf_brackets: jax.Array
    fold_z: jax.Array
    fold_ok: jax.Array
    n_fold_brackets: jax.Array


def _hopf_in_bracket(problem: EquilibriumProblem, params, z_a, z_b, h_a, h_b):
    """The Hopf point bracketed by equilibria z_a, z_b (Hopf tests h_a, h_b), by Newton from the
    linear interpolation and the eigenvector there; and whether it converged inside the bracket."""
    n = problem.n
    theta = jnp.clip(h_a / (h_a - h_b), 0.0, 1.0)
    z = z_a + theta * (z_b - z_a)
    a = jax.jacfwd(problem.vector_field)(z[:n], problem.params_at(params, z[n]))
    w, v = jnp.linalg.eig(a)
    pick = jnp.argmin(jnp.where(jnp.imag(w) > COMPLEX_TOL, jnp.abs(jnp.real(w)), jnp.inf))
    hopf = locate_hopf(problem.vector_field, params, problem.parameter, z[:n], z[n], jnp.imag(w[pick]), v[:, pick])
    low, high = jnp.minimum(z_a[n], z_b[n]), jnp.maximum(z_a[n], z_b[n])
    slack = 0.5 * (high - low) + 1e-12
    inside = (hopf.lam >= low - slack) & (hopf.lam <= high + slack) & (hopf.frequency > 0)
    finite = jnp.isfinite(hopf.lam) & jnp.isfinite(hopf.lyapunov)
    return hopf, hopf.converged & inside & finite


def equilibrium_branch(
    problem: EquilibriumProblem,
    params,
    x0,
    options: ContinuationOptions,
    *,
    max_hopf: int = 2,
    max_folds: int = 2,
) -> EquilibriumBranch:
    """Correct the equilibrium near ``x0`` at λ = ``options.lam_min``, continue it with λ
    increasing until it leaves [lam_min, lam_max] (or stops, with its reason), and locate its
    Hopf points and folds (module docstring). Traceable: ``params`` and ``x0`` may be traced.

    **Arguments:** ``problem``; ``params`` (pytree, ``problem.parameter`` one of its scalar
    leaves); ``x0`` (n,) guess of the equilibrium at lam_min; ``options``
    (:func:`equilibrium_options`); ``max_hopf``/``max_folds`` slots.

    **Returns:** an :class:`EquilibriumBranch`. A start that does not converge gives a branch
    with ``raw.count == 0`` and no special points.
    """
    n = problem.n
    lam0 = jnp.asarray(options.lam_min, dtype=jnp.float64)
    z0 = jnp.concatenate([jnp.asarray(x0, dtype=jnp.float64), lam0[None]])
    direction = jnp.zeros(n + 1).at[n].set(1.0)
    # Corrected apart (λ pinned at lam_min) rather than by the continuation's first pass, which
    # rejects a corrected point farther than max_rel_change from its guess: a user's x0 may be far.
    z0, ok, _, _, _ = newton_corrector(problem.residual, z0, direction, lam0, params, options.newton_tol, 40)
    z0 = jnp.where(ok, z0, jnp.nan)  # no equilibrium found: the branch ends at once (count 0)
    raw = continuation(problem.residual, z0, direction, params, options, monitor=EquilibriumMonitor(n))

    test = raw.monitor["hopf_test"]
    slots, n_hopf = first_sign_changes(test, raw.count, max_hopf)
    ks = jnp.maximum(slots, 0)
    hopf, ok = jax.vmap(lambda za, zb, ha, hb: _hopf_in_bracket(problem, params, za, zb, ha, hb))(
        raw.z[ks], raw.z[ks + 1], test[ks], test[ks + 1]
    )
    hopf_ok = (slots >= 0) & ok

    _, _, folds, fold_ok, n_folds = special_slots(problem, params, raw, max_folds, kinds=("fold",))
    return EquilibriumBranch(raw, hopf, hopf_ok, n_hopf, folds.value, fold_ok, n_folds["fold"])


equilibrium_branch_jit = eqx.filter_jit(equilibrium_branch)

__all__ = [
    "EquilibriumBranch",
    "EquilibriumMonitor",
    "EquilibriumProblem",
    "equilibrium_branch",
    "equilibrium_branch_jit",
    "equilibrium_options",
    "hopf_test",
]
