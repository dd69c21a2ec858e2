"""Periodic orbits by multiple shooting: for cycles too unstable for one shot over the period.

Single shooting integrates x0 over a whole period, so a rounding error in x0 grows by the largest
Floquet multiplier: near 1e10 the residual x(1) − x0 cannot be computed to better than ~1e-6 and
Newton fails. Multiple shooting cuts the period into m segments at fractions
0 = b_0 < b_1 < ... < b_m = 1 of the rescaled time, each short enough that its flow grows by at
most ~1e3, and makes every segment start an unknown.

Unknowns ``z = (x_0, T, x_1, ..., x_{m-1}, λ)``, shape (m·n + 2,): the phase point x_0 and the
period T where single shooting has them (so ``z[:n]``, ``z[n]``, ``z[-1]`` mean the same in both),
then the other segment starts, then λ (as ``param / parameter_scale``). The residual (m·n + 1,) is

    G(z) = ( φ(x_0, Δ_0 T) − x_1, ..., φ(x_{m-1}, Δ_{m-1} T) − x_0,  x_0[phase_index] )

with Δ_i = b_{i+1} − b_i and φ the flow of f(·, params(λ)). Its Jacobian ∂G/∂z, from forward-mode
autodiff through the integrator like single shooting's, is almost block diagonal: segment i's
rows hold J_i = ∂φ(x_i)/∂x_i, −I, and the T and λ columns. The monodromy matrix is the product
J_{m-1} ⋯ J_0 (:meth:`MultipleShootingProblem.monodromy_from_jacobian`), so the same
:class:`~wingrock_jax.periodic.PeriodicMonitor`, continuation core and locators serve both.
The Newton step and the tangent solve the bordered system [∂G/∂z; row] by
:meth:`MultipleShootingProblem.bordered_solve`: by default (``newton_solve="dense"``) dense LU
with partial pivoting (``linalg.solve``, as for single shooting), or (``"block"``) the block
elimination :func:`block_bordered_solve`, which uses the almost block-diagonal structure and never
forms the monodromy product. Dense LU is the default: both give the same converged points,
residuals and multipliers to rounding, and one LAPACK LU of at most ~100 unknowns is faster than
the block solve's sequential scan of (2n, n) QRs (``benchmarks/experiments/ms_newton_solve.py``).

The segment fractions are an array (traced), so a new partition with the same m does not
recompile; m is static. :func:`partition` picks both from the growth of the flow along an
orbit.
"""

import dataclasses
import math
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import linalg
from ._params_access import set_param
from .integrators import DiffraxIntegrator, FixedStepRK
from .shooting import PeriodicOrbitProblem, floquet_order, refined

MAX_SEGMENT_GROWTH = 1e3  # largest ‖J_i‖ a segment may reach before the branch is re-partitioned
SEGMENT_COUNTS = (8, 16, 32, 64)  # m is one of these: few distinct programs to compile
NEWTON_SOLVES = ("dense", "block")  # MultipleShootingProblem.bordered_solve: dense LU, block elimination
PROBE_SEGMENTS = 256  # pieces over which the growth of the flow is measured (4 per segment at least)


class MultipleShootingProblem(eqx.Module):
    """Multiple-shooting formulation of periodic orbits of ``dx/dt = vector_field(x, params)``.

    Build it from a single-shooting problem with :func:`multiple_shooting_problem`. Its phase
    condition is the component one, x_0[phase_index] = 0.

    **Arguments:**
    - ``vector_field``: pure function ``f(x, params) -> dx/dt``, x of shape (n,).
    - ``n``: state dimension.
    - ``parameter``: name of the scalar leaf of ``params`` to continue in.
    - ``fractions``: (m,) positive segment lengths Δ_i in rescaled time, summing to 1 (m ≥ 2).
    - ``phase_index``: component k with the phase condition x_0,k = 0, in [0, n − 1].
    - ``integrator``: integrates each segment (a :class:`FixedStepRK` takes its ``n_steps``
      steps per segment).
    - ``parameter_scale``: λ in z is ``params.parameter / parameter_scale``.
    - ``newton_solve``: the bordered solve of the Newton step and tangent, ``"dense"`` (LU) or
      ``"block"`` (:func:`block_bordered_solve`).

    **Raises:** ``ValueError`` for a ``newton_solve``, ``phase_index`` or ``fractions`` out of
    its range.
    """

    vector_field: Callable = eqx.field(static=True)
    n: int = eqx.field(static=True)
    parameter: str = eqx.field(static=True)
    fractions: jax.Array
    phase_index: int = eqx.field(static=True, default=0)
    integrator: FixedStepRK | DiffraxIntegrator = eqx.field(static=True, default=FixedStepRK(16))
    parameter_scale: float = eqx.field(static=True, default=1.0)
    newton_solve: str = eqx.field(static=True, default="dense")

    def __check_init__(self):
        if self.newton_solve not in NEWTON_SOLVES:
            raise ValueError(f"newton_solve must be one of {', '.join(NEWTON_SOLVES)}, got {self.newton_solve!r}")
        if not 0 <= self.phase_index < self.n:
            raise ValueError(
                f"phase_index must be in [0, {self.n - 1}] for a {self.n}-state system, got {self.phase_index}"
            )
        if jnp.ndim(self.fractions) != 1 or jnp.shape(self.fractions)[0] < 2:
            raise ValueError(
                f"fractions must be a 1-D array of m >= 2 segment lengths, got shape {jnp.shape(self.fractions)}"
            )

    @property
    def segments(self) -> int:
        """m, the number of segments."""
        return int(jnp.shape(self.fractions)[0])

    def with_reference(self, z_ref):
        """The problem itself: its phase condition (the component one) has no reference orbit.

        The locators ask every problem for one, as single shooting's integral condition has.

        **Arguments:**
        - ``z_ref``: (m·n + 2,) an orbit, unused.

        **Returns:** this problem.
        """
        return self

    def params_at(self, params, lam):
        """``params`` with the continuation parameter set to λ.

        **Arguments:**
        - ``params``: the field's parameters (a pytree).
        - ``lam``: λ in z units (the leaf is set to ``lam * parameter_scale``).

        **Returns:** a pytree like ``params``.
        """
        return set_param(params, self.parameter, lam * self.parameter_scale)

    def split(self, z):
        """The phase point, period and parameter of z, as single shooting has them.

        **Arguments:**
        - ``z``: (m·n + 2,) the unknowns (x_0, T, x_1, ..., x_{m-1}, λ), λ in z units.

        **Returns:** ``(x_0 (n,), T, λ)``.
        """
        return z[: self.n], z[self.n], z[-1]

    def starts(self, z):
        """The segment starts x_0, x_1, ..., x_{m-1}.

        **Arguments:**
        - ``z``: (m·n + 2,) the unknowns (x_0, T, x_1, ..., x_{m-1}, λ), λ in z units.

        **Returns:** the starts, shape (m, n).
        """
        return jnp.concatenate([z[: self.n], z[self.n + 1 : -1]]).reshape(self.segments, self.n)

    def pack(self, starts, period, lam):
        """The unknowns z from their parts (the inverse of :meth:`starts` and :meth:`split`).

        **Arguments:**
        - ``starts``: (m, n) the segment starts.
        - ``period``: T, in the field's time unit.
        - ``lam``: λ in z units.

        **Returns:** z, shape (m·n + 2,).
        """
        return jnp.concatenate([starts[0], jnp.stack([period]), starts[1:].ravel(), jnp.stack([lam])])

    def segment_ends(self, z, params):
        """The end of every segment, φ(x_i, Δ_i T), from one vmapped integrator.

        **Arguments:**
        - ``z``: (m·n + 2,) the unknowns (x_0, T, x_1, ..., x_{m-1}, λ), λ in z units.
        - ``params``: the field's parameters (a pytree); the continuation parameter is taken from ``z``.

        **Returns:** the segment ends, shape (m, n).
        """
        _, period, lam = self.split(z)
        p = self.params_at(params, lam)
        return jax.vmap(lambda x, d: self.integrator.flow(self.vector_field, x, period * d, p))(
            self.starts(z), self.fractions
        )

    def integration_error(self, z, params):
        """An estimate of the max-norm error of the segment ends φ(x_i, Δ_i T).

        Their difference from the same flows at twice the resolution
        (:func:`~wingrock_jax.shooting.refined`), as single shooting's over the whole period.

        **Arguments:**
        - ``z``: (m·n + 2,) the unknowns (x_0, T, x_1, ..., x_{m-1}, λ), λ in z units.
        - ``params``: the field's parameters (a pytree); the continuation parameter is taken from ``z``.

        **Returns:** the estimate, a scalar in state units.
        """
        fine = dataclasses.replace(self, integrator=refined(self.integrator))
        return jnp.max(jnp.abs(fine.segment_ends(z, params) - self.segment_ends(z, params)))

    def trajectory_and_error(self, z, params, n_samples: int):
        """:meth:`trajectory` and :meth:`integration_error` together.

        The monitor's pair, as single shooting's
        :meth:`~wingrock_jax.shooting.PeriodicOrbitProblem.trajectory_and_error`.

        **Arguments:**
        - ``z``: (m·n + 2,) the unknowns (x_0, T, x_1, ..., x_{m-1}, λ), λ in z units.
        - ``params``: the field's parameters (a pytree); the continuation parameter is taken from ``z``.
        - ``n_samples``: the number of equally spaced times over one period.

        **Returns:** ``(samples (n_samples, n), error)``, the error a scalar in state units.
        """
        return self.trajectory(z, params, n_samples), self.integration_error(z, params)

    def residual(self, z, params):
        """The residual G(z): the matching errors of the segments and the phase condition.

        **Arguments:**
        - ``z``: (m·n + 2,) the unknowns (x_0, T, x_1, ..., x_{m-1}, λ), λ in z units.
        - ``params``: the field's parameters (a pytree); the continuation parameter is taken from ``z``.

        **Returns:** G(z), shape (m·n + 1,).
        """
        xs = self.starts(z)
        gaps = self.segment_ends(z, params) - jnp.roll(xs, -1, axis=0)
        return jnp.concatenate([gaps.ravel(), xs[0, self.phase_index, None]])

    def bordered_solve(self, jac, row, rhs):
        """The solution x of [∂G/∂z; row] x = rhs: the Newton step's and the tangent's system.

        By :func:`block_bordered_solve` when ``newton_solve`` is ``"block"``, else by dense LU
        with partial pivoting (:func:`wingrock_jax.linalg.solve`).

        **Arguments:**
        - ``jac``: ∂G/∂z, shape (m·n + 1, m·n + 2).
        - ``row``: (m·n + 2,) the bordering row.
        - ``rhs``: (m·n + 2,) the right-hand side.

        **Returns:** x, shape (m·n + 2,).
        """
        if self.newton_solve == "block":
            return block_bordered_solve(self, jac, row, rhs)
        return linalg.solve(jnp.concatenate([jac, row[None, :]], axis=0), rhs)

    def segment_jacobians(self, jac):
        """The segments' flow Jacobians J_i = ∂φ(x_i)/∂x_i, read off the residual's Jacobian.

        **Arguments:**
        - ``jac``: ∂G/∂z, shape (m·n + 1, m·n + 2).

        **Returns:** the J_i, shape (m, n, n).
        """
        n = self.n
        cols = [0] + [n + 1 + (i - 1) * n for i in range(1, self.segments)]
        return jnp.stack([jac[i * n : (i + 1) * n, c : c + n] for i, c in enumerate(cols)])

    def monodromy_from_jacobian(self, jac):
        """The monodromy matrix J_{m-1} ⋯ J_0 from the residual's Jacobian.

        **Arguments:**
        - ``jac``: ∂G/∂z, shape (m·n + 1, m·n + 2).

        **Returns:** the monodromy matrix, shape (n, n).
        """
        blocks = self.segment_jacobians(jac)
        return jax.lax.fori_loop(1, self.segments, lambda i, m: blocks[i] @ m, blocks[0])

    def multipliers_from_jacobian(self, jac):
        """The Floquet multipliers from the segment Jacobians, without forming their product.

        The lifted matrix L, J_i in its block (i + 1, i) and J_{m-1} in block (0, m − 1), has the
        eigenvalues σ with σ^m = μ for each multiplier μ of J_{m-1} ⋯ J_0; each μ has exactly one
        root in a sector of angle 2π/m (turned by a little, so that a real negative μ has one
        there, not two), and μ = σ^m. The product's eigenvalues carry an error of rounding times
        ‖M‖: at a multiplier of 1e8, the trivial one would be off 1 by 1e-8 and more; the lifted
        matrix's, rounding times max ‖J_i‖.

        **Arguments:**
        - ``jac``: ∂G/∂z, shape (m·n + 1, m·n + 2).

        **Returns:** the multipliers, shape (n,), complex, the trivial one first (as
        :func:`~wingrock_jax.shooting.floquet_multipliers` orders them).
        """
        m, n = self.segments, self.n
        blocks = self.segment_jacobians(jac)
        lifted = jnp.zeros((m * n, m * n), dtype=blocks.dtype)
        for i in range(m):
            row = ((i + 1) % m) * n
            lifted = lifted.at[row : row + n, i * n : (i + 1) * n].set(blocks[i])
        sigma = linalg.eigvals(lifted)
        turn = jnp.exp(-1j * (1e-3 / m))  # the sector (−π/m, π/m] turned by 1e-3/m rad
        principal = sigma[jnp.argsort(jnp.abs(jnp.angle(sigma * turn)))[:n]]
        return floquet_order(principal**m)

    def period_doubling_test(self, jac):
        """The period-doubling test function det(M + I) up to a constant sign, without forming M.

        It is |det B₊|^(1/(m·n)) with its sign: B₊ is the block part ∂G/∂(x_0, ..., x_{m-1})
        with the closing block −I made +I, whose determinant is ±det(J_{m-1} ⋯ J_0 + I). The
        product's rounding, at multipliers of 1e12 and more, would decide the sign at random.

        **Arguments:**
        - ``jac``: ∂G/∂z, shape (m·n + 1, m·n + 2).

        **Returns:** the test value, a scalar; it changes sign where a multiplier crosses −1.
        """
        n, m = self.n, self.segments
        cols = jnp.concatenate([jnp.arange(n), n + 1 + jnp.arange((m - 1) * n)])
        blocks = jac[: m * n][:, cols]
        blocks = blocks.at[(m - 1) * n :, :n].add(2.0 * jnp.eye(n))
        sign, logdet = linalg.slogdet(blocks)
        return sign * jnp.exp(logdet / (m * n))

    def monodromy(self, z, params):
        """The monodromy matrix ∂x(1)/∂x_0 at z, by forward-mode autodiff through the segments.

        **Arguments:**
        - ``z``: (m·n + 2,) the unknowns (x_0, T, x_1, ..., x_{m-1}, λ), λ in z units.
        - ``params``: the field's parameters (a pytree); the continuation parameter is taken from ``z``.

        **Returns:** the monodromy matrix, shape (n, n).
        """
        return self.monodromy_from_jacobian(jax.jacfwd(self.residual)(z, params))

    def segment_growth(self, jac, scale=None):
        """max_i ‖J_i‖_F, the conditioning of the worst segment (re-partition above 1e3).

        **Arguments:**
        - ``jac``: ∂G/∂z, shape (m·n + 1, m·n + 2).
        - ``scale``: (n,) the states' units (None: 1): the norm of D⁻¹ J_i D, D = diag(scale).

        **Returns:** the largest Frobenius norm, a scalar.
        """
        return jnp.max(jnp.linalg.norm(in_units(self.segment_jacobians(jac), scale), axis=(-2, -1)))

    def trajectory(self, z, params, n_samples: int = 128):
        """The orbit at equally spaced times over one period.

        Each sample is integrated from the start of its segment, never across the whole period.

        **Arguments:**
        - ``z``: (m·n + 2,) the unknowns (x_0, T, x_1, ..., x_{m-1}, λ), λ in z units.
        - ``params``: the field's parameters (a pytree); the continuation parameter is taken from ``z``.
        - ``n_samples``: the number of samples.

        **Returns:** the states, shape (n_samples, n).
        """
        return orbit_states(self, z, params, jnp.arange(n_samples) / n_samples)


def _block_bordered_solve(problem, jac, row, rhs):
    n, m = problem.n, problem.segments
    size = m * n + 2
    cols = jnp.asarray([0] + [n + 1 + (i - 1) * n for i in range(1, m)])  # first column of x_i in z
    w_cols = jnp.asarray([n, size - 1])  # T and λ

    def block(r, i):  # the (n,) or (n, n) slice of r on x_i's columns
        return jax.lax.dynamic_slice_in_dim(r, cols[i], n, axis=-1)

    seg = jac[: m * n].reshape(m, n, size)
    nxt = (jnp.arange(m) + 1) % m
    blocks = jax.vmap(block)(seg, jnp.arange(m))  # J_i (m, n, n)
    closing = jax.vmap(block)(seg, nxt)  # the coefficient of x_{i+1}: −I (m, n, n)
    border = seg[:, :, w_cols]  # (m, n, 2)
    g = rhs[: m * n].reshape(m, n)
    row_x = jax.vmap(lambda i: block(row, i))(jnp.arange(m))  # (m, n)

    # The pending block row (n rows) in x_0, the current x_i, w = (dT, dλ) and its right-hand
    # side, and the last row (``row``) with x_1 ... x_{i-1} eliminated.
    def eliminate(carry, i):
        p0, c, pw, h, b0, bc, bw, bh = carry
        q, r = jnp.linalg.qr(jnp.concatenate([c, blocks[i]]), mode="complete")  # (2n, 2n), (2n, n)
        zero = jnp.zeros((n, n))
        rest = q.T @ jnp.concatenate(
            [
                jnp.concatenate([p0, zero, pw, h[:, None]], axis=1),
                jnp.concatenate([zero, closing[i], border[i], g[i][:, None]], axis=1),
            ]
        )
        top, bottom = rest[:n], rest[n:]  # top: r_i x_i + [b_i, a_i, u_i] (x_0, x_{i+1}, w) = h_i
        v = jax.scipy.linalg.solve_triangular(r[:n], bc, trans="T")
        b0, bw, bh = b0 - v @ top[:, :n], bw - v @ top[:, 2 * n : 2 * n + 2], bh - v @ top[:, -1]
        bc = row_x[(i + 1) % m] * (i + 1 < m) - v @ top[:, n : 2 * n]
        p0, c, pw, h = bottom[:, :n], bottom[:, n : 2 * n], bottom[:, 2 * n : 2 * n + 2], bottom[:, -1]
        return (p0, c, pw, h, b0, bc, bw, bh), (r[:n], top)

    init = (blocks[0], closing[0], border[0], g[0], row_x[0], row_x[1], row[w_cols], rhs[-1])
    (p0, c, pw, h, b0, bc, bw, bh), (rs, tops) = jax.lax.scan(eliminate, init, jnp.arange(1, m))
    # x_m is x_0: its coefficients join x_0's. Then n closing rows, the phase row, the last row.
    phase = jac[m * n]
    small = jnp.concatenate(
        [
            jnp.concatenate([p0 + c, pw], axis=1),
            jnp.concatenate([block(phase, 0), phase[w_cols]])[None, :],
            jnp.concatenate([b0 + bc, bw])[None, :],
        ]
    )
    y = jnp.linalg.solve(small, jnp.concatenate([h, rhs[m * n, None], bh[None]]))
    x0, w = y[:n], y[n:]

    def back(x_next, k):  # x_i from its top rows, i = m − 1, ..., 1
        top = tops[k]
        t = top[:, -1] - top[:, :n] @ x0 - top[:, n : 2 * n] @ x_next - top[:, 2 * n : 2 * n + 2] @ w
        x = jax.scipy.linalg.solve_triangular(rs[k], t)
        return x, x

    _, xs = jax.lax.scan(back, x0, jnp.arange(m - 1), reverse=True)
    return jnp.concatenate([x0, w[:1], xs.ravel(), w[1:]])


block_bordered_solve = linalg.one_by_one(_block_bordered_solve)
block_bordered_solve.__doc__ = """x (m·n + 2,) with [∂G/∂z; row] x = rhs, by block elimination on
the almost block-diagonal structure of ``problem`` (a :class:`MultipleShootingProblem`); ``jac``
(m·n + 1, m·n + 2), ``row`` and ``rhs`` (m·n + 2,). One by one under ``vmap``.

Segment by segment, x_1, ..., x_{m−1} are eliminated by a complete QR of the stacked (2n, n)
coefficients of x_i (the pending rows, then segment i's J_i), so the pending rows stay
orthonormal combinations of the originals: the product J_{m−1} ⋯ J_0 is never formed and nothing
grows with it. The last row of the system (the pseudo-arclength row, which touches every
segment) is carried along, x_i eliminated from it through the triangular factor. What remains is
the (n + 2) system in (x_0, T, λ): the closing rows, the phase row (it must touch only x_0, T
and λ, as the component phase condition does) and the last row, solved by dense LU; the x_i
follow by back substitution."""


def orbit_states(problem, z, params, s, integrator=None):
    """States of the orbit z at rescaled times ``s`` (k,) in [0, 1), (k, n); traceable.

    For multiple shooting each is integrated from the start of its segment, for single shooting
    from x0 (the whole orbit is one segment); by ``integrator`` (default the problem's)."""
    integrator = integrator or problem.integrator
    n = problem.n
    x0, period, lam = problem.split(z)
    p = problem.params_at(params, lam)
    if isinstance(problem, MultipleShootingProblem):
        bounds = jnp.concatenate([jnp.zeros(1), jnp.cumsum(problem.fractions)[:-1]])
        seg = jnp.clip(jnp.searchsorted(bounds, s, side="right") - 1, 0, problem.segments - 1)
        starts, offsets = problem.starts(z)[seg], s - bounds[seg]
    else:
        starts, offsets = jnp.broadcast_to(x0, (s.shape[0], n)), s
    return jax.vmap(lambda x, d: integrator.flow(problem.vector_field, x, period * d, p))(starts, offsets)


def in_units(jacobians, scale=None):
    """The flow's Jacobians (..., n, n) in the states' units ``scale`` (n,): D⁻¹ J D, D =
    diag(scale); None: unchanged. A growth measured so does not depend on the units the field
    is written in (a fast state in millivolts beside a slow gate between 0 and 1)."""
    if scale is None:
        return jacobians
    scale = jnp.asarray(scale, dtype=jnp.float64)
    return jacobians * scale[None, :] / scale[:, None]


def segment_growth(problem, jac, scale=None):
    """The conditioning of ``problem``'s shooting map at a point: ‖M‖_F for single shooting (one
    segment over the whole period), the worst segment's ‖J_i‖_F for multiple shooting (Frobenius
    norms: no SVD inside the monitor), in the states' units ``scale`` (:func:`in_units`)."""
    if isinstance(problem, MultipleShootingProblem):
        return problem.segment_growth(jac, scale)
    return jnp.linalg.norm(in_units(problem.monodromy_from_jacobian(jac), scale))


def multiple_shooting_problem(
    single: PeriodicOrbitProblem, fractions, steps_per_segment: int | None = None, newton_solve: str = "dense"
):
    """The multiple-shooting twin of a single-shooting problem: same field, parameter, phase
    index and integrator kind.

    A :class:`FixedStepRK` integrator keeps at least its step size on the longest segment:
    ``n_steps · max Δ_i`` steps per segment rounded up to a power of two, at least 8. The step
    count is static, so a new partition with the same m and a similar longest segment is the
    same program.

    **Arguments:**
    - ``single``: the :class:`~wingrock_jax.shooting.PeriodicOrbitProblem`.
    - ``fractions``: (m,) positive segment lengths in rescaled time, summing to 1 (m ≥ 2).
    - ``steps_per_segment``: a :class:`FixedStepRK`'s steps per segment, overriding the rule
      above; ``None`` for the rule.
    - ``newton_solve``: ``"dense"`` (LU) or ``"block"`` (:func:`block_bordered_solve`).

    **Returns:** a :class:`MultipleShootingProblem`.

    **Raises:** ``ValueError`` for ``newton_solve`` or ``fractions`` out of range.
    """
    fractions = np.asarray(fractions, dtype=float)
    integrator = single.integrator
    if isinstance(integrator, FixedStepRK):
        need = int(integrator.n_steps) * float(fractions.max()) - 1e-9
        steps = steps_per_segment or max(8, 1 << max(0, math.ceil(math.log2(max(need, 1.0)))))
        integrator = dataclasses.replace(integrator, n_steps=steps)
    return MultipleShootingProblem(
        single.vector_field,
        single.n,
        single.parameter,
        jnp.asarray(fractions),
        single.phase_index,
        integrator,
        single.parameter_scale,
        newton_solve,
    )


def to_single(problem, z):
    """(x0, T, λ) (n + 2,) of a point of either formulation."""
    x0, period, lam = problem.split(z)
    return jnp.concatenate([x0, jnp.stack([period, lam])])


def partition(
    problem: PeriodicOrbitProblem,
    source,
    z,
    params,
    *,
    max_growth: float = MAX_SEGMENT_GROWTH,
    probe_segments: int = PROBE_SEGMENTS,
    scale=None,
):
    """A multiple-shooting problem for the orbit z of ``source`` (``problem`` itself or a
    multiple-shooting twin of it), and z in its unknowns. Runs outside jit (NumPy).

    The flow along the orbit is probed over ``probe_segments`` equal pieces (each integrated
    from the nearest start of ``source``), each piece's Jacobian J_k. Segments are cut greedily:
    a segment grows piece by piece while ‖J_k ⋯ J_a‖₂ stays at most ``sqrt(max_growth)``
    (headroom for the branch to grow more unstable before it is partitioned again). The product,
    not the pieces' norms, is what a segment's Newton sees: on a non-normal flow (a fast state
    in millivolts beside a slow gate, say) every piece's norm is large while the flow over the
    period grows little. m is the smallest of :data:`SEGMENT_COUNTS` at least the greedy count;
    the longest segments are halved until there are m; the segment starts are the probe's own
    states there. ``scale`` (n,): the states' units the norms are taken in (:func:`in_units`).

    **Returns:** ``(MultipleShootingProblem, z (m·n + 2,))``; ``ValueError`` if even
    ``SEGMENT_COUNTS[-1]`` segments cannot meet the bound.
    """
    starts, jacobians = _probe(
        source, jnp.asarray(z), params, probe_segments, _probe_integrator(source, probe_segments)
    )
    cuts = segment_cuts(np.asarray(in_units(jacobians, scale)), math.sqrt(max_growth), SEGMENT_COUNTS)
    target = multiple_shooting_problem(problem, np.diff(cuts) / probe_segments)
    _, period, lam = source.split(jnp.asarray(z))
    return target, target.pack(starts[cuts[:-1]], period, lam)


def segment_cuts(jacobians: np.ndarray, bound: float, counts=SEGMENT_COUNTS) -> np.ndarray:
    """Cuts (m + 1,) on the grid of ``jacobians`` (K, n, n), the flow's Jacobians over K
    consecutive pieces of the period: 0, the segments' first pieces, K. Each segment is as long
    as the norm of its pieces' product stays at most ``bound`` (a single piece past it is a
    segment of its own); m is the smallest of ``counts`` at least their number, reached by
    halving the longest segments. ``ValueError`` where more than ``counts[-1]`` are needed."""
    pieces, n = jacobians.shape[0], jacobians.shape[1]
    cuts, product = [0], np.eye(n)
    for k in range(pieces):
        grown = jacobians[k] @ product
        if k > cuts[-1] and np.linalg.norm(grown, 2) > bound:
            cuts.append(k)
            grown = jacobians[k]
        product = grown
    cuts.append(pieces)
    m = next((c for c in counts if c >= len(cuts) - 1), None)
    if m is None:
        raise ValueError(
            f"the flow along the orbit needs {len(cuts) - 1} segments of growth <= {bound:.3g}: more than {counts[-1]}"
        )
    while len(cuts) - 1 < m:
        widths = np.diff(cuts)
        i = int(np.argmax(widths))
        if widths[i] < 2:
            break
        cuts.insert(i + 1, cuts[i] + widths[i] // 2)
    return np.asarray(cuts)


@eqx.filter_jit
def _probe(source, z, params, pieces: int, stepper):
    """States at ``pieces`` equally spaced times along the orbit (pieces, n) and the Jacobian of
    the flow over each piece (pieces, n, n), by classical RK4 (a third of Dopri8's stages to
    compile; the states are a guess that Newton corrects, the Jacobians an estimate)."""
    _, period, lam = source.split(z)
    p = source.params_at(params, lam)
    s = jnp.arange(pieces) / pieces
    starts = orbit_states(source, z, params, s, stepper)
    piece = FixedStepRK(8, RK4)

    def jac(x):
        return jax.jacfwd(lambda y: piece.flow(source.vector_field, y, period / pieces, p))(x)

    return starts, jax.vmap(jac)(starts)


RK4 = (((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)), (1 / 6, 1 / 3, 1 / 3, 1 / 6))  # classical RK4 (a, b)


def _probe_integrator(problem, pieces: int):
    """For the probe's states: RK4 with 8 steps per probe piece over the longest span integrated
    (the whole period for single shooting, the longest segment for multiple shooting)."""
    if not isinstance(problem.integrator, FixedStepRK):
        return problem.integrator
    longest = 1.0 if not isinstance(problem, MultipleShootingProblem) else float(jnp.max(problem.fractions))
    return FixedStepRK(max(8, math.ceil(8 * pieces * longest)), RK4)


__all__ = [
    "MAX_SEGMENT_GROWTH",
    "MultipleShootingProblem",
    "NEWTON_SOLVES",
    "block_bordered_solve",
    "in_units",
    "multiple_shooting_problem",
    "orbit_states",
    "partition",
    "segment_cuts",
    "segment_growth",
    "to_single",
]
