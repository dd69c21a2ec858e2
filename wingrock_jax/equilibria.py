"""Equilibria, their Jacobians (by autodiff) and eigenvalues along a parameter (root locus)."""

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._params_access import set_param
from .roots import newton


def jacobian(vector_field: Callable, x, params):
    """The Jacobian ∂f/∂x of the field at a state, by forward-mode autodiff.

    **Arguments:**
    - ``vector_field``: ``f(x, params) -> dx/dt``, x of shape (n,).
    - ``x``: (n,) the state, in the field's units.
    - ``params``: the field's parameters (a pytree).

    **Returns:** ∂f/∂x, shape (n, n), float64.
    """
    return jax.jacfwd(vector_field)(jnp.asarray(x, dtype=jnp.float64), params)


def equilibrium(vector_field: Callable, x_guess, params, *, tol: float = 1e-12, max_steps: int = 50):
    """An equilibrium f(x, params) = 0 near a guess, by Newton.

    Solved by :func:`wingrock_jax.roots.newton`, so the equilibrium is differentiable in
    ``params`` by the implicit function theorem.

    **Arguments:**
    - ``vector_field``: ``f(x, params) -> dx/dt``, x of shape (n,).
    - ``x_guess``: (n,) the starting guess.
    - ``params``: the field's parameters (a pytree).
    - ``tol``: Newton stops when the max-norm of its update is at most ``tol``.
    - ``max_steps``: the most Newton iterations.

    **Returns:** the equilibrium, shape (n,).

    **Raises:** ``EquinoxRuntimeError`` with the solve's message where Newton does not converge
    (also under ``jit``).
    """
    return newton(vector_field, x_guess, params, tol=tol, max_steps=max_steps, throw=True).value


def root_locus(vector_field: Callable, x_eq, params, parameter: str, values):
    """Eigenvalues of the Jacobian along the equilibrium through ``x_eq``, per parameter value.

    The equilibrium is followed from value to value by Newton from the previous one
    (:func:`equilibria_along`), so an equilibrium that moves with the parameter is tracked.

    **Arguments:**
    - ``vector_field``: ``f(x, params) -> dx/dt``, x of shape (n,).
    - ``x_eq``: (n,) an equilibrium, or a guess of it, at ``values[0]``.
    - ``params``: the field's parameters (a pytree).
    - ``parameter``: the name of the scalar leaf of ``params`` that varies.
    - ``values``: (k,) increasing parameter values, in the units of ``params`` (radians for α).

    **Returns:** NumPy (k, n) complex eigenvalues, each row sorted by increasing imaginary part;
    NaN rows where the equilibrium was lost (no convergence from the previous one).
    """
    _, eigs = equilibria_along(vector_field, x_eq, params, parameter, values)
    return _by_imaginary_part(eigs)


def sorted_eigenvalues(vector_field: Callable, x_eq, params, parameter: str, values):
    """:func:`root_locus`, traceable: ``values`` (k,) and ``x_eq`` (n,) arrays; returns the
    (k, n) complex eigenvalues, each row sorted by increasing imaginary part."""
    _, eigs = _along(vector_field, x_eq, params, parameter, values, 1e-10)
    return _by_imaginary_part(eigs)


def _by_imaginary_part(eigs):
    """Each row of ``eigs`` (k, n) sorted by increasing imaginary part; NumPy in, NumPy out."""
    xp = np if isinstance(eigs, np.ndarray) else jnp
    return xp.take_along_axis(eigs, xp.argsort(eigs.imag, axis=1), axis=1)


def equilibria_along(vector_field: Callable, x_guess, params, parameter: str, values, *, tol: float = 1e-10):
    """The equilibrium followed over ``values`` by Newton from the previous one, and its eigenvalues.

    Returns NumPy ``(xs (k, n), eigenvalues (k, n) complex)``; from the first value at which
    Newton does not reach ``tol`` (max-norm of f, relative to 1 + |x|) both are NaN. A natural
    continuation: fine for scanning (the scan's steps are small); for folds of equilibria use
    :func:`wingrock_jax.equilibrium_branch`.
    """
    values = jnp.asarray(values, dtype=jnp.float64)
    xs, eigs = _equilibria_along(vector_field, jnp.asarray(x_guess, dtype=jnp.float64), params, parameter, values, tol)
    return np.asarray(xs), np.asarray(eigs)


def _along(vector_field, x_guess, params, parameter, values, tol):
    def at(x_prev, value):
        p = set_param(params, parameter, value)
        x = newton(vector_field, x_prev, p, tol=tol, max_steps=20).value
        ok = jnp.max(jnp.abs(vector_field(x, p))) <= tol * (1.0 + jnp.max(jnp.abs(x)))
        x = jnp.where(ok, x, jnp.nan)
        eig = jnp.linalg.eigvals(jacobian(vector_field, x, p))
        return x, (x, eig)

    _, (xs, eigs) = jax.lax.scan(at, x_guess, values)
    return xs, eigs


_equilibria_along = eqx.filter_jit(_along)
jacobian_jit = eqx.filter_jit(jacobian)
