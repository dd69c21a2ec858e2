"""Where the motion goes: the attracting cycle at one parameter value (simulate until it
settles, then Newton), where it jumps as the parameter rises slowly (batched quasi-static
simulations, :func:`quasi_static_jumps`), and a cycle next to a fold (:func:`cycle_near_fold`).

Also the independent check of the shooting results: a long-time adaptive diffrax integration at
tight tolerance, with the period measured between successive upward zero crossings of the phase
component (refined by Newton on the dense output).
"""

import functools
from collections.abc import Callable

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._continuation import newton_corrector
from ..errors import SolverError
from ..integrators import FixedStepRK
from ..program_store import exportable
from ..shooting import PeriodicOrbitProblem, floquet_multipliers, peak_abs
from .problem import model_program

# The long simulation's defaults: settling time and window (the field's time unit), samples in
# the window, relative tolerance.
SIMULATION = {"t_settle": 400.0, "t_window": 40.0, "n_save": 4000, "rtol": 1e-12}
MAX_STEPS = 200_000  # adaptive steps per integration


def _simulate(vector_field: Callable, x_init, params, t_settle, t_window, n_save: int, rtol):
    """Settle for ``t_settle``, then integrate ``t_window`` more with dense output (traceable).
    Returns the window's diffrax solution, its ``n_save`` sample times (n_save,) and states
    (n_save, n), and whether both integrations succeeded. The samples are read off the dense
    output (not ``SaveAt(ts=...)``, whose argument checks would call back to the host)."""
    term = diffrax.ODETerm(lambda t, x, args: vector_field(x, args))
    controller = diffrax.PIDController(rtol=rtol, atol=rtol * 1e-2)
    solve = functools.partial(
        diffrax.diffeqsolve,
        term,
        diffrax.Dopri8(),
        t0=0.0,
        dt0=0.01,
        args=params,
        stepsize_controller=controller,
        max_steps=MAX_STEPS,
        adjoint=diffrax.ForwardMode(),  # a plain while loop: nothing is differentiated in reverse
        throw=False,  # the result is returned, not raised: no host callback, so the program is cacheable
    )
    settled = solve(t1=t_settle, y0=x_init, saveat=diffrax.SaveAt(t1=True))
    window = solve(t1=t_window, y0=settled.ys[-1], saveat=diffrax.SaveAt(dense=True))
    ok = (settled.result == diffrax.RESULTS.successful) & (window.result == diffrax.RESULTS.successful)
    ts = jnp.linspace(0.0, t_window, n_save)
    return window, ts, jax.vmap(window.evaluate)(ts), ok


@exportable  # the orbit command's stored program returns it
class SettledCycle(eqx.Module):
    """Where a long simulation settled (:func:`settle`).

    **Attributes:**
    - ``found``: a cycle was seen: two upward zero crossings of the phase component in the
      window, and an amplitude that is neither tiny nor still decaying.
    - ``x0``: (n,) the state at the last upward crossing (x0[phase_index] = 0).
    - ``period``: the time between the last two upward crossings.
    - ``peaks``: (n,) max |x_i| over the window.
    - ``integrated``: both integrations reached their end time.
    """

    found: jax.Array
    x0: jax.Array
    period: jax.Array
    peaks: jax.Array
    integrated: jax.Array


def settle(vector_field: Callable, x_init, params, phase_index: int, t_settle, t_window, n_save: int, rtol):
    """The cycle a long simulation from ``x_init`` settles on, measured from the dense output of
    its last window (traceable; :func:`simulate_cycle` describes the arguments). Each crossing
    time is the linear estimate between samples, refined by Newton on the dense interpolant,
    x_k(t) = 0. Returns a :class:`SettledCycle`."""
    window, ts, ys, integrated = _simulate(vector_field, x_init, params, t_settle, t_window, n_save, rtol)
    peaks = jnp.max(jnp.abs(ys), axis=0)
    c = ys[:, phase_index]
    index = jnp.arange(n_save - 1)
    up = (c[:-1] < 0) & (c[1:] >= 0)
    last = jnp.max(jnp.where(up, index, -1))
    before = jnp.max(jnp.where(up & (index < last), index, -1))
    quarter = n_save // 4
    decaying = jnp.max(jnp.abs(ys[-quarter:])) < 0.999 * jnp.max(jnp.abs(ys[:quarter]))
    found = integrated & (before >= 0) & (jnp.max(peaks) >= 1e-8) & ~decaying

    def crossing(i):
        i = jnp.maximum(i, 0)
        t = ts[i] - c[i] * (ts[i + 1] - ts[i]) / (c[i + 1] - c[i])

        def newton(_, t):
            x = window.evaluate(t)
            return t - x[phase_index] / vector_field(x, params)[phase_index]

        return jax.lax.fori_loop(0, 8, newton, t)

    t1, t2 = crossing(before), crossing(last)
    return SettledCycle(found, window.evaluate(t2), t2 - t1, peaks, integrated)


_settle = eqx.filter_jit(settle)


def simulate_cycle(
    vector_field: Callable,
    x_init,
    params,
    phase_index: int,
    *,
    t_settle: float = SIMULATION["t_settle"],
    t_window: float = SIMULATION["t_window"],
    n_save: int = SIMULATION["n_save"],
    rtol: float = SIMULATION["rtol"],
):
    """Settle by long-time integration, then measure the cycle from the dense output.

    Returns ``(x0, period, peaks)``: the state at the last upward zero crossing of component
    ``phase_index`` (so x0[phase_index] = 0, as the shooting phase condition), the time between
    the last two upward crossings, and the max |x_i| per state seen in the window, (n,).
    Returns ``(None, None, peaks)`` when the motion settles on an equilibrium: no two
    crossings, or an amplitude still decaying over the window. Units: the vector field's time unit.

    **Raises:** ``SolverError`` when an integration does not reach its end time (200 000 steps).
    """
    s = _settle(vector_field, jnp.asarray(x_init, jnp.float64), params, phase_index, t_settle, t_window, n_save, rtol)
    if not bool(s.integrated):
        raise SolverError(f"the simulation did not reach its end time in {MAX_STEPS} steps")
    peaks = np.asarray(s.peaks)
    if not bool(s.found):
        return None, None, peaks
    return np.asarray(s.x0), float(s.period), peaks


@exportable
class AttractingCycle(eqx.Module):
    """The attracting cycle at one λ (:func:`attracting_cycle`).

    **Attributes:**
    - ``settled``: the simulation's :class:`SettledCycle` (``found`` False: it came to rest).
    - ``z``: (n + 2,) the corrected (x0, T, λ).
    - ``converged``: the shooting Newton converged from the simulated cycle.
    - ``multipliers``: (n,) complex Floquet multipliers, the trivial one first, from the
      corrector's own Jacobian.
    - ``peaks``: (n,) max |x_i| over the corrected orbit.
    """

    settled: SettledCycle
    z: jax.Array
    converged: jax.Array
    multipliers: jax.Array
    peaks: jax.Array


def attracting_cycle(problem: PeriodicOrbitProblem, params, lam, x_init, n_samples: int = 256, **simulate_kw):
    """The attracting cycle at λ, traceable: :func:`settle`, then the shooting Newton at fixed λ
    from the simulated cycle, its multipliers and peaks. ``lam`` a scalar array in branch units;
    ``simulate_kw`` as for :func:`simulate_cycle`. Returns an :class:`AttractingCycle`."""
    kw = SIMULATION | simulate_kw
    p = problem.params_at(params, lam)
    settled = settle(problem.vector_field, x_init, p, problem.phase_index, **kw)
    z_guess = jnp.concatenate([settled.x0, jnp.stack([settled.period, lam])])
    row = jnp.zeros(problem.n + 2).at[-1].set(1.0)
    z, converged, _, _, jac = newton_corrector(problem.residual, z_guess, row, lam, params, 1e-12, 30)
    multipliers = floquet_multipliers(problem.monodromy_from_jacobian(jac))
    peaks = peak_abs(problem.trajectory(z, params, n_samples))
    return AttractingCycle(settled, z, converged & settled.found, multipliers, peaks)


_attracting_cycle = eqx.filter_jit(attracting_cycle)


def attracting_orbit(problem: PeriodicOrbitProblem, params, lam: float, x_init, **simulate_kw):
    """The attracting cycle at λ: a long simulation (:func:`simulate_cycle`), then shooting Newton at fixed λ.

    **Arguments:**
    - ``problem``: the :class:`~wingrock_jax.shooting.PeriodicOrbitProblem`.
    - ``params``: the field's parameters (a pytree).
    - ``lam``: λ in branch units (α [deg] for the wing-rock problem).
    - ``x_init``: (n,) the initial state of the simulation.
    - ``simulate_kw``: passed to :func:`simulate_cycle` (``t_settle``, ``t_window``, ``n_save``,
      ``rtol``; times in the field's time unit).

    **Returns:** the corrected z = (x0, T, λ), a NumPy (n + 2,) array, or ``None`` when the
    simulation settles on an equilibrium.

    **Raises:** ``SolverError`` if an integration fails or Newton does not converge from the
    simulated cycle.
    """
    cycle = _attracting_cycle(problem, params, jnp.asarray(float(lam)), jnp.asarray(x_init, jnp.float64), **simulate_kw)
    return checked_cycle(cycle, lam)


def stored_orbit(problem: PeriodicOrbitProblem, params, lam: float, x_init):
    """:func:`attracting_orbit` with the default simulation settings, as a stored program for
    this package's models (:func:`~wingrock_jax.wingrock.problem.model_program`).

    **Arguments:** as :func:`attracting_orbit`.

    **Returns:** ``(z, multipliers, peaks)`` as NumPy ((n + 2,), (n,) complex with the trivial one
    first, (n,) max |x_i| over the orbit), or None when the simulation settles on an equilibrium.

    **Raises:** ``SolverError`` as :func:`attracting_orbit`.
    """
    args = (params, jnp.asarray(float(lam)), jnp.asarray(x_init, jnp.float64))
    cycle = model_program("orbit", attracting_cycle, problem, *args)
    z = checked_cycle(cycle, lam)
    return None if z is None else (z, np.asarray(cycle.multipliers), np.asarray(cycle.peaks))


def checked_cycle(cycle: AttractingCycle, lam: float):
    """``cycle.z`` as NumPy, None when the simulation came to rest; ``SolverError`` when an
    integration or the Newton solve failed."""
    if not bool(cycle.settled.integrated):
        raise SolverError(f"the simulation at parameter {lam:g} did not reach its end time in {MAX_STEPS} steps")
    if not bool(cycle.settled.found):
        return None
    if not bool(cycle.converged):
        raise SolverError(f"shooting Newton did not converge from the simulated cycle at parameter {lam:g}")
    return np.asarray(cycle.z)


def cycle_near_fold(
    problem: PeriodicOrbitProblem, params, lam: float, z_fold, z_far, index: int, tol: float = 1e-12, max_iter: int = 60
):
    """The cycle at λ on the branch arc from a fold ``z_fold`` to a branch point ``z_far``.

    Just past a fold, Newton at fixed λ is nearly singular (at the Bautin point's neighbour
    ω = 4.345 the large cycle at the Hopf α lies 1.7e-5 deg past its fold, and the branch
    program's Newton at fixed α does not converge there). Along the arc the state component
    ``index`` (the roll angle for the wing-rock models) changes monotonically, so each cycle is a
    well-conditioned Newton solve with x0[index] pinned; regula falsi (Illinois) on x0[index]
    then finds λ(x0[index]) = ``lam``.

    **Arguments:** ``z_fold``, ``z_far`` (n + 2,) the fold and a branch point beyond λ on the same
    arc (λ between theirs); ``lam`` in branch units; ``tol`` on |λ − lam|.

    **Returns:** z = (x0, T, λ) as NumPy, or ``None`` when a Newton solve fails or λ is not
    bracketed.
    """
    z_a, z_b = np.asarray(z_fold, float), np.asarray(z_far, float)
    row = jnp.zeros(problem.n + 2).at[index].set(1.0)
    f_a, f_b = z_a[-1] - lam, z_b[-1] - lam
    if not f_a <= 0.0 <= f_b:
        return None
    side = 0
    for _ in range(max_iter):
        t = f_a / (f_a - f_b) if f_a != f_b else 0.5
        guess = z_a + t * (z_b - z_a)
        z, ok, _, _ = _fixed_lam_newton(problem.residual, jnp.asarray(guess), row, jnp.asarray(guess[index]), params)
        if not bool(ok):
            return None
        z = np.asarray(z)
        f = z[-1] - lam
        if abs(f) <= tol:
            return z
        if f < 0:
            z_a, f_a = z, f
            f_b = f_b / 2 if side == -1 else f_b  # Illinois: halve the stale end
            side = -1
        else:
            z_b, f_b = z, f
            f_a = f_a / 2 if side == 1 else f_a
            side = 1
    return None


@eqx.filter_jit
def _fixed_lam_newton(residual, z_guess, row, value, params):  # value: an array (a float would be static)
    return newton_corrector(residual, z_guess, row, value, params, 1e-12, 30)[:4]


JUMP_CHUNK = 16  # members per call of the quasi-static program (the design chart needs about ten)
# Phases of a member in :func:`quasi_static_jumps`.
_COARSE, _FINE, _LAND, _JUMPED, _NO_JUMP = range(5)


def quasi_static_jumps(
    problem: PeriodicOrbitProblem,
    params,
    lam_start,
    x_start,
    reference_peak,
    lam_stop,
    *,
    index: int = 1,
    coarse_step: float = 0.05,
    fine_step: float = 0.005,
    factor: float = 2.0,
    t_settle: float = 600.0,
    t_window: float = 40.0,
    dt: float = 0.125,
    n_land: int = 2,
) -> dict:
    """Where the attracting motion jumps as λ increases slowly, for a batch: quasi-static simulations.

    Member b starts from ``x_start[b]`` (a state on its small attractor, e.g. the phase point of
    the last stable small cycle before its loss of stability) at λ = ``lam_start[b]`` (branch
    units). λ is raised in steps; at each value the motion is integrated for ``t_settle`` from
    where the last one ended, then watched for ``t_window``. The motion has jumped once the
    peak of |x_index| over the window exceeds ``factor`` × ``reference_peak[b]``. A coarse pass
    (``coarse_step``, up to ``lam_stop[b]``) finds the first coarse value with a jump; the fine
    pass (``fine_step``) restarts from the last coarse value without one, with its state, and
    gives the jump λ; the motion is then integrated on at that λ for ``n_land`` more settling
    times to land.

    All members run in one compiled ``lax.while_loop`` under ``vmap`` (one iteration: one
    settling and window for every member still running), with a fixed-step Dopri8 of step
    ``dt`` (time units of the field): smooth, cheap to compile (one inlined step, no adaptive
    controller). Members run in chunks of ``JUMP_CHUNK`` (the last one padded with copies), so
    every count uses the same compiled program (the design chart's and the tests' alike).
    Measured on the augmented wing-rock model (ω = 5.1, 5.2): dt = 0.0625 s gives the same jump
    α and the landed peak to 3e-8 rad; a settling time of 300 s puts the jump one fine step
    late at ω = 5.1 (14.885 deg), 600 s (the default) where a fresh simulation at fixed α, from
    near the small cycle, first leaves it (14.88: at 14.875 it stays small for 19 200 s).

    **Arguments:** ``params`` a pytree whose leaves have a leading batch axis B; ``lam_start``,
    ``reference_peak``, ``lam_stop`` (B,); ``x_start`` (B, n).

    **Returns:** NumPy arrays ``{"lam_jump" (B,): NaN where no jump came up to lam_stop (the
    jump lies in (lam_jump − fine_step, lam_jump]); "peak_after" (B,): peak |x_index| of the
    motion it landed on (the sampled maximum refined to the extremum by a second-order Taylor
    step); "x_after" (B, n): its last state}``.
    """
    if not (coarse_step > 0 and fine_step > 0 and dt > 0 and t_settle > 0 and t_window > 0):
        raise ValueError(
            "coarse_step, fine_step, dt, t_settle and t_window must be > 0, got "
            f"{coarse_step}, {fine_step}, {dt}, {t_settle}, {t_window}"
        )
    if int(n_land) < 1:
        raise ValueError(f"n_land must be >= 1, got {n_land}")
    x_start = np.atleast_2d(np.asarray(x_start, float))
    count = x_start.shape[0]
    per_member = [
        np.asarray(a, float)
        for a in (
            np.broadcast_to(lam_start, (count,)),
            x_start,
            np.broadcast_to(reference_peak, (count,)),
            np.broadcast_to(lam_stop, (count,)),
        )
    ]
    steps = jnp.asarray([coarse_step, fine_step, factor, dt], jnp.float64)
    counts = (int(round(t_settle / dt)), int(round(t_window / dt)), int(n_land))
    pieces = []
    for lo in range(0, count, JUMP_CHUNK):  # one shape for every call: one compiled program
        members = np.arange(lo, min(lo + JUMP_CHUNK, count))
        pad = np.r_[members, np.full(JUMP_CHUNK - members.size, members[-1])]  # copies of the last
        out = model_program(
            "quasi-static",
            _quasi_static,
            problem,
            jax.tree.map(lambda a: np.asarray(a)[pad], params),
            *(a[pad] for a in per_member),
            steps,
            counts,
            index,
        )
        pieces.append({k: np.asarray(v)[: members.size] for k, v in out.items()})
    return {k: np.concatenate([p[k] for p in pieces]) for k in pieces[0]}


def _quasi_static(problem, params, lam_start, x_start, reference_peak, lam_stop, steps, counts, index):
    n_settle, n_window, n_land = counts
    coarse, fine, factor, dt = steps[0], steps[1], steps[2], steps[3]
    rk = FixedStepRK(1)  # one Dopri8 step of length dt per call (flow over s ∈ [0, 1] with T = dt)

    def settle_and_watch(x, p):
        """x after n_settle + n_window steps, and the peak |x_index| over the last n_window."""

        def step(i, carry):
            x, best, at = carry
            x = rk.flow(problem.vector_field, x, dt, p)
            better = (i >= n_settle) & (jnp.abs(x[index]) > best)
            return x, jnp.where(better, jnp.abs(x[index]), best), jnp.where(better, x, at)

        x, _, at = jax.lax.fori_loop(0, n_settle + n_window, step, (x, jnp.asarray(0.0), x))
        # the extremum near the best sample: x_i + v τ + a τ²/2 is extremal at τ = −v/a
        v, a = jax.jvp(lambda y: problem.vector_field(y, p), (at,), (problem.vector_field(at, p),))
        tau = jnp.clip(-v[index] / a[index], -dt, dt)
        return x, jnp.abs(at[index] + v[index] * tau + 0.5 * a[index] * tau**2)

    def member(params, lam0, x0, ref, stop):
        def cond(s):
            return s["phase"] < _JUMPED

        def body(s):
            x, peak = settle_and_watch(s["x"], problem.params_at(params, s["lam"]))
            jumped = peak > factor * ref
            phase, lam = s["phase"], s["lam"]
            coarse_on = (phase == _COARSE) & ~jumped & (lam < stop)
            to_fine = (phase == _COARSE) & jumped
            fine_on = (phase == _FINE) & ~jumped
            to_land = (phase == _FINE) & jumped
            quiet = ~jumped & ((phase == _COARSE) | (phase == _FINE))
            new = dict(s)
            new["lam_ok"] = jnp.where(quiet, lam, s["lam_ok"])
            new["x_ok"] = jnp.where(quiet & (phase == _COARSE), x, s["x_ok"])
            new["lam"] = jnp.select(
                [coarse_on, to_fine, fine_on], [jnp.minimum(lam + coarse, stop), s["lam_ok"] + fine, lam + fine], lam
            )
            new["x"] = jnp.where(to_fine, s["x_ok"], x)
            new["lam_jump"] = jnp.where(to_land, lam, s["lam_jump"])
            landing = phase == _LAND
            new["landed"] = s["landed"] + landing
            new["peak_after"] = jnp.where(landing, peak, s["peak_after"])
            done_land = landing & (s["landed"] + 1 >= n_land)
            no_jump = (quiet & (phase == _COARSE) & (lam >= stop)) | (fine_on & (lam + fine > stop + 0.5 * fine))
            new["phase"] = jnp.select([to_fine, to_land, done_land, no_jump], [_FINE, _LAND, _JUMPED, _NO_JUMP], phase)
            return new

        nan = jnp.asarray(jnp.nan)
        state = {
            "phase": jnp.asarray(_COARSE),
            "lam": lam0,
            "x": x0,
            "lam_ok": lam0 - fine,
            "x_ok": x0,
            "lam_jump": nan,
            "peak_after": nan,
            "landed": jnp.asarray(0),
        }
        s = jax.lax.while_loop(cond, body, state)
        return {"lam_jump": s["lam_jump"], "peak_after": s["peak_after"], "x_after": s["x"]}

    return jax.vmap(member)(params, lam_start, x_start, reference_peak, lam_stop)
