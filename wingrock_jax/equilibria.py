"""Equilibria, their Jacobians (by autodiff) and eigenvalues along a parameter (root locus)."""

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from ._params_access import set_param


def jacobian(vector_field: Callable, x, params):
    """∂f/∂x at (x, params) by forward-mode autodiff, shape (n, n)."""
    return jax.jacfwd(vector_field)(jnp.asarray(x, dtype=jnp.float64), params)


def equilibrium(vector_field: Callable, x_guess, params, *, tol: float = 1e-12, max_steps: int = 50):
    """An equilibrium f(x, params) = 0 near ``x_guess`` by Newton (optimistix), shape (n,)."""
    sol = optx.root_find(
        lambda x, p: vector_field(x, p),
        optx.Newton(rtol=tol, atol=tol),
        jnp.asarray(x_guess, dtype=jnp.float64),
        args=params,
        max_steps=max_steps,
    )
    return sol.value


def root_locus(vector_field: Callable, x_eq, params, parameter: str, values):
    """Eigenvalues of the Jacobian at the equilibrium ``x_eq`` for each parameter value.

    ``values``: (k,) parameter values in the units of ``params`` (radians for α). The equilibrium
    is held at ``x_eq`` (the wing-rock models' trivial state is an equilibrium for every α); for a
    moving equilibrium locate it per value with :func:`equilibrium` first. Returns (k, n) complex,
    each row sorted by increasing imaginary part.
    """
    values = jnp.asarray(values, dtype=jnp.float64)
    eigs = np.asarray(_eigenvalues_along(vector_field, jnp.asarray(x_eq, dtype=jnp.float64), params, parameter, values))
    return np.take_along_axis(eigs, np.argsort(eigs.imag, axis=1), axis=1)


@eqx.filter_jit
def _eigenvalues_along(vector_field, x_eq, params, parameter, values):
    def eig_at(value):
        return jnp.linalg.eigvals(jacobian(vector_field, x_eq, set_param(params, parameter, value)))

    return jax.vmap(eig_at)(values)


jacobian_jit = eqx.filter_jit(jacobian)
