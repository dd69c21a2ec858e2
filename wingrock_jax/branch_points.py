"""Branch points of cycles, and the first point of the branches that leave a branch point or a
period doubling.

**Test function.** At a branch point (a symmetry-breaking pitchfork of cycles, or a
transcritical crossing) the shooting Jacobian ∂G/∂z (m, m + 1) loses rank, so the bordered
matrix [∂G/∂z; tᵀ] of the pseudo-arclength corrector (t the unit tangent) is singular there and
its determinant changes sign; at a fold it does not (∂G/∂z keeps full rank). The monitor stores
c = d·t̂, t̂ a unit null vector of ∂G/∂z and d = det([∂G/∂z; t̂ᵀ]) over the product of the rows'
norms, smoothed (:func:`~wingrock_jax.linalg.scaled_det`: in [−1, 1], no overflow with many shooting
segments): c does not depend on the sign of t̂, so ``t·c`` with the branch's oriented tangent t
is the test function (:class:`~wingrock_jax.periodic.CycleTests`), located by the
continuation like the others: regula-falsi steps in arclength, each corrected by the loop's own
corrector, onto its zero.

**Switching.** At a branch point the null space of ∂G/∂z is two-dimensional: the second tangent
is its unit vector orthogonal to the branch's tangent (:func:`second_tangent`). A period
doubling of the T-cycle is a branch point of the 2T-problem (the cycle traversed twice): the new
branch starts along the null vector of M + I, the eigenvector of the multiplier −1, taken inside
the doubled problem's null space so that it keeps the phase condition
(:func:`period_doubling_start`).
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import linalg
from .integrators import FixedStepRK
from .multiple_shooting import MultipleShootingProblem


def branch_point_vector(jac):
    """c (m + 1,) with ``t·c`` the branch-point test at a point of tangent t; jac = ∂G/∂z (m, m+1)."""
    q, _ = linalg.qr_complete(jac.T)
    null = q[:, -1]
    return linalg.scaled_det(jnp.concatenate([jac, null[None, :]], axis=0)) * null


@eqx.filter_jit
def residual_and_jacobian(problem, z, params):
    """``(G(z) (m,), ∂G/∂z (m, m + 1))`` of any shooting problem, jitted: the one compiled
    program that switching evaluates."""

    def full(w):
        g = problem.residual(w, params)
        return g, g

    jac, g = jax.jacfwd(full, has_aux=True)(z)
    return g, jac


def _null_space(jac, dim: int):
    """The last ``dim`` right singular vectors of jac (m, m+1), as columns (m+1, dim)."""
    _, _, vt = np.linalg.svd(np.asarray(jac))
    return vt[-dim:].T


def second_tangent(problem, params, z_bp, t_branch):
    """The unit tangent (m + 1,) of the other branch through the branch point z_bp: the unit
    vector of the two-dimensional null space of ∂G/∂z at z_bp orthogonal to ``t_branch``."""
    basis = _null_space(residual_and_jacobian(problem, jnp.asarray(z_bp), params)[1], 2)
    t = np.asarray(t_branch, dtype=float)
    t_in = basis @ (basis.T @ t)
    t_in /= np.linalg.norm(t_in)
    other = basis[:, 0] - t_in * (t_in @ basis[:, 0])
    if np.linalg.norm(other) < 0.5:  # the first basis vector is (nearly) the branch's tangent
        other = basis[:, 1] - t_in * (t_in @ basis[:, 1])
    return other / np.linalg.norm(other)


def doubled_problem(problem):
    """The problem for the doubled period (twice the steps, or twice the segments)."""
    if isinstance(problem, MultipleShootingProblem):
        half = problem.fractions / 2
        return dataclasses.replace(problem, fractions=jnp.concatenate([half, half]))
    integrator = problem.integrator
    if isinstance(integrator, FixedStepRK):
        integrator = dataclasses.replace(integrator, n_steps=2 * int(integrator.n_steps))
    return dataclasses.replace(problem, integrator=integrator)


def double_point(problem, z):
    """A point of ``problem`` as a point of :func:`doubled_problem` (the cycle traversed twice);
    also maps tangents (the period's component doubles)."""
    z = jnp.asarray(z)
    if isinstance(problem, MultipleShootingProblem):
        starts = problem.starts(z)
        _, period, lam = problem.split(z)
        return doubled_problem(problem).pack(jnp.concatenate([starts, starts]), 2 * period, lam)
    n = problem.n
    return z.at[n].set(2 * z[n])


def period_doubling_start(problem, params, z_pd, t_branch):
    """The doubled problem, its point at the period doubling z_pd, and the unit direction of the
    period-doubled branch there: the eigenvector of the multiplier −1 (null vector of M + I)
    projected into the null space of the doubled problem's ∂G/∂z, orthogonal to the doubled
    branch's own tangent. Its sign is arbitrary (both signs give the same cycle shifted by T).

    **Returns:** ``(problem_2T, z_2T, direction)``.
    """
    z_pd = jnp.asarray(z_pd)
    n = problem.n
    monodromy = np.asarray(problem.monodromy_from_jacobian(residual_and_jacobian(problem, z_pd, params)[1]))
    _, _, vt = np.linalg.svd(monodromy + np.eye(n))
    eigvec = vt[-1]
    doubled = doubled_problem(problem)
    z2 = double_point(problem, z_pd)
    t2 = np.array(double_point(problem, jnp.asarray(t_branch)))
    t2 /= np.linalg.norm(t2)
    basis = _null_space(residual_and_jacobian(doubled, z2, params)[1], 2)
    t_in = basis @ (basis.T @ t2)
    t_in /= np.linalg.norm(t_in)
    probe = np.zeros(z2.shape[0])
    probe[:n] = eigvec
    direction = basis @ (basis.T @ probe)
    direction -= t_in * (t_in @ direction)
    direction /= np.linalg.norm(direction)
    return doubled, z2, direction


__all__ = [
    "branch_point_vector",
    "double_point",
    "doubled_problem",
    "period_doubling_start",
    "residual_and_jacobian",
    "second_tangent",
]
