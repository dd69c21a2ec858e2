"""Hopf points of equilibria: location, frequency, first Lyapunov coefficient, starting cycle.

The Hopf point is located as the root of the smooth extended system (unknowns x, λ, ω, q_r, q_i)

    f(x, λ) = 0,   A q_r + ω q_i = 0,   A q_i − ω q_r = 0,   c·q_r = 1,   c·q_i = 0,

(A = ∂f/∂x, q = q_r + i q_i the critical eigenvector for iω) solved by the package's Newton
(:func:`wingrock_jax.roots.newton`), so the located point is differentiable in every parameter
by the implicit function theorem, also under ``vmap`` and ``shard_map``. The first Lyapunov
coefficient uses Kuznetsov's formula (Elements of Applied Bifurcation Theory, Eq. 3.20) with the
second and third derivatives B, C of f from nested forward-mode autodiff.
"""

import itertools
import math
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._params_access import set_param
from .equilibria import equilibria_along, jacobian, jacobian_jit
from .parameter_derivatives import growth_rate_gradient
from .program_store import exportable
from .results import MESSAGES, Status
from .roots import newton


@exportable  # stored (exported) programs return it
class HopfPoint(eqx.Module):
    """A located Hopf point, from :func:`locate_hopf` or :func:`find_hopf`.

    Its period is ``2π / frequency``; ``criticality`` is ``"supercritical"`` where l1 < 0 (stable
    cycles are born), else ``"subcritical"``.

    **Attributes:**
    - ``x``: (n,) the equilibrium.
    - ``lam``: the parameter value, in the units of ``params``.
    - ``frequency``: ω [rad per time unit of the field].
    - ``q``: (n,) complex critical eigenvector (A q = iω q), ⟨q, q⟩ = 1.
    - ``p``: (n,) complex adjoint eigenvector (Aᵀ p = −iω p), ⟨p, q⟩ = 1.
    - ``lyapunov_coefficient``: the first Lyapunov coefficient l1 (< 0 supercritical).
    - ``crossing_speed``: d Re μ/dλ of the critical eigenvalue μ.
    - ``result``: int32 :class:`~wingrock_jax.results.Status` code of the Newton solve.
    """

    x: jax.Array
    lam: jax.Array
    frequency: jax.Array
    q: jax.Array
    p: jax.Array
    lyapunov_coefficient: jax.Array
    crossing_speed: jax.Array
    result: jax.Array

    @property
    def converged(self):
        """Whether Newton converged (``result`` is ``Status.CONVERGED``)."""
        return self.result == Status.CONVERGED

    @property
    def period(self):
        """2π / ``frequency``, in the field's time unit."""
        return 2.0 * jnp.pi / self.frequency

    @property
    def criticality(self) -> str:
        """``"supercritical"`` where l1 < 0, else ``"subcritical"``."""
        return "supercritical" if float(self.lyapunov_coefficient) < 0 else "subcritical"


def hopf_system(y, args):
    vector_field, n, parameter, params, c = args
    x, lam, frequency = y[:n], y[n], y[n + 1]
    qr, qi = y[n + 2 : 2 * n + 2], y[2 * n + 2 :]
    p = set_param(params, parameter, lam)
    a = jax.jacfwd(vector_field)(x, p)
    return jnp.concatenate(
        [vector_field(x, p), a @ qr + frequency * qi, a @ qi - frequency * qr, jnp.stack([c @ qr - 1.0, c @ qi])]
    )


def _complex_form(form, *vectors):
    """A real symmetric multilinear form evaluated at complex vectors, by expanding in Re/Im.

    The 2^k choices of real or imaginary part go through one vmapped call of ``form``: one
    traced copy of its nested derivatives instead of 2^k (a quarter of the Hopf programs' size).
    """
    picks = np.array(list(itertools.product((0, 1), repeat=len(vectors))))  # (2^k, k)
    parts = [jnp.where(picks[:, i, None] == 1, jnp.imag(v), jnp.real(v)) for i, v in enumerate(vectors)]
    weights = 1j ** picks.sum(axis=1)  # (2^k,) complex
    return jnp.asarray(weights) @ jax.vmap(form)(*parts)


def multilinear_forms(vector_field: Callable, x, params):
    """(B, C): second and third derivatives of f at x as functions of real vectors."""

    def b_at(y, u, v):
        return jax.jvp(lambda yy: jax.jvp(lambda s: vector_field(s, params), (yy,), (u,))[1], (y,), (v,))[1]

    def b_form(u, v):
        return b_at(x, u, v)

    def c_form(u, v, w):
        return jax.jvp(lambda y: b_at(y, u, v), (x,), (w,))[1]

    return b_form, c_form


def _adjoint_eigenvector(a, frequency, q):
    """p with Aᵀp = −iωp by a bordered solve; q (A q = iωq) borders it, which is never
    degenerate: q spans the left null space of Aᵀ + iωI and ⟨q, p⟩ ≠ 0 at a simple Hopf point."""
    n = a.shape[0]
    m = a.T + 1j * frequency * jnp.eye(n)
    big = jnp.zeros((n + 1, n + 1), dtype=jnp.complex128)
    big = big.at[:n, :n].set(m).at[:n, n].set(q).at[n, :n].set(jnp.conj(q))
    rhs = jnp.zeros(n + 1, dtype=jnp.complex128).at[n].set(1.0)
    return jnp.linalg.solve(big, rhs)[:n]


def lyapunov_coefficient(vector_field: Callable, x, params, frequency, q):
    """First Lyapunov coefficient l1 at a Hopf point (Kuznetsov's normalisation).

    l1 < 0: supercritical (stable cycles born); l1 > 0: subcritical. The second and third
    derivatives of f come from nested forward-mode autodiff.

    **Arguments:**
    - ``vector_field``: ``f(x, params) -> dx/dt``, x of shape (n,).
    - ``x``: (n,) the equilibrium at the Hopf point.
    - ``params``: the parameters at the Hopf point.
    - ``frequency``: ω [rad per time unit].
    - ``q``: (n,) complex with A q = iω q (A = ∂f/∂x), any scale.

    **Returns:** ``(l1, q, p)``: l1 a scalar, q rescaled to ⟨q, q⟩ = 1, and p (n,) the adjoint
    eigenvector (Aᵀ p = −iω p) with ⟨p, q⟩ = 1, where ⟨u, v⟩ = Σ conj(u_i) v_i.
    """
    a = jacobian(vector_field, x, params)
    n = a.shape[0]
    q = q / jnp.sqrt(jnp.vdot(q, q))
    p = _adjoint_eigenvector(a, frequency, q)
    p = p / jnp.conj(jnp.vdot(p, q))
    b_form, c_form = multilinear_forms(vector_field, x, params)
    qbar = jnp.conj(q)
    b_qqbar = jnp.real(_complex_form(b_form, q, qbar))
    b_qq = _complex_form(b_form, q, q)
    h11 = jnp.linalg.solve(a, b_qqbar)
    h20 = jnp.linalg.solve(2j * frequency * jnp.eye(n) - a, b_qq)
    term = (
        jnp.vdot(p, _complex_form(c_form, q, q, qbar))
        - 2.0 * jnp.vdot(p, _complex_form(b_form, q, h11))
        + jnp.vdot(p, _complex_form(b_form, qbar, h20))
    )
    return jnp.real(term) / (2.0 * frequency), q, p


def crossing_speed(vector_field, x, params, parameter, q, p):
    """d Re μ/d(parameter) at the Hopf point: Re⟨p, (dA/dλ) q⟩ with the equilibrium moving."""
    return growth_rate_gradient(vector_field, x, params, q, p, (parameter,))[parameter]


def solve_hopf_system(
    vector_field: Callable,
    params,
    parameter: str,
    x_guess,
    lam_guess,
    frequency_guess,
    q_guess,
    *,
    tol: float = 1e-13,
    max_steps: int = 40,
):
    """Newton on the extended Hopf system (module docstring) from a guess; differentiable in
    ``params`` (IFT). The normalisation c is the guess's Re q, held constant.

    **Returns:** ``(x (n,), λ, frequency, q (n,) complex with c·q = 1, Solution)``.
    """
    x_guess = jnp.asarray(x_guess, dtype=jnp.float64)
    n = x_guess.shape[0]
    c = jax.lax.stop_gradient(jnp.real(q_guess) / jnp.linalg.norm(jnp.real(q_guess)))
    q0 = q_guess / (c @ q_guess)
    y0 = jnp.concatenate(
        [
            x_guess,
            jnp.stack([jnp.asarray(lam_guess, float), jnp.asarray(frequency_guess, float)]),
            jnp.real(q0),
            jnp.imag(q0),
        ]
    )
    sol = newton(hopf_system, y0, (vector_field, n, parameter, params, c), tol=tol, max_steps=max_steps)
    y = sol.value
    return y[:n], y[n], y[n + 1], y[n + 2 : 2 * n + 2] + 1j * y[2 * n + 2 :], sol


def locate_hopf(
    vector_field: Callable,
    params,
    parameter: str,
    x_guess,
    lam_guess,
    frequency_guess,
    q_guess,
    *,
    tol: float = 1e-13,
    max_steps: int = 40,
    throw: bool = False,
) -> HopfPoint:
    """The Hopf point near a guess, with its l1 and crossing speed.

    Newton on the extended system f(x, λ) = 0, A q = iω q, c·q = 1 (unknowns x, λ, ω and the
    real and imaginary parts of q), so the point is differentiable in ``params`` by the implicit
    function theorem; traceable under ``jit``, ``vmap`` and ``grad``.

    **Arguments:**
    - ``vector_field``: ``f(x, params) -> dx/dt``, x of shape (n,).
    - ``params``: the field's parameters (a pytree).
    - ``parameter``: the name of the scalar leaf of ``params`` that varies.
    - ``x_guess``: (n,) guess of the equilibrium.
    - ``lam_guess``: guess of the parameter value, in the units of ``params``.
    - ``frequency_guess``: guess of ω [rad per time unit].
    - ``q_guess``: (n,) complex approximate eigenvector for i·``frequency_guess``.
    - ``tol``: Newton's tolerance on the max-norm of its update.
    - ``max_steps``: the most Newton iterations.
    - ``throw``: raise (also under ``jit``) where Newton did not converge, instead of returning
      a point whose ``result`` says so.

    **Returns:** a :class:`HopfPoint`.

    **Raises:** with ``throw=True``, ``EquinoxRuntimeError`` with the solve's message where Newton
    did not converge.
    """
    x, lam, frequency, q, sol = solve_hopf_system(
        vector_field, params, parameter, x_guess, lam_guess, frequency_guess, q_guess, tol=tol, max_steps=max_steps
    )
    if throw:
        lam = eqx.branched_error_if(lam, sol.result != Status.CONVERGED, sol.result, MESSAGES)
    p_at = set_param(params, parameter, lam)
    l1, q, p = lyapunov_coefficient(vector_field, x, p_at, frequency, q)
    speed = crossing_speed(vector_field, x, p_at, parameter, q, p)
    return HopfPoint(x, lam, frequency, q, p, l1, speed, sol.result)


def find_hopf(
    vector_field: Callable,
    x_eq,
    params,
    parameter: str,
    lam_min: float,
    lam_max: float,
    *,
    n_scan: int = 64,
) -> HopfPoint:
    """The first Hopf point of the equilibrium through ``x_eq`` with λ increasing in [lam_min, lam_max].

    The equilibrium is followed over ``n_scan`` values
    (:func:`~wingrock_jax.equilibria.equilibria_along`, so it may move with the parameter), the
    first complex pair whose real part changes sign between two values where the pair exists is
    bracketed, and the crossing is refined by :func:`locate_hopf`. For a whole equilibrium
    branch with folds, and every Hopf point on it, see
    :func:`wingrock_jax.equilibrium_branch`.

    **Arguments:**
    - ``vector_field``: ``f(x, params) -> dx/dt``, x of shape (n,).
    - ``x_eq``: (n,) the equilibrium (or a guess of it) at ``lam_min``.
    - ``params``: the field's parameters (a pytree).
    - ``parameter``: the name of the scalar leaf of ``params`` that varies.
    - ``lam_min``, ``lam_max``: the scanned interval, in the units of ``params``.
    - ``n_scan``: the number of equally spaced scan values.

    **Returns:** the located :class:`HopfPoint` (its ``result`` says whether Newton converged).

    **Raises:** ``ValueError`` where there is no equilibrium near ``x_eq`` at ``lam_min``, or no
    complex pair crosses the imaginary axis in the interval.
    """
    values = np.linspace(lam_min, lam_max, n_scan)
    xs, eigs = equilibria_along(vector_field, x_eq, params, parameter, values)
    if np.isnan(xs[0]).any():
        raise ValueError(f"no equilibrium near x_eq at {parameter} = {lam_min:g}: Newton did not converge")
    complex_mask = np.abs(eigs.imag) > 1e-9
    growth = np.where(complex_mask, eigs.real, -np.inf).max(axis=1)
    growth = np.where(np.isnan(xs).any(axis=1), np.nan, growth)  # equilibrium lost: no bracket
    pair = np.isfinite(growth)
    crossings = np.nonzero(pair[:-1] & pair[1:] & ((growth[:-1] < 0) != (growth[1:] < 0)))[0]
    if crossings.size == 0:
        lost = np.isnan(xs).any(axis=1)
        where = f"; the equilibrium was lost at {parameter} = {values[np.argmax(lost)]:g}" if lost.any() else ""
        raise ValueError(
            f"no Hopf point: no complex eigenvalue pair crosses the imaginary axis for "
            f"{parameter} in [{lam_min:g}, {lam_max:g}]{where}"
        )
    k = int(crossings[0])
    s = growth[k] / (growth[k] - growth[k + 1])
    lam0 = values[k] + s * (values[k + 1] - values[k])
    x0 = xs[k] + s * (xs[k + 1] - xs[k])
    a = np.asarray(jacobian_jit(vector_field, jnp.asarray(x0), set_param(params, parameter, lam0)))
    w, v = np.linalg.eig(a)
    pick = np.argmin(np.where(w.imag > 1e-9, np.abs(w.real), np.inf))
    return _locate_hopf_jit(
        vector_field, params, parameter, jnp.asarray(x0), lam0, w[pick].imag, jnp.asarray(v[:, pick])
    )


_locate_hopf_jit = eqx.filter_jit(locate_hopf)


def hopf_cycle_guess(hopf: HopfPoint, amplitude: float, phase_index: int):
    """An approximate small cycle near the Hopf point, for starting the periodic branch.

    The cycle x(t) ≈ x_H + 2r·Re(q e^{iωt}) with r chosen so that the largest state amplitude
    is ``amplitude``; the phase is set so that x_k(0) = x_H,k at k = ``phase_index``. The
    parameter offset comes from the normal form, r² = −(dRe λ/dλ)·Δλ/(l1·ω). Returns
    ``(x0, period, lam)`` as NumPy values.
    """
    q = np.asarray(hopf.q)
    theta = math.pi / 2 - np.angle(q[phase_index])
    shape = 2.0 * np.real(q * np.exp(1j * theta))
    j = int(np.argmax(np.abs(shape)))
    if shape[j] < 0:
        shape = -shape
    r = amplitude / np.abs(shape[j])
    scale_free = float(hopf.lyapunov_coefficient) * float(hopf.frequency)
    speed = float(hopf.crossing_speed)
    dlam = -(r**2) * scale_free / speed if speed != 0 else 0.0
    x0 = np.asarray(hopf.x) + r * shape
    return x0, 2.0 * math.pi / float(hopf.frequency), float(hopf.lam) + dlam
