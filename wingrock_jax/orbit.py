"""The attracting cycle at one parameter value: simulate until it settles, then Newton.

Also the independent check of the shooting results: a long-time adaptive diffrax integration at
tight tolerance, with the period measured between successive upward zero crossings of the phase
component (refined by Newton on the dense output).
"""

from collections.abc import Callable

import diffrax
import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .continuation import newton_corrector
from .shooting import PeriodicOrbitProblem, floquet_multipliers, peak_abs


@eqx.filter_jit
def _simulate(vector_field: Callable, x_init, params, t_settle, t_window, n_save, rtol):
    term = diffrax.ODETerm(lambda t, x, args: vector_field(x, args))
    controller = diffrax.PIDController(rtol=rtol, atol=rtol * 1e-2)
    settled = diffrax.diffeqsolve(
        term, diffrax.Dopri8(), 0.0, t_settle, 0.01, x_init, args=params,
        stepsize_controller=controller, max_steps=200_000,
    ).ys[-1]
    window = diffrax.diffeqsolve(
        term, diffrax.Dopri8(), 0.0, t_window, 0.01, settled, args=params,
        stepsize_controller=controller, max_steps=200_000,
        saveat=diffrax.SaveAt(ts=jnp.linspace(0.0, t_window, n_save), dense=True),
    )
    return window


def simulate_cycle(
    vector_field: Callable,
    x_init,
    params,
    phase_index: int,
    *,
    t_settle: float = 400.0,
    t_window: float = 40.0,
    n_save: int = 4000,
    rtol: float = 1e-12,
):
    """Settle by long-time integration, then measure the cycle from the dense output.

    Returns ``(x0, period, peaks)``: the state at the last upward zero crossing of component
    ``phase_index`` (so x0[phase_index] = 0, as the shooting phase condition), the time between
    the last two upward crossings, and the max |x_i| per state seen in the window, (n,).
    Returns ``(None, None, peaks)`` when the motion settles on an equilibrium: no two
    crossings, or an amplitude still decaying over the window. Units: the vector field's time unit.
    """
    sol = _simulate(vector_field, jnp.asarray(x_init, jnp.float64), params, t_settle, t_window, n_save, rtol)
    ts, ys = np.asarray(sol.ts), np.asarray(sol.ys)
    peaks = np.max(np.abs(ys), axis=0)
    c = ys[:, phase_index]
    up = np.nonzero((c[:-1] < 0) & (c[1:] >= 0))[0]
    quarter = len(ts) // 4
    decaying = np.max(np.abs(ys[-quarter:])) < 0.999 * np.max(np.abs(ys[:quarter]))
    if up.size < 2 or np.max(peaks) < 1e-8 or decaying:
        return None, None, peaks

    def crossing(i):
        t = ts[i] - c[i] * (ts[i + 1] - ts[i]) / (c[i + 1] - c[i])
        for _ in range(8):  # Newton on the dense interpolant: x_k(t) = 0
            x = np.asarray(sol.evaluate(t))
            t -= x[phase_index] / float(np.asarray(vector_field(jnp.asarray(x), params))[phase_index])
        return t

    t1, t2 = crossing(up[-2]), crossing(up[-1])
    return np.asarray(sol.evaluate(t2)), t2 - t1, peaks


def attracting_orbit(problem: PeriodicOrbitProblem, params, lam: float, x_init, **simulate_kw):
    """The attracting cycle at λ (branch units): simulation, then shooting Newton at fixed λ.

    Returns the corrected z = (x0, T, λ) as NumPy, or ``None`` when the simulation settles on
    an equilibrium. ``ValueError`` if Newton does not converge from the simulated cycle.
    """
    p = problem.params_at(params, lam)
    x0, period, _ = simulate_cycle(problem.vector_field, x_init, p, problem.phase_index, **simulate_kw)
    if x0 is None:
        return None
    z_guess = jnp.asarray(np.concatenate([x0, [period, lam]]))
    row = jnp.zeros(problem.n + 2).at[-1].set(1.0)
    z, ok, _, _ = _fixed_lam_newton(problem.residual, z_guess, row, float(lam), params)
    if not bool(ok):
        raise ValueError(f"shooting Newton did not converge from the simulated cycle at parameter {lam:g}")
    return np.asarray(z)


@eqx.filter_jit
def _fixed_lam_newton(residual, z_guess, row, value, params):
    return newton_corrector(residual, z_guess, row, value, params, 1e-12, 30)[:4]


def orbit_properties(problem: PeriodicOrbitProblem, z, params, n_samples: int = 256):
    """Multipliers (trivial first) and peak |x_i| of the orbit z, as NumPy."""
    mu = floquet_multipliers(problem.monodromy(jnp.asarray(z), params))
    peaks = peak_abs(problem.trajectory(jnp.asarray(z), params, n_samples))
    return np.asarray(mu), np.asarray(peaks)

