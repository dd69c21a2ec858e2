"""Flows of ``dx/ds = T·f(x, params)`` over the rescaled period s ∈ [0, 1].

Two interchangeable integrators, both differentiable in forward mode (the monodromy matrix and
all shooting Jacobians come from ``jax.jacfwd`` through them, never finite differences):

- :class:`FixedStepRK`: a fixed number of explicit Runge–Kutta steps with diffrax's Dopri8
  tableau, stages unrolled at trace time inside ``lax.fori_loop``. Hand-written because a fixed
  step count makes the shooting map smooth (Newton converges quadratically to 1e-12), and its
  Jacobian is several times cheaper than through ``diffeqsolve``. The default hot path.
- :class:`DiffraxIntegrator`: any diffrax solver and step-size controller through
  ``diffrax.diffeqsolve`` with ``adjoint=ForwardMode()``: the general path for stiff or strongly
  varying problems, and the independent check of the fixed-step path.
"""

import functools
from collections.abc import Callable

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np


def _tableau_arrays(tableau):
    """Stage coefficients (a, b) as nested Python float tuples, without stages of no weight.

    Accepts a ``diffrax.ButcherTableau`` or an (a, b) pair already in this form.
    """
    if isinstance(tableau, tuple):
        return tableau
    b = np.asarray(tableau.b_sol, dtype=float)
    a_rows = [np.zeros(0)] + [np.asarray(row, dtype=float) for row in tableau.a_lower]
    n_stages = len(b)
    # Drop trailing stages (FSAL / interpolation stages) that neither the solution nor any
    # later stage uses.
    while n_stages > 1 and b[n_stages - 1] == 0.0:
        n_stages -= 1
    a = tuple(tuple(float(v) for v in a_rows[i][:i]) for i in range(n_stages))
    return a, tuple(float(v) for v in b[:n_stages])


@functools.lru_cache(maxsize=64)
def traced_once(vector_field: Callable) -> Callable:
    """``vector_field`` under ``jax.jit``: inside a trace, its 12 stage evaluations per step (and
    every transformed copy: jvp, vmap) reuse one traced jaxpr instead of tracing the model
    again each time. The same
    object for the same field (cached), so that programs built from it stay one program."""
    return jax.jit(vector_field)


LOOPS = ("unrolled", "stages")


class FixedStepRK(eqx.Module):
    """``n_steps`` explicit RK steps of equal size over s ∈ [0, 1] (Dopri8 tableau by default).

    **Arguments:**
    - ``n_steps``: number of steps per period; choose it with :func:`choose_n_steps`.
    - ``tableau``: any explicit ``diffrax.ButcherTableau``.
    - ``loop``: how a step's stages are looped, one of ``LOOPS``: ``"unrolled"`` writes every
      stage out at trace time (the fastest run); ``"stages"`` loops over the stages with rows of
      the coefficient matrix, one field evaluation in the program (about a third of the XLA
      compile time and executable, at a slower run per step:
      ``benchmarks/results/integrator_loop.md``). The same result to rounding.
    """

    n_steps: int = eqx.field(static=True, default=32)
    # Stored as nested tuples of floats (hashable, so the integrator can be a jit-static field).
    tableau: tuple = eqx.field(static=True, default=diffrax.Dopri8.tableau, converter=lambda t: _tableau_arrays(t))
    loop: str = eqx.field(static=True, default="unrolled")

    def __check_init__(self):
        if int(self.n_steps) < 1:
            raise ValueError(f"n_steps must be >= 1, got {self.n_steps}")
        if self.loop not in LOOPS:
            raise ValueError(f"loop must be one of {', '.join(LOOPS)}, got {self.loop!r}")

    def _stage_loop_step(self, rate, x, h):
        a, b = self.tableau
        s = len(b)
        coeffs = np.zeros((s, s))
        for i, row in enumerate(a):
            coeffs[i, : len(row)] = row
        coeffs, weights = jnp.asarray(coeffs), jnp.asarray(b)

        def stage(i, k):
            return k.at[i].set(rate(x + h * (coeffs[i] @ k)))

        k = jax.lax.fori_loop(0, s, stage, jnp.zeros((s, x.shape[0]), x.dtype))
        return x + h * (weights @ k)

    def _step(self, rate, x, h):
        if self.loop == "stages":
            return self._stage_loop_step(rate, x, h)
        a, b = self.tableau
        stages = []
        for row in a:
            xi = x
            for coeff, k in zip(row, stages):
                if coeff != 0.0:
                    xi = xi + (h * coeff) * k
            stages.append(rate(xi))
        increment = sum(coeff * k for coeff, k in zip(b, stages) if coeff != 0.0)
        return x + h * increment

    def flow(self, vector_field: Callable, x0, period, params):
        """The state after one period: x(1) for ``dx/ds = period·f(x, params)``, ``x(0) = x0``.

        **Arguments:**
        - ``vector_field``: ``f(x, params) -> dx/dt``, x of shape (n,).
        - ``x0``: (n,) the state at s = 0.
        - ``period``: T, in the field's time unit (the flow is over one period, s ∈ [0, 1]).
        - ``params``: the field's parameters (a pytree).

        **Returns:** x(1), shape (n,).
        """
        h = 1.0 / self.n_steps
        field = traced_once(vector_field)

        def rate(x):
            return period * field(x, params)

        return jax.lax.fori_loop(0, self.n_steps, lambda _, x: self._step(rate, x, h), x0)

    def flow_and_samples(self, vector_field: Callable, x0, period, params):
        """The state after one period and the states at the start of every step.

        One integration for the closing condition and an integral phase condition together.

        **Arguments:**
        - ``vector_field``: ``f(x, params) -> dx/dt``, x of shape (n,).
        - ``x0``: (n,) the state at s = 0.
        - ``period``: T, in the field's time unit (the flow is over one period, s ∈ [0, 1]).
        - ``params``: the field's parameters (a pytree).

        **Returns:** ``(x(1) (n,), states at s = i/n_steps (n_steps, n))``.
        """
        h = 1.0 / self.n_steps
        field = traced_once(vector_field)

        def rate(x):
            return period * field(x, params)

        def step(x, _):
            return self._step(rate, x, h), x

        return jax.lax.scan(step, x0, None, length=self.n_steps)

    def trajectory(self, vector_field: Callable, x0, period, params, n_samples: int):
        """States at ``n_samples`` equally spaced s ∈ [0, 1) (extra steps where needed).

        **Arguments:**
        - ``vector_field``: ``f(x, params) -> dx/dt``, x of shape (n,).
        - ``x0``: (n,) the state at s = 0.
        - ``period``: T, in the field's time unit (the flow is over one period, s ∈ [0, 1]).
        - ``params``: the field's parameters (a pytree).
        - ``n_samples``: the number of equally spaced samples over s ∈ [0, 1).

        **Returns:** the states, shape (n_samples, n).
        """
        return self.trajectory_and_end(vector_field, x0, period, params, n_samples)[0]

    def trajectory_and_end(self, vector_field: Callable, x0, period, params, n_samples: int):
        """:meth:`trajectory` and the state at s = 1, from the same integration.

        It takes at least ``n_steps`` steps: ``n_samples`` times the steps per sample, rounded up.

        **Arguments:**
        - ``vector_field``: ``f(x, params) -> dx/dt``, x of shape (n,).
        - ``x0``: (n,) the state at s = 0.
        - ``period``: T, in the field's time unit (the flow is over one period, s ∈ [0, 1]).
        - ``params``: the field's parameters (a pytree).
        - ``n_samples``: the number of equally spaced samples over s ∈ [0, 1).

        **Returns:** ``(states (n_samples, n), x(1) (n,))``.
        """
        sub = max(1, -(-self.n_steps // n_samples))  # RK steps between samples, rounded up
        h = 1.0 / (n_samples * sub)
        field = traced_once(vector_field)

        def rate(x):
            return period * field(x, params)

        def sample(x, _):
            x_next = jax.lax.fori_loop(0, sub, lambda _, y: self._step(rate, y, h), x)
            return x_next, x

        end, xs = jax.lax.scan(sample, x0, None, length=n_samples)
        return xs, end


class DiffraxIntegrator(eqx.Module):
    """Integration through ``diffrax.diffeqsolve`` with any solver and controller.

    Forward-mode autodiff through it needs ``adjoint=diffrax.ForwardMode()`` (the default
    ``RecursiveCheckpointAdjoint`` is reverse-only). With an adaptive controller the shooting map
    is only piecewise smooth, so do not ask Newton for much more than the tolerances.

    **Arguments:**
    - ``solver``: any diffrax solver (default ``diffrax.Dopri8()``).
    - ``rtol``, ``atol``: the tolerances of the default ``PIDController``.
    - ``max_steps``: the most solver steps; a solve that needs more gives NaN states, which a
      continuation records as its stop reason.
    - ``dt0``: the first step in s ∈ [0, 1].
    - ``controller``: any other step-size controller (``diffrax.ConstantStepSize()`` with
      ``dt0 = 1 / n_steps`` is the same map as :class:`FixedStepRK`); ``None`` for the PID one.

    A failed solve (``max_steps`` reached, a non-finite step) gives NaN states rather than an
    error, so a jitted continuation ends with a recorded reason.
    """

    solver: diffrax.AbstractSolver = eqx.field(static=True, default=diffrax.Dopri8())
    rtol: float = eqx.field(static=True, default=1e-11)
    atol: float = eqx.field(static=True, default=1e-12)
    max_steps: int = eqx.field(static=True, default=4096)
    dt0: float = eqx.field(static=True, default=1.0 / 64)
    controller: diffrax.AbstractStepSizeController | None = eqx.field(static=True, default=None)

    def _solve(self, vector_field, x0, period, params, saveat):
        term = diffrax.ODETerm(lambda s, x, args: args[0] * vector_field(x, args[1]))
        return diffrax.diffeqsolve(
            term,
            self.solver,
            0.0,
            1.0,
            self.dt0,
            x0,
            args=(period, params),
            saveat=saveat,
            stepsize_controller=self.controller or diffrax.PIDController(rtol=self.rtol, atol=self.atol),
            adjoint=diffrax.ForwardMode(),
            max_steps=self.max_steps,
            throw=False,
        )

    def _states(self, vector_field, x0, period, params, saveat):
        """The saved states, NaN where the solve failed (max_steps reached, a non-finite step,
        a failed implicit solve): inside the jitted continuation a NaN residual ends the branch
        with a recorded reason and keeps its points, where diffrax's default would raise."""
        sol = self._solve(vector_field, x0, period, params, saveat)
        return jnp.where(sol.result == diffrax.RESULTS.successful, sol.ys, jnp.nan)

    def flow(self, vector_field: Callable, x0, period, params):
        """The state after one period: x(1) for ``dx/ds = period·f(x, params)``, ``x(0) = x0``.

        **Arguments:**
        - ``vector_field``: ``f(x, params) -> dx/dt``, x of shape (n,).
        - ``x0``: (n,) the state at s = 0.
        - ``period``: T, in the field's time unit (the flow is over one period, s ∈ [0, 1]).
        - ``params``: the field's parameters (a pytree).

        **Returns:** x(1), shape (n,); NaN where the solve failed.
        """
        return self._states(vector_field, x0, period, params, diffrax.SaveAt(t1=True))[-1]

    def flow_and_samples(self, vector_field: Callable, x0, period, params):
        """The state after one period and the states at s = i/m, m = max(8, round(1/dt0)), from one solve.

        **Arguments:**
        - ``vector_field``: ``f(x, params) -> dx/dt``, x of shape (n,).
        - ``x0``: (n,) the state at s = 0.
        - ``period``: T, in the field's time unit (the flow is over one period, s ∈ [0, 1]).
        - ``params``: the field's parameters (a pytree).

        **Returns:** ``(x(1) (n,), states (m, n))``; NaN where the solve failed.
        """
        m = max(8, round(1.0 / self.dt0))
        ys = self._states(vector_field, x0, period, params, diffrax.SaveAt(ts=jnp.arange(m) / m, t1=True))
        return ys[-1], ys[:-1]

    def trajectory(self, vector_field: Callable, x0, period, params, n_samples: int):
        """States at ``n_samples`` equally spaced s ∈ [0, 1).

        **Arguments:**
        - ``vector_field``: ``f(x, params) -> dx/dt``, x of shape (n,).
        - ``x0``: (n,) the state at s = 0.
        - ``period``: T, in the field's time unit (the flow is over one period, s ∈ [0, 1]).
        - ``params``: the field's parameters (a pytree).
        - ``n_samples``: the number of equally spaced samples over s ∈ [0, 1).

        **Returns:** the states, shape (n_samples, n); NaN where the solve failed.
        """
        ts = jnp.arange(n_samples) / n_samples
        return self._states(vector_field, x0, period, params, diffrax.SaveAt(ts=ts))

    def trajectory_and_end(self, vector_field: Callable, x0, period, params, n_samples: int):
        """:meth:`trajectory` and the state at s = 1, from one solve.

        **Arguments:**
        - ``vector_field``: ``f(x, params) -> dx/dt``, x of shape (n,).
        - ``x0``: (n,) the state at s = 0.
        - ``period``: T, in the field's time unit (the flow is over one period, s ∈ [0, 1]).
        - ``params``: the field's parameters (a pytree).
        - ``n_samples``: the number of equally spaced samples over s ∈ [0, 1).

        **Returns:** ``(states (n_samples, n), x(1) (n,))``; NaN where the solve failed.
        """
        ts = jnp.arange(n_samples) / n_samples
        ys = self._states(vector_field, x0, period, params, diffrax.SaveAt(ts=ts, t1=True))
        return ys[:-1], ys[-1]


def choose_n_steps(
    vector_field: Callable,
    x0,
    period,
    params,
    tol: float = 1e-11,
    ladder: tuple[int, ...] = (8, 12, 16, 24, 32, 48, 64, 96, 128, 192, 256),
    tableau: diffrax.ButcherTableau = diffrax.Dopri8.tableau,
) -> int:
    """The smallest step count in ``ladder`` whose end state differs from twice the steps by < tol.

    An accuracy check outside jit, once per branch: the error estimate of x(1) with n steps is
    its max-norm difference from x(1) with 2n steps.

    **Arguments:**
    - ``vector_field``: ``f(x, params) -> dx/dt``, x of shape (n,).
    - ``x0``: (n,) a state on the orbit.
    - ``period``: T, in the field's time unit.
    - ``params``: the field's parameters (a pytree).
    - ``tol``: absolute bound on the max-norm error of x(1).
    - ``ladder``: the step counts tried, increasing.
    - ``tableau``: the explicit ``diffrax.ButcherTableau`` (Dopri8 by default).

    **Returns:** the step count (an ``int`` of ``ladder``).

    **Raises:** ``ValueError`` where no step count of ``ladder`` meets ``tol``.
    """
    x0 = jnp.asarray(x0, dtype=jnp.float64)
    for n in ladder:
        coarse = FixedStepRK(n, tableau).flow(vector_field, x0, period, params)
        fine = FixedStepRK(2 * n, tableau).flow(vector_field, x0, period, params)
        if float(jnp.max(jnp.abs(coarse - fine))) < tol:
            return n
    raise ValueError(f"no step count up to {ladder[-1]} reaches tol={tol:g}; use DiffraxIntegrator for this problem")
