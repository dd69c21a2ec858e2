"""Exact parameter sensitivities of located bifurcation points (implicit function theorem).

A fold of cycles is the root z* = (x0, T, λ) of the square minimally augmented system
F(z, p) = [G(z, p); g(z, p)] = 0 (:mod:`wingrock_jax.bifurcations`); a Hopf point is the root
of the extended Hopf system (:mod:`wingrock_jax.hopf`). Their derivatives with respect to any
parameter leaf follow from the implicit function theorem at the converged root,

    dz*/dp = −(∂F/∂z)⁻¹ ∂F/∂p,

never from differentiating Newton's iterations or a continuation history.

Why a ``custom_jvp`` here rather than optimistix's ``ImplicitAdjoint`` alone: differentiating
the core's :func:`~wingrock_jax.bifurcations.locate` directly is correct (``jax.grad`` agrees
with central differences to 2e-8), but on this machine it compiled for 66 s (``jacfwd``) to
150 s (``grad``, ``vmap(grad)``): the adjoint transposes forward-mode derivatives through the
integrator, and the Newton matrix, ∂F/∂z and ∂F/∂p are compiled as separate programs.
:func:`fold_point` runs its own Newton loop whose every iteration forms one forward-mode
Jacobian over (z, the parameter leaves being differentiated) together (``symbolic_zeros``
tells which leaves those are), and its tangent is then a plain matrix product and solve, which
JAX transposes for free: ``jax.grad``, ``jax.jacfwd``, ``jax.jacrev`` and ``jax.vmap`` of user
functions built on it work, and compile in about a third of the time (second-order forward
derivatives through the fixed-step integrator dominate what is left: 20–60 s on 2 shared cores).

Units: those of the problem (λ in its branch units, the period in the field's time unit, the
amplitude in state units); sensitivities are "per unit parameter" in the parameter's own units.
"""

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from jax.custom_derivatives import SymbolicZero

from ._params_access import selected_values, set_params
from .bifurcations import bordering_vectors, extended_system
from .branch import SpecialPoint
from .hopf import HopfPoint, locate_hopf
from .shooting import PeriodicOrbitProblem


def _is_zero(t):
    return isinstance(t, SymbolicZero)


def _value_and_jacfwd(fn, x):
    """``(fn(x), jacfwd(fn)(x))`` from one trace of ``fn``: calling ``fn`` apart for the value
    traces and compiles a second copy of it (for the folds, a second Newton loop carrying
    second-order derivatives through the integrator)."""

    def with_value(v):
        y = fn(v)
        return y, y

    jac, value = jax.jacfwd(with_value, has_aux=True)(x)
    return value, jac


def _newton_with_jacobian(problem, params, z_guess, active, tol=1e-12, max_steps=30):
    """Newton on the fold system F(z) = 0 that also returns ∂F/∂z and ∂F/∂p_active at the root.

    ``active``: tuple of bools, one per leaf of ``params`` (flattened): the leaves whose
    columns ∂F/∂p are wanted. Each iteration forms one forward-mode Jacobian over
    (z, active leaves) together, so the Newton matrix and the IFT's right-hand side share
    one compiled derivative (compiling them apart tripled the compile time). The Jacobians
    returned are those of the last iterate before the converged point, which differ from the
    Jacobians at the root by O(|last Newton step|) ≤ ``tol``.

    **Returns:** ``(z (m,), converged, jac_z (m, m), jac_p (m, P_active))``.
    """
    b, c = jax.lax.stop_gradient(bordering_vectors("fold", problem, z_guess, params))
    leaves, treedef = jax.tree.flatten(params)
    picked = [jnp.ravel(leaf) for leaf, on in zip(leaves, active) if on]
    sizes = [p.shape[0] for p in picked]
    flat_active = jnp.concatenate(picked) if picked else jnp.zeros(0)
    m = z_guess.shape[0]

    def full(v):
        chunks = jnp.split(v[m:], np.cumsum(sizes)[:-1]) if sizes else []
        it = iter(chunks)
        new_leaves = [jnp.reshape(next(it), jnp.shape(leaf)) if on else leaf for leaf, on in zip(leaves, active)]
        return extended_system("fold", problem, v[:m], jax.tree.unflatten(treedef, new_leaves), b, c)

    def linearise(w):
        return _value_and_jacfwd(full, jnp.concatenate([w, flat_active]))

    def cond(state):
        w, _, step, k = state
        return (step > tol) & (k < max_steps) & jnp.all(jnp.isfinite(w))

    def body(state):
        w, _, _, k = state
        f, jac = linearise(w)
        dw = jnp.linalg.solve(jac[:, :m], f)
        return w - dw, jac, jnp.max(jnp.abs(dw)), k + 1

    jac0 = jnp.zeros((m, m + flat_active.shape[0]))
    state = (z_guess, jac0, jnp.asarray(jnp.inf), jnp.asarray(0))
    z, jac, step, _ = jax.lax.while_loop(cond, body, state)
    residual = jnp.max(jnp.abs(full(jnp.concatenate([z, flat_active]))))
    converged = (step <= tol) & (residual < 1e-8)
    return z, converged, jac[:, :m], jac[:, m:]


MAX_MOVE = 0.3  # default trust region of fold_point: relative change of the orbit's size or period

# fold_point's outcome codes (a float output of the custom_jvp, so that it can carry a zero tangent)
_SOLVED, _NOT_CONVERGED, _MOVED = 0.0, 1.0, 2.0


def _outcome(problem, z, z_guess, converged, max_move):
    """Whether the solve converged, and to the fold it started from: a Newton solve can land on
    another root of the fold system (another fold family, once the parameters have moved past
    where the guess's family exists). The fold's identity by continuity is its orbit's size ‖x0‖
    (invariant under a symmetry x -> -x, which moves the phase point by half a period) and its
    period: each may change by at most ``max_move`` relative to the guess."""
    n = problem.n
    size, size0 = jnp.linalg.norm(z[:n]), jnp.linalg.norm(z_guess[:n])
    move = jnp.maximum(jnp.abs(size - size0) / size0, jnp.abs(z[n] - z_guess[n]) / jnp.abs(z_guess[n]))
    return jnp.where(~converged, _NOT_CONVERGED, jnp.where(move > max_move, _MOVED, _SOLVED))


@functools.partial(jax.custom_jvp, nondiff_argnums=(3,))
def _fold_point(problem, params, z_guess, max_move):
    n_leaves = len(jax.tree.leaves(params))
    z, ok, _, _ = _newton_with_jacobian(problem, params, z_guess, (False,) * n_leaves)
    code = _outcome(problem, z, z_guess, ok, max_move)
    return jnp.where(code == _SOLVED, z, jnp.nan), code


def _fold_point_jvp(max_move, primals, tangents):
    problem, params, z_guess = primals
    d_leaves = jax.tree.leaves(tangents[1], is_leaf=_is_zero)
    active = tuple(not _is_zero(t) for t in d_leaves)
    z, ok, jac_z, jac_p = _newton_with_jacobian(problem, params, z_guess, active)
    code = _outcome(problem, z, z_guess, ok, max_move)
    z = jnp.where(code == _SOLVED, z, jnp.nan)
    d_flat = [jnp.ravel(t) for t in d_leaves if not _is_zero(t)]
    if not d_flat:
        return (z, code), (jnp.zeros_like(z), jnp.zeros_like(code))
    # Where Newton failed, or found another fold, there is no root to differentiate: the
    # tangent is NaN, as the primal (the Jacobians of the last iterate would give a finite,
    # meaningless derivative). A factor, not a `where`: transposed for reverse mode, a `where`
    # would give a zero gradient.
    failed = jnp.where(code == _SOLVED, 1.0, jnp.nan)
    return (z, code), (failed * -jnp.linalg.solve(jac_z, jac_p @ jnp.concatenate(d_flat)), jnp.zeros_like(code))


_fold_point.defjvp(_fold_point_jvp, symbolic_zeros=True)


def fold_point(problem: PeriodicOrbitProblem, params, z_guess, *, max_move: float = MAX_MOVE, throw: bool = False):
    """The fold of cycles near ``z_guess``, differentiable in ``params`` by the IFT.

    **Arguments:**
    - ``problem``: the shooting problem (its λ is the fold's parameter).
    - ``params``: parameter pytree; every float leaf may be traced and differentiated.
    - ``z_guess``: (n + 2,) guess (x0, T, λ), e.g. ``SpecialPoint.z`` of a located fold; held
      constant (no derivative flows into it).
    - ``max_move``: the largest relative change of the orbit's size ‖x0‖ and of its period from
      the guess for the result to count as the same fold (continued by continuity). A Newton
      solve can land on another root: where the guess's fold family no longer exists, on the
      fold of another family (README, "Gradients": an orbit 46 % larger). A step that really
      changes the fold by more (near a Bautin point,
      where the fold cycle shrinks to the Hopf point) is refused too: step in smaller
      increments from the latest fold, or raise ``max_move``.
    - ``throw``: raise (an ``EquinoxRuntimeError``, also under ``jit``) instead of returning NaN,
      with a message saying whether Newton did not converge or moved to another root.

    **Returns:** z* of shape (n + 2,), all NaN where Newton did not converge or moved to another
    root, and then its derivatives are NaN too. Traceable under
    ``jit``/``vmap``/``grad``/``jacfwd``/``jacrev``.
    """
    z_guess = jax.lax.stop_gradient(jnp.asarray(z_guess, dtype=jnp.float64))
    z, code = _fold_point(problem, params, z_guess, float(max_move))
    if throw:
        z = eqx.error_if(z, code == _NOT_CONVERGED, "fold_point: Newton did not converge from z_guess")
        z = eqx.error_if(z, code == _MOVED, f"fold_point: the solve moved to another root (the orbit's size or "
                         f"period changed by more than max_move = {max_move:g} relative to z_guess); step from a nearer fold")
    return z


def orbit_peak(problem: PeriodicOrbitProblem, z, params, index: int, n_samples: int = 64):
    """Exact peak |x_index| over the periodic orbit z (units of the state), differentiable.

    The sampled maximum is refined by Newton on dx_index/dt = 0 (an extremum of x_index); the
    refined time s* is held constant under differentiation, which is exact because
    dx_index/ds vanishes at s* (envelope theorem). Where the phase condition pins the rate of
    x_index to zero at s = 0, s* = 0.
    """
    x0, period, lam = problem.split(z)
    p_at = problem.params_at(params, lam)
    samples = problem.trajectory(z, params, n_samples)
    s0 = jnp.argmax(jnp.abs(samples[:, index])) / n_samples

    def state_at(s, x0, period):
        return problem.integrator.flow(problem.vector_field, x0, s * period, p_at)

    def slope(s, args):
        x0, period = args
        return problem.vector_field(state_at(s, x0, period), p_at)[index]

    sol = optx.root_find(
        slope,
        optx.Newton(rtol=1e-13, atol=1e-13),
        jnp.asarray(s0, dtype=jnp.float64),
        args=jax.lax.stop_gradient((x0, period)),
        max_steps=20,
        throw=False,
    )
    s_star = jax.lax.stop_gradient(sol.value)
    return jnp.abs(state_at(s_star, x0, period)[index])


def fold_values(problem: PeriodicOrbitProblem, params, z_guess, amplitude_index: int) -> dict:
    """λ (problem units), period and the exact peak |x_k| over the cycle (state units) of the
    fold near ``z_guess``, for any problem; differentiable in ``params`` (any leaf)."""
    z = fold_point(problem, params, z_guess)
    n = problem.n
    return {"lam": z[n + 1], "period": z[n], "amplitude": orbit_peak(problem, z, params, amplitude_index)}


@eqx.filter_jit
def _fold_jacobian(problem, params, z_guess, leaves, index, quantities_of):
    def quantities(values):
        return quantities_of(problem, set_params(params, values), z_guess, index)

    return _value_and_jacfwd(quantities, selected_values(params, leaves))


def to_python(tree):
    """A pytree of arrays as Python floats (0-d leaves) and nested lists (the rest), for JSON."""
    return jax.tree.map(lambda a: float(a) if np.ndim(a) == 0 else np.asarray(a).tolist(), tree)


def fold_sensitivity(fold: SpecialPoint, problem: PeriodicOrbitProblem, params, leaves: tuple[str, ...],
                     amplitude_index: int | None = None, *, quantities=fold_values) -> dict:
    """Values and exact derivatives of any problem's located fold (:func:`fold_values`).

    **Arguments:** ``fold`` a converged fold :class:`SpecialPoint`; ``problem`` its shooting
    problem; ``params`` (any pytree); ``leaves`` names of scalar (or array) leaves;
    ``amplitude_index`` the component k of the amplitude (default: the fold's largest component
    of x0); ``quantities``: ``(problem, params, z_guess, k) -> {name: value}`` of the fold, a
    module-level function (it keys the compiled program), :func:`fold_values` by default.

    **Returns:** ``{"value": {"lam", "period", "amplitude"}, "jacobian": {quantity: {leaf:
    derivative}}}`` (the keys of ``quantities``) in the problem's units per unit parameter.
    """
    if fold.z is None or fold.status != "converged":
        raise ValueError(f"fold must be a converged SpecialPoint, got status {fold.status!r}")
    k = int(np.argmax(np.abs(fold.z[: problem.n]))) if amplitude_index is None else int(amplitude_index)
    value, jac = _fold_jacobian(problem, params, jnp.asarray(fold.z), tuple(leaves), k, quantities)
    return {"value": to_python(value), "jacobian": to_python(jac)}


def hopf_point(vector_field, params, guess: HopfPoint, parameter: str) -> HopfPoint:
    """The Hopf point near ``guess``, re-located with ``params`` traced (differentiable, IFT)."""
    return locate_hopf(
        vector_field,
        params,
        parameter,
        jax.lax.stop_gradient(guess.x),
        jax.lax.stop_gradient(guess.lam),
        jax.lax.stop_gradient(guess.omega),
        jax.lax.stop_gradient(guess.q),
    )


def hopf_values(vector_field, params, guess: HopfPoint, parameter: str) -> dict:
    """λ (units of ``params``), frequency and l1 of the Hopf point near ``guess``, any field."""
    h = hopf_point(vector_field, params, guess, parameter)
    return {"lam": h.lam, "frequency": h.omega, "lyapunov": h.lyapunov}


@eqx.filter_jit
def _hopf_jacobian(vector_field, params, guess, leaves, parameter, quantities_of):
    def quantities(values):
        return quantities_of(vector_field, set_params(params, values), guess, parameter)

    return _value_and_jacfwd(quantities, selected_values(params, leaves))


def hopf_sensitivity(vector_field, params, parameter: str, guess: HopfPoint, leaves: tuple[str, ...], *,
                     quantities=hopf_values) -> dict:
    """Values and exact derivatives of any field's Hopf point (:func:`hopf_values`): ``{"value":
    {"lam", "frequency", "lyapunov"}, "jacobian": {quantity: {leaf: derivative}}}``.

    ``parameter``: the leaf the Hopf point lies in; ``guess``: a located
    :class:`~wingrock_jax.hopf.HopfPoint` for these ``params``; ``leaves``: the leaves to
    differentiate by (not ``parameter`` itself); ``quantities``: ``(vector_field, params, guess,
    parameter) -> {name: value}``, a module-level function, :func:`hopf_values` by default."""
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
