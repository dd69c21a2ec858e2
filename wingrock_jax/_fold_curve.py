"""Two-parameter continuation of a fold of cycles, and Bautin points on the Hopf line.

The fold curve in (λ, p2) (p2 any scalar leaf of the parameters) is the solution curve of the
minimally augmented fold system

    F(z) = [ G(x0, T, λ; p2) ; g(x0, T, λ; p2) ] = 0,    z = (x0 (n), T, λ (branch units), p2),

G the shooting residual (closing error and phase condition) and g the bordered fold test of
:mod:`wingrock_jax.bifurcations` (g = 0 exactly where ∂G/∂(x0, T) is singular). It is traced by
the core's generic jitted :func:`~wingrock_jax.continuation` with p2 as its
parameter, in segments: the bordering vectors (b, c) are refreshed from the singular vectors at
the start of each segment, so that the bordered matrix stays well conditioned along the curve
(what AUTO and MatCont do between steps).

Ends of a fold curve:
- **Bautin (generalised Hopf) point**: the fold cycle shrinks to the Hopf point (l1 = 0). The
  shooting problem degenerates at zero amplitude (every period solves it at x0 = 0), so the
  continuation stops cleanly when the cycle's amplitude falls below ``amplitude_stop``; the
  end is then located directly on the Hopf line by Newton on l1(p2) = 0, with the exact
  derivative dl1/dp2 from autodiff of the located Hopf point (:func:`bautin_point`), started from
  the curve extrapolated to zero amplitude (p2 is linear in amplitude² near a Bautin point).
- **Cusp**: two folds meet and p2 turns along the curve (dp2/ds changes sign); located by a
  secant iteration in arclength on the p2-component of the tangent, each iterate corrected onto
  the curve.
- the λ window (e.g. where a model's data hold) or the p2 bounds.
"""

import dataclasses
import math
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._continuation import ContinuationOptions, bordered_tangent, continuation, newton_corrector
from ._params_access import check_param_name, get_param, set_one_of, set_param
from .bifurcations import bordering_vectors, extended_system
from .branch import SpecialPoint
from .errors import SolverError
from .hopf import HopfPoint
from .results import Status
from .sensitivity import hopf_point
from .shooting import PeriodicOrbitProblem


class FoldCurveSystem(eqx.Module):
    """The fold system F(z, args) of shape (n + 2,) for z = (x0, T, α, p2) of shape (n + 3,).

    ``args = (params, index, b, c, limits)``: p2 is the leaf ``names[index]`` of ``params`` (any
    pytree :mod:`wingrock_jax._params_access` reads: Module, NamedTuple, dict); ``index`` is
    traced, so one compiled continuation serves every leaf of ``names`` (the pairs (λ, names[0]),
    (λ, names[1]), ...); b, c the bordering vectors (n + 1,); ``limits`` is read by the stop rule
    only.
    """

    problem: PeriodicOrbitProblem
    names: tuple = eqx.field(static=True)

    def params_at(self, params, index, value):
        return set_one_of(params, self.names, index, value)

    def __call__(self, z, args):
        params, index, b, c, _ = args
        return extended_system("fold", self.problem, z[:-1], self.params_at(params, index, z[-1]), b, c)


class _CurveMonitor(eqx.Module):
    """The fold cycle's amplitude: |x_k(0)| of the amplitude component k, times ``scale``."""

    amplitude_index: int = eqx.field(static=True)
    scale: float = eqx.field(static=True, default=1.0)

    def __call__(self, z, jac, args):
        return {"amplitude": jnp.abs(z[self.amplitude_index]) * self.scale}


class _CurveStop(eqx.Module):
    """Stop when the cycle has shrunk (amplitude below limits[0]), λ leaves [limits[1],
    limits[2]] or p2 leaves [limits[3], limits[4]]."""

    n: int = eqx.field(static=True)

    def __call__(self, z, monitor, args, past):
        limits = args[4]
        lam = z[self.n + 1]
        return (
            (monitor["amplitude"] < limits[0])
            | (lam < limits[1])
            | (lam > limits[2])
            | (z[-1] < limits[3])
            | (z[-1] > limits[4])
        )


@dataclasses.dataclass
class FoldCurve:
    """A traced fold curve (N points) in (λ, p2), from :func:`fold_curve`; ``len(curve)`` is N.

    **Attributes:**
    - ``second``: the name of p2.
    - ``lam``: (N,) λ in branch units.
    - ``p2``: (N,) the second parameter, in the units of ``params``.
    - ``period``: (N,) the fold cycle's period, in the field's time unit.
    - ``amplitude``: (N,) |x_k(0)| times the amplitude scale.
    - ``x0``: (N, n) phase points.
    - ``tangent_p2``: (N,) dp2/ds.
    - ``end``: how and where the curve ends: ``{"kind": "bautin" | "cusp" | "lam_bound" |
      "parameter_bound" | "failed", ...}``, for a Bautin point also its located ``p2`` and
      ``lam`` (when a Hopf guess was given) and the curve's extrapolated ``p2_extrapolated``.
    - ``cusps``: the located cusp points.
    - ``termination``: the continuation's message.
    - ``segments``: the number of continuation calls made.
    """

    second: str
    lam: np.ndarray
    p2: np.ndarray
    period: np.ndarray
    amplitude: np.ndarray
    x0: np.ndarray
    tangent_p2: np.ndarray
    end: dict
    cusps: list
    termination: str
    segments: int

    def __len__(self) -> int:
        return int(self.p2.shape[0])


@eqx.filter_jit
def _bordering(system, z, params, index):
    return bordering_vectors("fold", system.problem, z[:-1], system.params_at(params, index, z[-1]))


@eqx.filter_jit
def _correct_on_curve(system, w0, row, value, args):
    w, ok, _, _, jac = newton_corrector(system, w0, row, value, args, 1e-11, 12)
    tangent = bordered_tangent(jac, row)
    return w, ok, tangent


def _locate_cusp(system, args, z_a, t_a, z_b, t_b, tol=1e-10, max_iter=20):
    """The point between two curve points where the p2-component of the tangent vanishes.

    Secant on h(s) = t_p2(w(s)), w(s) the curve point on the hyperplane t_a·(w − z_a) = s.
    Returns (z, tangent, converged).
    """
    t_a = jnp.asarray(t_a)
    s0, h0 = 0.0, float(t_a[-1])
    s1 = float(t_a @ (jnp.asarray(z_b) - jnp.asarray(z_a)))
    h1 = float(t_b[-1])
    w, t = jnp.asarray(z_b), jnp.asarray(t_b)
    for _ in range(max_iter):
        if h1 == h0:
            break
        s2 = s1 - h1 * (s1 - s0) / (h1 - h0)
        w_guess = jnp.asarray(z_a) + s2 * t_a
        w, ok, t = _correct_on_curve(system, w_guess, t_a, t_a @ jnp.asarray(z_a) + s2, args)
        if not bool(ok):
            return w, t, False
        s0, h0, s1, h1 = s1, h1, s2, float(t[-1])
        if abs(s1 - s0) < tol:
            return w, t, True
    return w, t, abs(h1) < 1e-8


def _extrapolate_to_zero_amplitude(p2, amp, k: int = 4):
    """p2 at zero amplitude from the last ``k`` points, fitting p2 linearly in amplitude²."""
    a2 = np.asarray(amp[-k:]) ** 2
    coeffs = np.polyfit(a2, np.asarray(p2[-k:]), 1)
    return float(coeffs[1])


def bautin_point(
    vector_field,
    params,
    parameter: str,
    second: str,
    p2_guess: float,
    guess: HopfPoint,
    *,
    tol: float = 1e-12,
    max_iter: int = 30,
) -> dict:
    """A Bautin (generalised Hopf) point of any field: the root of l1(p2) = 0 on the Hopf line.

    Newton on the first Lyapunov coefficient of the Hopf point (in the leaf ``parameter``)
    located again at every value of the leaf ``second``, with the exact derivative dl1/dp2
    (autodiff through the implicit-function-theorem Hopf point). A Python loop over the jitted
    :func:`l1_value_and_slope` rather than :func:`~wingrock_jax.roots.newton`: the l1 scan that
    brackets the point (:func:`wingrock_jax.wingrock.tune`) runs the same compiled program, so the Newton costs no
    compilation of its own.

    **Arguments:**
    - ``vector_field``: ``f(x, params) -> dx/dt``, x of shape (n,).
    - ``params``: the field's parameters (a pytree).
    - ``parameter``: the leaf the Hopf point lies in.
    - ``second``: the leaf p2 along the Hopf line.
    - ``p2_guess``: the first value of p2, in the units of ``params``.
    - ``guess``: a located :class:`~wingrock_jax.hopf.HopfPoint` near the Bautin point.
    - ``tol``: Newton stops when its step is at most ``tol · max(1, |p2|)``.
    - ``max_iter``: the most Newton iterations.

    **Returns:** ``{second: p2, "lam" (the Hopf parameter, units of params), "frequency",
    "dl1_dp2", "iterations", "converged"}``.

    **Raises:** ``SolverError`` if Newton does not converge; ``ValueError`` if ``second`` is not
    a leaf of ``params``.
    """
    check_param_name(params, second)
    value = float(p2_guess)
    converged = False
    for k in range(1, max_iter + 1):  # noqa: B007 (k is the iteration count returned)
        l1, slope, guess = l1_value_and_slope(vector_field, params, guess, second, jnp.asarray(value), parameter)
        step = float(l1) / float(slope)
        value -= step
        if not math.isfinite(value):
            break
        if abs(step) < tol * max(1.0, abs(value)):
            converged = True
            break
    if not converged:
        raise SolverError(f"no Bautin point found near {second} = {p2_guess:g}: Newton on l1 = 0 did not converge")
    l1, slope, h = l1_value_and_slope(vector_field, params, guess, second, jnp.asarray(value), parameter)
    return {
        second: value,
        "lam": float(h.lam),
        "frequency": float(h.frequency),
        "dl1_dp2": float(slope),
        "iterations": k,
        "converged": True,
    }


@eqx.filter_jit
def l1_value_and_slope(vector_field, params, guess, second, value, parameter):
    """(l1, dl1/dp2, Hopf point) at p2 = ``value``; ``guess`` a nearby located Hopf point."""

    def l1_of(v):
        h = hopf_point(vector_field, set_param(params, second, v), guess, parameter)
        return h.lyapunov_coefficient, h

    (l1, h), slope = jax.value_and_grad(l1_of, has_aux=True)(value)
    return l1, slope, h


def curve_options(**overrides) -> ContinuationOptions:
    """Continuation settings for fold curves: segments of 40 points, ds in the norm of z = (x0, T, λ, p2).

    Each segment is one call of the jitted continuation. No λ bounds: the p2 window is traced
    (see :func:`fold_curve`), so one compiled program serves all.

    **Arguments:**
    - ``overrides``: any field of :class:`~wingrock_jax.ContinuationOptions`
      (defaults ``ds=0.01``, ``ds_min=1e-6``, ``ds_max=0.05``, ``max_points=40``).

    **Returns:** the :class:`~wingrock_jax.ContinuationOptions`.
    """
    settings = dict(ds=0.01, ds_min=1e-6, ds_max=0.05, max_points=40)
    settings.update(overrides)
    return ContinuationOptions(**settings)


def fold_curve(
    fold: SpecialPoint,
    params,
    second: str,
    direction: int = -1,
    *,
    problem: PeriodicOrbitProblem,
    options: ContinuationOptions | None = None,
    bounds: tuple[float, float] | None = None,
    lam_window: tuple[float, float] | None = None,
    amplitude_stop: float | None = None,
    amplitude_scale: float = 1.0,
    amplitude_index: int | None = None,
    max_points: int = 600,
    hopf_guess: HopfPoint | Callable[[float], HopfPoint] | None = None,
    candidates: tuple[str, ...] | None = None,
) -> FoldCurve:
    """Continue a located fold of cycles in (λ, ``second``) from ``fold``, for any problem.

    **Arguments:**
    - ``fold``: a converged fold :class:`SpecialPoint` (``fold.z`` = (x0, T, λ)).
    - ``params``: the parameters of the branch the fold was found on (any pytree).
    - ``second``: the second parameter, any scalar leaf of ``params``.
    - ``direction``: +1 to start with p2 increasing, −1 decreasing.
    - ``problem``: the branch's shooting problem (its λ is the fold's parameter).
    - ``options``: :func:`curve_options` (its ``max_points`` is the segment length).
    - ``bounds``: the p2 window (default unbounded); the curve ends exactly on a bound it reaches.
    - ``lam_window``: the curve ends exactly on the edge of this λ window (branch units; default
      unbounded).
    - ``amplitude_stop``: stop when the fold cycle's amplitude falls below this (default 10 % of
      the fold's): the curve approaches a Bautin point, then located by :func:`bautin_point`.
    - ``amplitude_scale``: the amplitude is |x_k(0)| times this (a unit conversion).
    - ``amplitude_index``: the component k (default: the fold's largest component of x0).
    - ``max_points``: cap on the curve's points.
    - ``hopf_guess``: a Hopf point near the Bautin end, or a function p2 -> the Hopf point
      located at that p2 (without it a Bautin end is reported from the extrapolation only,
      ``"located": False``).
    - ``candidates``: the leaves one compiled program serves (``second`` among them, chosen by
      a traced index; default ``(second,)``).

    **Returns:** a :class:`FoldCurve`.

    **Raises:** ``ValueError`` for a ``direction`` other than ±1, a fold that is not converged,
    a ``second`` that is not a leaf of ``params``, or an ``amplitude_stop`` ≤ 0.
    """
    if direction not in (1, -1):
        raise ValueError(f"direction must be +1 or -1, got {direction!r}")
    if fold.z is None or fold.status != Status.CONVERGED.label:
        raise ValueError(f"fold must be a converged SpecialPoint, got status {fold.status!r}")
    check_param_name(params, second)
    index_k = int(np.argmax(np.abs(fold.z[: problem.n]))) if amplitude_index is None else int(amplitude_index)
    scale = float(amplitude_scale)
    window = lam_window or (-math.inf, math.inf)
    names = tuple(candidates or ())
    names = names if second in names else names + (second,)
    lo, hi = bounds if bounds is not None else (-math.inf, math.inf)
    amp_stop = 0.1 * abs(float(fold.z[index_k])) * scale if amplitude_stop is None else amplitude_stop
    if not amp_stop > 0:
        raise ValueError(f"amplitude_stop must be > 0, got {amplitude_stop}")
    options = options or curve_options()
    n = problem.n

    def amplitude(z):
        return abs(float(z[index_k])) * scale

    system = FoldCurveSystem(problem, names)
    index = jnp.asarray(names.index(second))
    limits = jnp.asarray([amp_stop, *window, lo, hi], dtype=jnp.float64)
    z = jnp.concatenate([jnp.asarray(fold.z, dtype=jnp.float64), jnp.asarray([float(get_param(params, second))])])
    d = jnp.zeros(n + 3).at[-1].set(float(direction))
    monitor, stop = _CurveMonitor(index_k, scale), _CurveStop(n)
    zs, ts, amps = [np.asarray(z)], [], []
    segments, status = 0, Status.MAX_POINTS
    cusps = []
    keys = ("lam", "period", "amplitude")
    while len(zs) < max_points:
        b, c = _bordering(system, z, params, index)
        args = (params, index, b, c, limits)
        raw = continuation(system, z, d, args, options, monitor, stop)
        segments += 1
        count = int(raw.count)
        seg_z, seg_t = np.asarray(raw.z[:count]), np.asarray(raw.tangent[:count])
        seg_amp = np.asarray(raw.monitor["amplitude"][:count])
        status = Status(int(raw.status))
        if not ts:
            ts.append(seg_t[0])
            amps.append(seg_amp[0])
        turn = np.nonzero(np.sign(seg_t[:-1, -1]) * np.sign(seg_t[1:, -1]) < 0)[0]
        # A turn onto a point below the amplitude stop is the shooting problem degenerating at
        # a Bautin point (zero amplitude), not a cusp: that end is classified below.
        turn = turn[seg_amp[turn + 1] >= amp_stop]
        if turn.size:
            k = int(turn[0])
            zc, tc, ok = _locate_cusp(system, args, seg_z[k], seg_t[k], seg_z[k + 1], seg_t[k + 1])
            zs.extend(seg_z[1 : k + 1])
            ts.extend(seg_t[1 : k + 1])
            amps.extend(seg_amp[1 : k + 1])
            zc = np.asarray(zc)
            cusps.append(
                {
                    second: float(zc[-1]),
                    keys[0]: float(zc[n + 1]),
                    keys[1]: float(zc[n]),
                    keys[2]: amplitude(zc),
                    "converged": bool(ok),
                }
            )
            zs.append(zc)
            ts.append(np.asarray(tc))
            amps.append(amplitude(zc))
            status = Status.USER_STOP
            break
        zs.extend(seg_z[1:])
        ts.extend(seg_t[1:])
        amps.extend(seg_amp[1:])
        if status != Status.MAX_POINTS or count < 2:
            break
        z, d = jnp.asarray(seg_z[-1]), jnp.asarray(seg_t[-1])
    zs, ts, amps = np.asarray(zs), np.asarray(ts), np.asarray(amps)
    if status == Status.USER_STOP and not cusps and amps[-1] >= amp_stop:
        zs[-1], ts[-1], amps[-1] = _pin_to_window(system, args, zs, ts, (lo, hi), window, n, amplitude)

    def locate_end(p2_ext):
        if hopf_guess is None:
            return {"located": False}
        guess = hopf_guess(p2_ext) if callable(hopf_guess) else hopf_guess
        b = bautin_point(problem.vector_field, params, problem.parameter, second, p2_ext, guess)
        return {**b, "lam": b["lam"] / problem.parameter_scale}

    end = _classify_end(locate_end, second, zs, amps, status, cusps, amp_stop, window, n, keys)
    return FoldCurve(
        second=second,
        lam=zs[:, n + 1],
        p2=zs[:, -1],
        period=zs[:, n],
        amplitude=amps,
        x0=zs[:, :n],
        tangent_p2=ts[:, -1],
        end=end,
        cusps=cusps,
        termination=status.message,
        segments=segments,
    )


def _pin_to_window(system, args, zs, ts, p2_window, lam_window, n, amplitude):
    """Replace the last point, just past the p2 or λ window, by the curve point on its edge."""
    a, b = zs[-2], zs[-1]
    for k, (low, high) in ((n + 2, p2_window), (n + 1, lam_window)):
        edge = low if b[k] < low else high if b[k] > high else None
        if edge is None:
            continue
        theta = (edge - a[k]) / (b[k] - a[k])
        row = jnp.zeros(n + 3).at[k].set(1.0)
        w, ok, t = _correct_on_curve(system, jnp.asarray(a + theta * (b - a)), row, jnp.asarray(float(edge)), args)
        if bool(ok):
            t = np.asarray(t) * np.sign(np.dot(np.asarray(t), ts[-1]))
            return np.asarray(w), t, amplitude(w)
    return zs[-1], ts[-1], amplitude(zs[-1])


def _classify_end(locate_end, second, zs, amps, status, cusps, amp_stop, window, n, keys):
    last = {second: float(zs[-1, -1]), keys[0]: float(zs[-1, n + 1]), keys[2]: float(amps[-1])}
    if cusps:
        return {"kind": "cusp", **cusps[0]}
    if status == Status.USER_STOP and amps[-1] < amp_stop:
        p2_ext = _extrapolate_to_zero_amplitude(zs[:, -1], amps)
        return {"kind": "bautin", **locate_end(p2_ext), "p2_extrapolated": p2_ext, "last_point": last}
    if status == Status.USER_STOP:
        on_lam_edge = min(abs(zs[-1, n + 1] - e) for e in window) < 1e-9
        return {"kind": "lam_bound" if on_lam_edge else "parameter_bound", **last}
    if status == Status.PARAMETER_BOUND:  # λ bounds given in the user's own options
        return {"kind": "parameter_bound", **last}
    return {"kind": "failed", "reason": status.message, **last}


__all__ = [
    "FoldCurve",
    "FoldCurveSystem",
    "bautin_point",
    "curve_options",
    "fold_curve",
    "l1_value_and_slope",
]
