"""Newton's method on a square system F(y, args) = 0, differentiable by the implicit function theorem.

The one solver of the package's extended systems (Hopf, fold, period doubling, torus), of
equilibria, and of any user's: ``newton(fn, y0, args)``, in the shape of ``optx.root_find``
(``fn(y, args)``, a result code, ``throw=``). Written out rather than taken from optimistix
because optimistix/lineax solves fail to trace inside ``shard_map`` on JAX 0.10; its small
solves are :func:`wingrock_jax.linalg.solve` (no batched LAPACK call under ``vmap``).

**Derivatives.** The solution y*(args) is differentiated by the IFT at the root,
``dy* = −(∂F/∂y)⁻¹ (∂F/∂args)·d args``, never through the iterations (a ``custom_jvp``, so
``jit``, ``vmap``, ``grad``, ``jacfwd`` and ``jacrev`` of functions built on it work: the tangent
is a matrix product and a solve, which JAX transposes). When args carry tangents, every Newton
iteration forms one forward-mode Jacobian over (y, the differentiated leaves of args) together,
so the Newton matrix and the IFT's right-hand side come from one compiled derivative, not two.
Where the solve did not converge
there is no root to differentiate: the tangent is NaN. The initial guess carries no derivative.

:func:`implicit_root` gives the same derivative to a root found by another method (a fold
located along a branch by regula falsi).
"""

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
from jax.flatten_util import ravel_pytree

from . import linalg
from .results import MESSAGES, Status


class Solution(eqx.Module):
    """The outcome of :func:`newton`.

    **Attributes:**
    - ``value``: (m,) the last iterate.
    - ``result``: int32 :class:`~wingrock_jax.results.Status` (``CONVERGED``, ``MAX_STEPS`` or
      ``SOLVE_NON_FINITE``).
    - ``iterations``: int32, the Newton iterations taken.
    - ``residual``: max|F| at ``value``.
    - ``jacobian``: (m, m) ∂F/∂y at the last iterate where it was formed (the one before
      ``value``, whose update was at most ``tol``), held constant under differentiation.
    """

    value: jax.Array
    result: jax.Array
    iterations: jax.Array
    residual: jax.Array
    jacobian: jax.Array


def value_and_jacfwd(fn, x):
    """``(fn(x), jacfwd(fn)(x))`` from one trace of ``fn`` (calling ``fn`` apart for the value
    traces and compiles a second copy of it)."""

    def with_value(v):
        y = fn(v)
        return y, y

    jac, value = jax.jacfwd(with_value, has_aux=True)(x)
    return value, jac


def _iterate(linearise, y0, tol, max_steps):
    """Newton from y0 with ``linearise(y) -> (F (m,), [∂F/∂y | extra columns] (m, m + k))``.

    Stops when max|Δy| ≤ ``tol``, after ``max_steps`` iterations, or at a non-finite iterate.
    Returns ``(y, result, iterations, jacobian (m, m + k))``."""
    m = y0.shape[0]
    zero = 0.0 * y0[0]  # batched like the inputs: the loop's batching is then fixed at once
    _, jac0 = jax.eval_shape(linearise, y0)

    def cond(state):
        y, step, k, _ = state
        return (step > tol) & (k < max_steps) & jnp.all(jnp.isfinite(y))

    def body(state):
        y, _, k, _ = state
        f, jac = linearise(y)
        dy = linalg.solve(jac[:, :m], f)
        return y - dy, jnp.max(jnp.abs(dy)), k + 1, jac

    init = (y0, zero + jnp.inf, jnp.zeros((), jnp.int32), jnp.zeros(jac0.shape) + zero)
    y, step, k, jac = jax.lax.while_loop(cond, body, init)
    finite = jnp.all(jnp.isfinite(y)) & jnp.isfinite(step)
    result = jnp.where(step <= tol, Status.CONVERGED, jnp.where(finite, Status.MAX_STEPS, Status.SOLVE_NON_FINITE))
    return y, result.astype(jnp.int32), k, jac


def _is_none(x):
    return x is None


def _differentiated(fn, args, t_args, m):
    """(F as a function of v = [y; differentiated leaves of args], those leaves flat, their
    tangents flat). ``t_args``: args' tangents, None where not differentiated."""
    mask = jax.tree.map(lambda t: t is not None, t_args, is_leaf=_is_none)
    diff, rest = eqx.partition(args, mask)
    flat, unravel = ravel_pytree(diff)
    t_flat, _ = ravel_pytree(t_args)

    def full(v):
        return fn(v[:m], eqx.combine(unravel(v[m:]), rest))

    return full, flat, t_flat


def _tangent(result, jac, m, t_flat):
    # A factor, not a `where`: transposed for reverse mode, a `where` would give a zero
    # gradient where the solve failed. The solve does not depend on the tangent (only the
    # product is transposed: linalg.solve has no transpose rule).
    failed = jnp.where(result == Status.CONVERGED, 1.0, jnp.nan)
    return failed * -(linalg.solve(jac[:, :m], jac[:, m:]) @ t_flat)


@eqx.filter_custom_jvp
def _newton(y0, args, *, fn, tol, max_steps):
    y, result, k, jac = _iterate(lambda y: value_and_jacfwd(lambda v: fn(v, args), y), y0, tol, max_steps)
    return y, result, k, jnp.max(jnp.abs(fn(y, args))), jac


@_newton.def_jvp
def _newton_jvp(primals, tangents, *, fn, tol, max_steps):
    y0, args = primals
    m = y0.shape[0]
    full, flat, t_flat = _differentiated(fn, args, tangents[1], m)
    y, result, k, jac = _iterate(lambda y: value_and_jacfwd(full, jnp.concatenate([y, flat])), y0, tol, max_steps)
    out = (y, result, k, jnp.max(jnp.abs(fn(y, args))), jac[:, :m])
    return out, (_tangent(result, jac, m, t_flat), None, None, None, None)


def newton(fn: Callable, y0, args, *, tol: float = 1e-12, max_steps: int = 30, throw: bool = False) -> Solution:
    """Solve ``fn(y, args) = 0`` by Newton from ``y0``; differentiable in ``args`` (IFT).

    Traceable under ``jit``, ``vmap`` and ``shard_map``; the root's derivative comes from the
    implicit function theorem at the root, dy* = −(∂F/∂y)⁻¹ (∂F/∂args)·d args, never through
    the iterations.

    **Arguments:**
    - ``fn``: ``fn(y (m,), args) -> (m,)``, smooth in y and args; it must not close over traced
      values it should be differentiated by (pass them in ``args``).
    - ``y0``: (m,) the guess (no derivative flows into it).
    - ``args``: any pytree (arrays are differentiated, other leaves are static).
    - ``tol``: Newton stops when the max-norm of its update is at most ``tol``.
    - ``max_steps``: the most Newton iterations.
    - ``throw``: raise with the result's message instead of returning a failed result.

    **Returns:** a :class:`Solution`.

    **Raises:** with ``throw=True``, ``EquinoxRuntimeError`` (also under ``jit``) with the
    result's message where Newton did not converge.
    """
    y0 = jax.lax.stop_gradient(jnp.asarray(y0, dtype=jnp.float64))
    value, result, k, residual, jac = _newton(y0, args, fn=fn, tol=float(tol), max_steps=int(max_steps))
    if throw:
        value = eqx.branched_error_if(value, result != Status.CONVERGED, result, MESSAGES)
    return Solution(value, result, k, residual, jac)


@eqx.filter_custom_jvp
def _implicit_root(y, args, *, fn):
    return y


@_implicit_root.def_jvp
def _implicit_root_jvp(primals, tangents, *, fn):
    y, args = primals
    m = y.shape[0]
    full, flat, t_flat = _differentiated(fn, args, tangents[1], m)
    _, jac = value_and_jacfwd(full, jnp.concatenate([y, flat]))
    return y, _tangent(Status.CONVERGED, jac, m, t_flat)


def implicit_root(fn: Callable, y, args):
    """A root found by any method, as a function of ``args`` by the implicit function theorem.

    The derivative is the one :func:`newton` gives its roots. The primal is ``y`` itself:
    nothing more is traced unless it is differentiated.

    **Arguments:**
    - ``fn``: ``fn(y (m,), args) -> (m,)``, the system y solves.
    - ``y``: (m,) a root of ``fn(y, args) = 0``.
    - ``args``: any pytree (arrays are differentiated, other leaves are static).

    **Returns:** ``y`` (m,), carrying dy/d(args) = −(∂F/∂y)⁻¹ ∂F/∂args.
    """
    return _implicit_root(jax.lax.stop_gradient(y), args, fn=fn)


__all__ = ["Solution", "implicit_root", "newton", "value_and_jacfwd"]
