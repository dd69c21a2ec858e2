"""First-order parameter derivatives of fold and Hopf parameter values, for chosen parameter leaves.

Both follow from the implicit function theorem with first derivatives of the defining equations
only, so they are cheap enough to compute inside a whole-branch program:

- **Fold of a branch** ``G(u, λ, θ) = 0`` (u: every unknown but λ; θ: the parameters): along the
  fold family ``G_u u' + G_λ λ' + G_θ = 0``; with ψ the left null vector of the singular ``G_u``,
  ``dλ*/dθ = −ψᵀG_θ / ψᵀG_λ``.
- **Hopf point** of an equilibrium x*(λ, θ): Re μ(λ, θ) = 0 for the critical eigenvalue μ, so
  ``dλ*/dθ = −(∂ Re μ/∂θ) / (∂ Re μ/∂λ)`` with ``∂μ = ⟨p, (∂A) q⟩``, A = ∂f/∂x taken along the
  moving equilibrium (``∂x* = −A⁻¹ ∂f``), q the critical eigenvector and p its adjoint, ⟨p, q⟩ = 1.

(Derivatives of a fold's other unknowns, period or amplitude, need second derivatives: that is
:func:`wingrock_jax.sensitivity.fold_point`'s job.) ``leaves`` name parameters of the pytree
(attributes of a Module or NamedTuple, keys of a dict); results are dicts ``{name: derivative}``
shaped like each leaf. Only the named leaves carry tangents, so that the programs stay small.
"""

import jax
import jax.numpy as jnp

from ._params_access import get_param, set_params


def fold_parameter_derivatives(residual, z, jac, params, leaves: tuple[str, ...]) -> dict:
    """dλ*/dθ at a fold z (m + 1,) of ``residual(z, params) = 0`` (λ = z[-1]), in units of λ
    per unit parameter. ``jac``: ∂G/∂z (m, m + 1) at z (e.g. the fold locator's last Newton
    Jacobian). Traceable."""
    u, _, _ = jnp.linalg.svd(jac[:, :-1])
    psi = u[:, -1]  # left null vector of G_u at the fold
    values = {name: get_param(params, name) for name in leaves}
    g_theta = jax.jacfwd(lambda v: psi @ residual(z, set_params(params, v)))(values)
    g_lam = psi @ jac[:, -1]
    return {name: -d / g_lam for name, d in g_theta.items()}


def growth_rate_gradient(vector_field, x, params, q, p, leaves: tuple[str, ...]) -> dict:
    """∂ Re μ/∂θ for the named leaves, the equilibrium ``x`` (n,) moving with them; μ is the
    eigenvalue of A = ∂f/∂x with A q = μ q and adjoint ``p`` (⟨p, q⟩ = 1, ⟨u, v⟩ = Σ conj(u_i)
    v_i). With the continuation parameter among the leaves, its entry is the Hopf crossing
    speed. Traceable."""
    values = {name: get_param(params, name) for name in leaves}
    a = jax.jacfwd(vector_field)(x, params)

    def growth(v):
        moved = set_params(params, v)
        shift = -jnp.linalg.solve(a, vector_field(x, moved))  # x*(θ) to first order
        a_moved = jax.jacfwd(vector_field)(x + shift, moved)
        return jnp.real(jnp.vdot(p, a_moved @ q))

    return jax.jacfwd(growth)(values)


def hopf_parameter_derivatives(gradient: dict, parameter: str) -> dict:
    """dλ*/dθ at a Hopf point, in units of λ per unit parameter, from
    :func:`growth_rate_gradient` taken over θ and the continuation ``parameter`` λ."""
    speed = gradient[parameter]
    return {name: -d / speed for name, d in gradient.items() if name != parameter}
