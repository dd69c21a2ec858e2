"""The attracting cycle at one parameter value: simulate until it settles, then Newton.

Also the independent check of the shooting results: a long-time adaptive diffrax integration at
tight tolerance, with the period measured between successive upward zero crossings of the phase
component (refined by Newton on the dense output).
"""

import math
from collections.abc import Callable

import diffrax
import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .continuation import newton_corrector
from .errors import SolverError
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
        raise SolverError(f"shooting Newton did not converge from the simulated cycle at parameter {lam:g}")
    return np.asarray(z)


@eqx.filter_jit
def _fixed_lam_newton(residual, z_guess, row, value, params):
    return newton_corrector(residual, z_guess, row, value, params, 1e-12, 30)[:4]


def orbit_properties(problem: PeriodicOrbitProblem, z, params, n_samples: int = 256):
    """Multipliers (trivial first) and peak |x_i| of the orbit z, as NumPy."""
    mu = floquet_multipliers(problem.monodromy(jnp.asarray(z), params))
    peaks = peak_abs(problem.trajectory(jnp.asarray(z), params, n_samples))
    return np.asarray(mu), np.asarray(peaks)



def quasi_static_jump(
    problem: PeriodicOrbitProblem,
    params,
    lam_start: float,
    x_start,
    reference_peak: float,
    *,
    lam_stop: float,
    step: float = 0.005,
    index: int = 1,
    factor: float = 2.0,
    t_settle: float = 300.0,
    t_window: float = 40.0,
    rtol: float = 1e-9,
):
    """Where the attracting motion jumps as λ increases slowly: a quasi-static simulation.

    From ``x_start`` (a state on the small attractor, e.g. the phase point of the last stable
    small cycle before its loss of stability) at λ = ``lam_start`` (branch units), λ is raised in
    steps of ``step``; at each value the motion is integrated for ``t_settle`` from where the last
    one ended, then watched for ``t_window``. The jump is the first λ at which the peak of
    |x_index| over the window exceeds ``factor`` × ``reference_peak`` (the small attractor's
    peak at the start): the motion has left the small attractor. It is then integrated on at
    that λ (``t_settle`` again, as long as the peak still changes by more than 1e-6 relative,
    at most 10 times) to where it lands.

    **Returns:** ``(λ_jump, peak)`` with the peak of |x_index| of the motion it lands on, or
    ``(None, peak)`` when no jump happens up to ``lam_stop``. The resolution of λ_jump is
    ``step`` (the jump lies in (λ_jump − step, λ_jump]).
    """
    x = jnp.asarray(x_start, jnp.float64)
    n_steps = int(math.floor((lam_stop - lam_start) / step + 1e-9)) + 1
    peak = float("nan")
    for k in range(n_steps):
        lam = round(lam_start + k * step, 12)  # on the step grid, without float noise
        p = problem.params_at(params, lam)
        window = _simulate(problem.vector_field, x, p, t_settle, t_window, 400, rtol)
        ys = np.asarray(window.ys)
        peak = float(np.max(np.abs(ys[:, index])))
        x = jnp.asarray(ys[-1])
        if peak > factor * reference_peak:
            for _ in range(10):  # land: settle at this λ until the peak stops changing
                ys = np.asarray(_simulate(problem.vector_field, x, p, t_settle, t_window, 400, rtol).ys)
                peak, previous = float(np.max(np.abs(ys[:, index]))), peak
                x = jnp.asarray(ys[-1])
                if abs(peak - previous) <= 1e-6 * abs(peak):
                    break
            return lam, peak
    return None, peak
