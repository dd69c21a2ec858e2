"""Exact parameter sensitivities of located bifurcation points (implicit function theorem).

A fold of cycles is the root z* = (x0, T, λ) of the square minimally augmented system
F(z, p) = [G(z, p); g(z, p)] = 0 (:func:`wingrock_jax.bifurcations.locate`); a Hopf point is the
root of the extended Hopf system (:mod:`wingrock_jax.hopf`). Both are solved by the package's
Newton (:mod:`wingrock_jax.roots`), whose derivative with respect to any parameter leaf comes
from the implicit function theorem at the converged root,

    dz*/dp = −(∂F/∂z)⁻¹ ∂F/∂p,

never from differentiating Newton's iterations or a continuation history: ``jax.grad``,
``jax.jacfwd``, ``jax.jacrev`` and ``jax.vmap`` of user functions built on them work (second-order
forward derivatives through the fixed-step integrator dominate their compile time).

Units: those of the problem (λ in its branch units, the period in the field's time unit, the
amplitude in state units); sensitivities are "per unit parameter" in the parameter's own units.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._params_access import selected_values, set_params
from .bifurcations import locate
from .branch import SpecialPoint
from .hopf import HopfPoint, locate_hopf
from .results import Status
from .roots import newton, value_and_jacfwd
from .shooting import PeriodicOrbitProblem

MAX_MOVE = 0.3  # default trust region of fold_point: relative change of the orbit's size or period


def fold_point(problem: PeriodicOrbitProblem, params, z_guess, *, max_move: float = MAX_MOVE, throw: bool = False):
    """The fold of cycles near ``z_guess``, differentiable in ``params`` by the IFT:
    :func:`~wingrock_jax.bifurcations.locate` ``("fold", ...)`` from a point, as an array.

    **Arguments:**

    - ``problem``: the shooting problem (its λ is the fold's parameter).
    - ``params``: parameter pytree; every float leaf may be traced and differentiated.
    - ``z_guess``: (n + 2,) guess (x0, T, λ), e.g. ``SpecialPoint.z`` of a located fold; held
      constant (no derivative flows into it).
    - ``max_move``: the largest relative change of the orbit's size ‖x0‖ and of its period from
      the guess for the result to count as the same fold (continued by continuity). A Newton
      solve can land on another root: where the guess's fold family no longer exists, on the
      fold of another family (from the wing-rock fold at ω = 4.8 to ω = 4.5: an orbit 46 %
      larger). A step that really changes the fold by more (near a Bautin point, where the fold
      cycle shrinks to the Hopf point) is refused too: step in smaller increments from the
      latest fold, or raise ``max_move``. A positive finite number.
    - ``throw``: raise instead of returning NaN.

    **Returns:** z* of shape (n + 2,) (state, period, λ in the problem's units), all NaN where
    the result is not ``Status.CONVERGED``, and then its derivatives are NaN too. Traceable under
    ``jit``/``vmap``/``grad``/``jacfwd``/``jacrev``.

    **Raises:** with ``throw=True``, an ``EquinoxRuntimeError`` (also under ``jit``) with the
    result's message (Newton did not converge, or moved to another root).
    """
    sol = locate("fold", problem, z_guess, params, max_move=max_move, throw=throw)
    # A factor, not a `where`: the derivative is NaN too (a `where` would give it zero).
    return sol.value * jnp.where(sol.result == Status.CONVERGED, 1.0, jnp.nan)


def orbit_peak(problem: PeriodicOrbitProblem, z, params, index: int, n_samples: int = 64):
    """Exact peak |x_index| over the periodic orbit z, differentiable.

    The sampled maximum is refined by Newton on dx_index/dt = 0 (an extremum of x_index); the
    refined time s* is held constant under differentiation, which is exact because
    dx_index/ds vanishes at s* (envelope theorem). Where the phase condition pins the rate of
    x_index to zero at s = 0, s* = 0.

    **Arguments:**
    - ``problem``: the :class:`~wingrock_jax.shooting.PeriodicOrbitProblem`.
    - ``z``: (n + 2,) the orbit (x0, T, λ).
    - ``params``: the field's parameters (a pytree); any float leaf may be differentiated.
    - ``index``: the state component k.
    - ``n_samples``: the samples over one period whose largest starts Newton.

    **Returns:** the peak |x_k|, a scalar in state units.
    """
    x0, period, lam = problem.split(z)
    p_at = problem.params_at(params, lam)
    samples = problem.trajectory(z, params, n_samples)
    s0 = jnp.argmax(jnp.abs(samples[:, index])) / n_samples

    def state_at(s, x0, period, p_at):
        return problem.integrator.flow(problem.vector_field, x0, s * period, p_at)

    def slope(s, args):  # s (1,)
        x0, period, p_at = args
        return problem.vector_field(state_at(s[0], x0, period, p_at), p_at)[index, None]

    sol = newton(
        slope,
        jnp.asarray(s0, dtype=jnp.float64)[None],
        jax.lax.stop_gradient((x0, period, p_at)),
        tol=1e-13,
        max_steps=20,
    )
    s_star = jax.lax.stop_gradient(sol.value[0])
    return jnp.abs(state_at(s_star, x0, period, p_at)[index])


def fold_values(problem: PeriodicOrbitProblem, params, z_guess, amplitude_index: int) -> dict:
    """λ, period and the exact peak |x_k| of the fold of cycles near ``z_guess``, for any problem.

    Differentiable in ``params`` (any leaf), through :func:`fold_point` and :func:`orbit_peak`.

    **Arguments:**
    - ``problem``: the :class:`~wingrock_jax.shooting.PeriodicOrbitProblem`.
    - ``params``: the field's parameters (a pytree).
    - ``z_guess``: (n + 2,) the guess (x0, T, λ), e.g. ``SpecialPoint.z`` of a located fold.
    - ``amplitude_index``: the state component k of the amplitude.

    **Returns:** ``{"lam", "period", "amplitude"}``: λ in the problem's units, the period in the
    field's time unit, the amplitude in state units (NaN where the fold was not located).
    """
    z = fold_point(problem, params, z_guess)
    n = problem.n
    return {"lam": z[n + 1], "period": z[n], "amplitude": orbit_peak(problem, z, params, amplitude_index)}


@eqx.filter_jit
def _fold_jacobian(problem, params, z_guess, leaves, index, quantities_of):
    def quantities(values):
        return quantities_of(problem, set_params(params, values), z_guess, index)

    return value_and_jacfwd(quantities, selected_values(params, leaves))


def to_python(tree):
    """A pytree of arrays as Python floats (0-d leaves) and nested lists (the rest), for JSON."""
    return jax.tree.map(lambda a: float(a) if np.ndim(a) == 0 else np.asarray(a).tolist(), tree)


def fold_sensitivity(
    fold: SpecialPoint,
    problem: PeriodicOrbitProblem,
    params,
    leaves: tuple[str, ...],
    amplitude_index: int | None = None,
    *,
    quantities=fold_values,
) -> dict:
    """Values and exact derivatives of any problem's located fold (:func:`fold_values`).

    One compiled program per problem, leaves and ``quantities``, from forward-mode derivatives
    through the implicit function theorem at the fold.

    **Arguments:**
    - ``fold``: a converged fold :class:`~wingrock_jax.branch.SpecialPoint` (with its ``z``).
    - ``problem``: its shooting problem.
    - ``params``: the field's parameters (any pytree).
    - ``leaves``: names of the scalar (or array) leaves to differentiate by.
    - ``amplitude_index``: the state component k of the amplitude; ``None`` for the fold's
      largest component of x0.
    - ``quantities``: ``(problem, params, z_guess, k) -> {name: value}`` of the fold, a
      module-level function (it keys the compiled program), :func:`fold_values` by default.

    **Returns:** ``{"value": {"lam", "period", "amplitude"}, "jacobian": {quantity: {leaf:
    derivative}}}`` (the keys of ``quantities``) as Python floats and lists, in the problem's
    units per unit parameter.

    **Raises:** ``ValueError`` unless ``fold`` is converged and carries its ``z``.
    """
    if fold.z is None or fold.status != Status.CONVERGED.label:
        raise ValueError(f"fold must be a converged SpecialPoint, got status {fold.status!r}")
    k = int(np.argmax(np.abs(fold.z[: problem.n]))) if amplitude_index is None else int(amplitude_index)
    value, jac = _fold_jacobian(problem, params, jnp.asarray(fold.z), tuple(leaves), k, quantities)
    return {"value": to_python(value), "jacobian": to_python(jac)}


def hopf_point(vector_field, params, guess: HopfPoint, parameter: str) -> HopfPoint:
    """The Hopf point near ``guess``, located again with ``params`` (differentiable, IFT).

    **Arguments:**
    - ``vector_field``: ``f(x, params) -> dx/dt``, x of shape (n,).
    - ``params``: the field's parameters (a pytree); any float leaf may be traced.
    - ``guess``: a located :class:`~wingrock_jax.hopf.HopfPoint`; held constant (no derivative
      flows into it).
    - ``parameter``: the leaf the Hopf point lies in.

    **Returns:** the :class:`~wingrock_jax.hopf.HopfPoint`.
    """
    return locate_hopf(
        vector_field,
        params,
        parameter,
        jax.lax.stop_gradient(guess.x),
        jax.lax.stop_gradient(guess.lam),
        jax.lax.stop_gradient(guess.frequency),
        jax.lax.stop_gradient(guess.q),
    )


def hopf_values(vector_field, params, guess: HopfPoint, parameter: str) -> dict:
    """λ, frequency and l1 of the Hopf point near ``guess``, for any field.

    **Arguments:**
    - ``vector_field``: ``f(x, params) -> dx/dt``, x of shape (n,).
    - ``params``: the field's parameters (a pytree).
    - ``guess``: a located :class:`~wingrock_jax.hopf.HopfPoint`.
    - ``parameter``: the leaf the Hopf point lies in.

    **Returns:** ``{"lam", "frequency", "lyapunov_coefficient"}``: λ in the units of ``params``, the
    frequency in rad per time unit, the first Lyapunov coefficient.
    """
    h = hopf_point(vector_field, params, guess, parameter)
    return {"lam": h.lam, "frequency": h.frequency, "lyapunov_coefficient": h.lyapunov_coefficient}


@eqx.filter_jit
def _hopf_jacobian(vector_field, params, guess, leaves, parameter, quantities_of):
    def quantities(values):
        return quantities_of(vector_field, set_params(params, values), guess, parameter)

    return value_and_jacfwd(quantities, selected_values(params, leaves))


def hopf_sensitivity(
    vector_field, params, parameter: str, guess: HopfPoint, leaves: tuple[str, ...], *, quantities=hopf_values
) -> dict:
    """Values and exact derivatives of any field's Hopf point (:func:`hopf_values`).

    **Arguments:**
    - ``vector_field``: ``f(x, params) -> dx/dt``, x of shape (n,).
    - ``params``: the field's parameters (a pytree).
    - ``parameter``: the leaf the Hopf point lies in.
    - ``guess``: a located :class:`~wingrock_jax.hopf.HopfPoint` for these ``params``.
    - ``leaves``: the leaves to differentiate by (not ``parameter`` itself).
    - ``quantities``: ``(vector_field, params, guess, parameter) -> {name: value}``, a
      module-level function (it keys the compiled program), :func:`hopf_values` by default.

    **Returns:** ``{"value": {"lam", "frequency", "lyapunov_coefficient"}, "jacobian": {quantity: {leaf:
    derivative}}}`` as Python floats and lists, per unit parameter.
    """
    value, jac = _hopf_jacobian(vector_field, params, guess, tuple(leaves), parameter, quantities)
    return {"value": to_python(value), "jacobian": to_python(jac)}


__all__ = [
    "fold_point",
    "fold_sensitivity",
    "fold_values",
    "hopf_point",
    "hopf_sensitivity",
    "hopf_values",
    "orbit_peak",
    "to_python",
]
