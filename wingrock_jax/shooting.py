"""Periodic orbits by single shooting on the rescaled period.

Unknowns ``z = (x0, T, λ)`` of shape (n + 2,): the phase point x0 (n states), the period T and
the continuation parameter λ (stored as ``param / parameter_scale``, e.g. α in degrees while the
vector field sees radians). The residual (shape (n + 1,)) is

    G(z) = ( x(1; x0, T, λ) − x0 ,  φ(x0) )

where x(s) solves dx/ds = T·f(x, params(λ)) on s ∈ [0, 1] and φ is the phase condition, one of
``PHASES``:

- ``"component"``: φ = x0[phase_index], the section x_k = 0.
  It is fixed in space: cycles that do not cross x_k = 0 (around a nonzero equilibrium) cannot be
  represented, and where a cycle becomes tangent to that plane the curve (x0, T, λ) folds although
  the cycles do not (spurious folds, branches that retrace themselves).
- ``"integral"``: φ = ∫₀¹ ⟨x(s) − x_r(s), f(x_r(s), λ_r)⟩ ds / ‖f(x_r, λ_r)‖, AUTO-07p's integral
  phase condition against a reference orbit z_r = (x_r(0), T_r, λ_r)
  (:meth:`PeriodicOrbitProblem.with_reference`): the phase that keeps x(s) closest to x_r(s) in
  L², wherever the cycle lies. A continuation moves the reference to every accepted orbit
  (:func:`wingrock_jax.periodic.periodic_branch`). The integral is the mean over the
  integrator's step points (spectrally accurate for a periodic integrand), from the same
  integration as x(1). The default for user problems. (A Poincaré section through x_r(0)
  orthogonal to the flow there is not invariant under scaling: near a Hopf point, where a step
  grows the cycle several times over, its phase point jumped by tens of degrees per step and
  the continuation stopped on its turning guard, measured on Sel'kov's cycles.)

The monodromy matrix ∂x(1)/∂x0 and every Jacobian come from forward-mode autodiff through the
integrator.
"""

import dataclasses
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp

from . import linalg
from ._params_access import set_param
from .integrators import DiffraxIntegrator, FixedStepRK

PHASES = ("component", "integral")


class PeriodicOrbitProblem(eqx.Module):
    """Shooting formulation of periodic orbits of ``dx/dt = vector_field(x, params)``.

    **Arguments:**
    - ``vector_field``: pure function ``f(x, params) -> dx/dt``, x of shape (n,).
    - ``n``: state dimension.
    - ``parameter``: name of the scalar leaf of ``params`` to continue in.
    - ``phase_index``: component k with the phase condition x_k(0) = 0.
    - ``integrator``: :class:`FixedStepRK` (default) or :class:`DiffraxIntegrator`.
    - ``parameter_scale``: λ in z is ``params.parameter / parameter_scale`` (π/180 shows α in deg).
    - ``phase``: the phase condition, ``"component"`` (x_k(0) = 0, k = ``phase_index``) or
      ``"integral"`` (against the orbit ``reference``; module docstring).
    - ``reference``: z_r (n + 2,) of the reference orbit of the integral phase condition (set it
      with :meth:`with_reference`; unused by ``"component"``).
    """

    vector_field: Callable = eqx.field(static=True)
    n: int = eqx.field(static=True)
    parameter: str = eqx.field(static=True)
    phase_index: int = eqx.field(static=True, default=0)
    integrator: FixedStepRK | DiffraxIntegrator = eqx.field(static=True, default=FixedStepRK())
    parameter_scale: float = eqx.field(static=True, default=1.0)
    phase: str = eqx.field(static=True, default="component")
    reference: jax.Array | None = None

    def __check_init__(self):
        if self.phase not in PHASES:
            raise ValueError(f"phase must be one of {', '.join(PHASES)}, got {self.phase!r}")
        if not 0 <= self.phase_index < self.n:
            raise ValueError(
                f"phase_index must be in [0, {self.n - 1}] for a {self.n}-state system, got {self.phase_index}"
            )

    def params_at(self, params, lam):
        """``params`` with the continuation parameter set to λ.

        **Arguments:**
        - ``params``: the field's parameters (a pytree).
        - ``lam``: λ in z units (the leaf is set to ``lam * parameter_scale``).

        **Returns:** a pytree like ``params``.
        """
        return set_param(params, self.parameter, lam * self.parameter_scale)

    def split(self, z):
        """The unknowns' parts.

        **Arguments:**
        - ``z``: (n + 2,) the unknowns (x0, T, λ), λ in z units (``param / parameter_scale``).

        **Returns:** ``(x0 (n,), T, λ)``.
        """
        return z[: self.n], z[self.n], z[self.n + 1]

    def flow(self, z, params):
        """The state after one period, x(1; x0, T, λ).

        **Arguments:**
        - ``z``: (n + 2,) the unknowns (x0, T, λ), λ in z units (``param / parameter_scale``).
        - ``params``: the field's parameters (a pytree); the continuation parameter is taken from ``z``.

        **Returns:** x(1), shape (n,).
        """
        x0, period, lam = self.split(z)
        return self.integrator.flow(self.vector_field, x0, period, self.params_at(params, lam))

    def with_reference(self, z_ref):
        """This problem with an orbit as the reference of its integral phase condition (traceable).

        **Arguments:**
        - ``z_ref``: (n + 2,) the reference orbit (x_r(0), T_r, λ_r).

        **Returns:** a :class:`PeriodicOrbitProblem`; the problem itself for ``"component"``,
        which has no reference.
        """
        if self.phase == "component":
            return self
        return dataclasses.replace(self, reference=jnp.asarray(z_ref, dtype=jnp.float64))

    def _flow_and_samples(self, z, params):
        x0, period, lam = self.split(z)
        return self.integrator.flow_and_samples(self.vector_field, x0, period, self.params_at(params, lam))

    def residual(self, z, params):
        """The shooting residual G(z) = (x(1) − x0, φ): the closing error and the phase condition.

        **Arguments:**
        - ``z``: (n + 2,) the unknowns (x0, T, λ), λ in z units (``param / parameter_scale``).
        - ``params``: the field's parameters (a pytree); the continuation parameter is taken from ``z``.

        **Returns:** G(z), shape (n + 1,).

        **Raises:** ``ValueError`` for the ``"integral"`` phase condition without a reference
        (set it with :meth:`with_reference`).
        """
        x0 = z[: self.n]
        if self.phase == "component":
            return jnp.concatenate([self.flow(z, params) - x0, x0[self.phase_index, None]])
        if self.reference is None:
            raise ValueError("the integral phase condition needs a reference orbit: use problem.with_reference(z_ref)")
        end, samples = self._flow_and_samples(z, params)
        # The reference orbit again (it is not differentiated: one primal integration per Jacobian).
        _, ref_samples = self._flow_and_samples(self.reference, params)
        ref_params = self.params_at(params, self.reference[self.n + 1])
        velocity = jax.vmap(lambda x: self.vector_field(x, ref_params))(ref_samples)
        scale = jnp.sqrt(jnp.mean(jnp.sum(velocity**2, axis=1)))
        phase = jnp.mean(jnp.sum((samples - ref_samples) * velocity, axis=1)) / scale
        return jnp.concatenate([end - x0, phase[None]])

    def trajectory_and_error(self, z, params, n_samples: int):
        """The orbit sampled over one period, and an estimate of the error of x(1; z).

        One integration at (at least) the :func:`refined` resolution, x̂: the estimate is its
        closing error max|x̂(1) − x0|. At a solution of G = 0, x(1) = x0 to Newton's tolerance,
        so that is the step-doubling difference x̂(1) − x(1), without integrating x(1) again (and
        it keeps counting whatever of the closing error Newton left).

        **Arguments:**
        - ``z``: (n + 2,) the unknowns (x0, T, λ), λ in z units (``param / parameter_scale``).
        - ``params``: the field's parameters (a pytree); the continuation parameter is taken from ``z``.
        - ``n_samples``: the number of equally spaced times over one period.

        **Returns:** ``(samples (n_samples, n), error)``, the error a scalar in state units.
        """
        x0, period, lam = self.split(z)
        samples, end = refined(self.integrator).trajectory_and_end(
            self.vector_field, x0, period, self.params_at(params, lam), n_samples
        )
        return samples, jnp.max(jnp.abs(end - x0))

    def monodromy_from_jacobian(self, jac):
        """The monodromy matrix ∂x(1)/∂x0 read off the residual's Jacobian.

        **Arguments:**
        - ``jac``: ∂G/∂z, shape (n + 1, n + 2).

        **Returns:** the monodromy matrix, shape (n, n).
        """
        return jac[: self.n, : self.n] + jnp.eye(self.n)

    def multipliers_from_jacobian(self, jac):
        """The Floquet multipliers (:func:`floquet_multipliers`) of the monodromy matrix read off
        the residual's Jacobian.

        **Arguments:**
        - ``jac``: ∂G/∂z, shape (n + 1, n + 2).

        **Returns:** the multipliers, shape (n,), complex, the trivial one first.
        """
        return floquet_multipliers(self.monodromy_from_jacobian(jac))

    def monodromy(self, z, params):
        """The monodromy matrix ∂x(1)/∂x0 at z, by forward-mode autodiff through the integrator.

        **Arguments:**
        - ``z``: (n + 2,) the unknowns (x0, T, λ), λ in z units (``param / parameter_scale``).
        - ``params``: the field's parameters (a pytree); the continuation parameter is taken from ``z``.

        **Returns:** the monodromy matrix, shape (n, n).
        """
        return self.monodromy_from_jacobian(jax.jacfwd(self.residual)(z, params))

    def trajectory(self, z, params, n_samples: int = 128):
        """The orbit at equally spaced times over one period.

        **Arguments:**
        - ``z``: (n + 2,) the unknowns (x0, T, λ), λ in z units (``param / parameter_scale``).
        - ``params``: the field's parameters (a pytree); the continuation parameter is taken from ``z``.
        - ``n_samples``: the number of samples.

        **Returns:** the states, shape (n_samples, n).
        """
        x0, period, lam = self.split(z)
        return self.integrator.trajectory(self.vector_field, x0, period, self.params_at(params, lam), n_samples)


def refined(integrator, times: int = 1):
    """The same integrator at twice the resolution (``times`` times over), for step-doubling
    error estimates: twice the steps of a :class:`FixedStepRK`; for a :class:`DiffraxIntegrator`
    tolerances 100 times tighter (adaptive controller) or half the first step
    (``ConstantStepSize``), and twice ``max_steps``."""
    for _ in range(times):
        integrator = _refined_once(integrator)
    return integrator


def _refined_once(integrator):
    if isinstance(integrator, FixedStepRK):
        return dataclasses.replace(integrator, n_steps=2 * integrator.n_steps)
    if integrator.controller is None:
        return dataclasses.replace(
            integrator, rtol=integrator.rtol / 100, atol=integrator.atol / 100, max_steps=2 * integrator.max_steps
        )
    return dataclasses.replace(integrator, dt0=integrator.dt0 / 2, max_steps=2 * integrator.max_steps)


def floquet_multipliers(monodromy):
    """Eigenvalues of the monodromy matrix, the trivial one (closest to 1) first.

    The others follow in decreasing modulus, so ``[1]`` is the one that decides stability.

    **Arguments:**
    - ``monodromy``: (n, n) the monodromy matrix.

    **Returns:** the Floquet multipliers, shape (n,), complex.
    """
    return floquet_order(linalg.eigvals(monodromy))


def floquet_order(mu):
    """The multipliers ``mu`` (n,) reordered: the trivial one (closest to 1) first, the others
    in decreasing modulus."""
    trivial = jnp.argmin(jnp.abs(mu - 1.0))
    rest = jnp.where(jnp.arange(mu.shape[0]) == trivial, jnp.inf, -jnp.abs(mu))
    order = jnp.concatenate([trivial[None], jnp.argsort(rest)[:-1]])
    return mu[order]


def torus_test(multipliers):
    """Π over pairs of nontrivial multipliers of (μ_i μ_j − 1), real part.

    Changes sign where a complex pair crosses the unit circle (Neimark–Sacker / torus); it also
    vanishes for a real pair with μ_i μ_j = 1 (a neutral saddle), which the locator filters out.
    """
    mu = multipliers[1:]
    k = mu.shape[0]
    i, j = jnp.triu_indices(k, 1)
    return jnp.real(jnp.prod(mu[i] * mu[j] - 1.0))


def period_doubling_test(monodromy):
    """det(M + I): changes sign where a real multiplier crosses −1."""
    return linalg.det(monodromy + jnp.eye(monodromy.shape[0]))


def peak_abs(samples):
    """Peak |x_i| over a sampled periodic orbit, refined by a parabola through the top sample.

    ``samples``: (n_samples, n) equally spaced over one period. Returns (n,).
    """
    mag = jnp.abs(samples)
    k = jnp.argmax(mag, axis=0)
    cols = jnp.arange(samples.shape[1])
    n_s = samples.shape[0]
    y0 = mag[k, cols]
    ym = mag[(k - 1) % n_s, cols]
    yp = mag[(k + 1) % n_s, cols]
    curv = yp - 2.0 * y0 + ym
    correction = jnp.where(curv < 0.0, -((yp - ym) ** 2) / (8.0 * curv), 0.0)
    return y0 + correction
