"""Detect and locate bifurcations of periodic orbits along a computed branch.

Detection (NumPy, after the jitted continuation) brackets sign changes of test functions stored
at every point: the λ-component of the tangent (fold, LPC), det(M + I) (period doubling, a
multiplier through −1) and Π(μ_i μ_j − 1) over nontrivial multipliers (torus / Neimark–Sacker,
a complex pair through the unit circle). Location solves a square extended system
``[G(z); g(z)] = 0`` by optimistix Newton with the implicit adjoint, so located points are
differentiable in the parameters. For folds and period doublings g is the minimally augmented
test function: the last component of the solution of the bordered system

    [[A, b], [cᵀ, 0]] [v; g] = [0; 1],     A = ∂G/∂u (fold)  or  M + I (period doubling),

which vanishes exactly where A is singular (b, c: singular vectors of A at the guess).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from .shooting import PeriodicOrbitProblem, floquet_multipliers, torus_test

KINDS = ("fold", "period_doubling", "torus")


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


class _Extended(eqx.Module):
    kind: str = eqx.field(static=True)
    problem: PeriodicOrbitProblem

    def __call__(self, z, args):
        params, b, c = args
        g = _test_value(self.kind, self.problem, z, params, b, c)
        return jnp.concatenate([self.problem.residual(z, params), g[None]])


def bordering_vectors(kind: str, problem: PeriodicOrbitProblem, z, params):
    """(b, c): left/right singular vectors of the smallest singular value at z (or zeros)."""
    if kind == "torus":
        m = problem.n + 1
        return jnp.zeros(m), jnp.zeros(m)
    a = _fold_matrix(problem, z, params) if kind == "fold" else _pd_matrix(problem, z, params)
    u, _, vt = jnp.linalg.svd(a)
    return u[:, -1], vt[-1]


def locate(kind: str, problem: PeriodicOrbitProblem, z_guess, params, *, tol=1e-12, max_steps=30):
    """Locate a bifurcation of ``kind`` near ``z_guess`` (n + 2,).

    Returns ``(z, converged, residual)``. Traceable and differentiable in ``params`` by the
    implicit function theorem (the guess and bordering vectors are held constant).
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
    z_guess = jax.lax.stop_gradient(jnp.asarray(z_guess, dtype=jnp.float64))
    b, c = jax.lax.stop_gradient(bordering_vectors(kind, problem, z_guess, params))
    system = _Extended(kind, problem)
    sol = optx.root_find(
        system,
        optx.Newton(rtol=tol, atol=tol),
        z_guess,
        args=(params, b, c),
        max_steps=max_steps,
        throw=False,
    )
    residual = jnp.max(jnp.abs(system(sol.value, (params, b, c))))
    return sol.value, sol.result == optx.RESULTS.successful, residual


locate_jit = eqx.filter_jit(locate)


def brackets(test_values: np.ndarray) -> np.ndarray:
    """Indices k with a sign change of the test function between points k and k + 1."""
    v = np.asarray(test_values)
    finite = np.isfinite(v[:-1]) & np.isfinite(v[1:])
    return np.nonzero(finite & (np.sign(v[:-1]) * np.sign(v[1:]) < 0))[0]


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
