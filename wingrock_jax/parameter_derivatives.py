"""First-order parameter derivatives of fold and Hopf parameter values, for every parameter leaf.

Both follow from the implicit function theorem with first derivatives of the defining equations
only, so they are cheap enough to compute inside a whole-branch program for every leaf at once:

- **Fold of a branch** ``G(u, λ, θ) = 0`` (u: every unknown but λ; θ: the parameters): along the
  fold family ``G_u u' + G_λ λ' + G_θ = 0``; with ψ the left null vector of the singular ``G_u``,
  ``dλ*/dθ = −ψᵀG_θ / ψᵀG_λ``.
- **Hopf point** of an equilibrium x*(λ, θ): Re μ(λ, θ) = 0 for the critical eigenvalue μ, so
  ``dλ*/dθ = −(∂ Re μ/∂θ) / (∂ Re μ/∂λ)`` with ``∂μ = ⟨p, (∂A) q⟩``, A = ∂f/∂x taken along the
  moving equilibrium (``∂x* = −A⁻¹ ∂f``), q the critical eigenvector and p its adjoint, ⟨p, q⟩ = 1.

(Derivatives of the fold's other unknowns, period or amplitude, need second derivatives: those
are :func:`wingrock_jax.sensitivity.fold_point`'s job.) Derivatives are returned flat, in the
order of ``jax.flatten_util.ravel_pytree(params)``; :func:`by_leaf_name` names them.
"""

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree


def fold_parameter_derivatives(residual, z, params):
    """dλ*/dθ at a fold z (m + 1,) of ``residual(z, params) = 0`` (λ = z[-1]); shape (P,),
    P the number of scalars in ``params``, in units of λ per unit parameter. Traceable."""
    flat, unravel = ravel_pytree(params)
    m1 = z.shape[0]
    jac = jax.jacfwd(lambda v: residual(v[:m1], unravel(v[m1:])))(jnp.concatenate([z, flat]))
    u, _, _ = jnp.linalg.svd(jac[:, : m1 - 1])
    psi = u[:, -1]  # left null vector of G_u at the fold
    return -(psi @ jac[:, m1:]) / (psi @ jac[:, m1 - 1])


def growth_rate_gradient(vector_field, x, params, q, p):
    """∂ Re μ/∂θ for every scalar θ of ``params``, the equilibrium ``x`` (n,) moving with it;
    shape (P,), flat as :func:`fold_parameter_derivatives`. μ is the eigenvalue of A = ∂f/∂x with
    A q = μ q and adjoint ``p`` (⟨p, q⟩ = 1, ⟨u, v⟩ = Σ conj(u_i) v_i). Traceable.

    All P directions go through one vmapped derivative: the entry of the continuation
    parameter is the Hopf crossing speed, the others give :func:`hopf_parameter_derivatives`.
    """
    flat, unravel = ravel_pytree(params)
    a = jax.jacfwd(vector_field)(x, params)

    def along(e):
        d_params = unravel(e)
        f_dot = jax.jvp(lambda th: vector_field(x, th), (params,), (d_params,))[1]
        x_dot = -jnp.linalg.solve(a, f_dot)
        a_dot = jax.jvp(lambda y, th: jax.jacfwd(vector_field)(y, th), (x, params), (x_dot, d_params))[1]
        return jnp.real(jnp.vdot(p, a_dot @ q))

    return jax.vmap(along)(jnp.eye(flat.shape[0]))


def unit_direction(params, set_leaf):
    """The flat (P,) unit vector of one leaf: ``set_leaf(zeros like params)`` sets it to 1."""
    return ravel_pytree(set_leaf(jax.tree.map(jnp.zeros_like, params)))[0]


def hopf_parameter_derivatives(gradient, crossing_speed):
    """dλ*/dθ at a Hopf point, shape (P,), in units of λ per unit parameter, from
    :func:`growth_rate_gradient` and the crossing speed ∂ Re μ/∂λ. The entry of the
    continuation parameter's own leaf is −1 and means nothing. Traceable."""
    return -gradient / crossing_speed


def by_leaf_name(params, flat_values, exclude: str | None = None) -> dict:
    """``{leaf name: value}`` for flat per-scalar values (P,) in ``ravel_pytree`` order: floats
    for scalar leaves, lists for array leaves. Names are the leaves' attribute or key paths;
    ``exclude``: a leaf left out (the continuation parameter, whose entry means nothing)."""
    _, unravel = ravel_pytree(params)
    tree = unravel(jnp.asarray(flat_values))
    named = {}
    for path, value in jax.tree_util.tree_flatten_with_path(tree)[0]:
        name = jax.tree_util.keystr(path, simple=True, separator=".")
        if name == exclude:
            continue
        value = np.asarray(value)
        named[name] = float(value) if value.ndim == 0 else value.tolist()
    return named
