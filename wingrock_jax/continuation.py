"""Pseudo-arclength continuation of ``G(z) = 0``, ``G: R^(m+1) -> R^m``, jitted end to end.

Generic: equilibria, periodic orbits and fold curves all use it; the last component of z is the
continuation parameter λ. One ``lax.while_loop`` fills a fixed-capacity, NaN-padded buffer, so a
whole branch is a pure function of its inputs and can be ``vmap``ped over parameter sets.

Per step: tangent predictor ``z + ds·t``; Newton corrector on ``[G(w); c·w − v] = 0`` with the
pseudo-arclength constraint (c = t, v = t·(z + ds·t)), or with λ pinned to the bound when the
predictor crosses one, so that a branch ends exactly on its parameter bound. A step is rejected
(and ds halved) when Newton fails, stops contracting, lands far from the predictor, changes a
component (period, amplitude) by too much, or the tangent turns by more than ``max_turn_deg``:
all guards against jumping to another branch. ds grows after
easy convergence and is clamped to [ds_min, ds_max].

The Newton corrector is written out here rather than taken from optimistix: the step control
needs the iteration count, a contraction test on every iteration, and the Jacobian at the
converged point for the next tangent. Its small solves are :func:`wingrock_jax.linalg.solve`
(no batched LAPACK call under ``vmap``: see that module).
"""

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import linalg
from .program_store import exportable
from .results import Status
from .validation import as_number


def _runtime(value):
    """A float setting as a NumPy float64 scalar: an array leaf, so jit traces it (a Python
    float would be static under ``eqx.filter_jit`` and recompile for every new value). Anything
    else is kept as given, for ``__check_init__`` to refuse by name."""
    if isinstance(value, (bool, str, bytes)) or np.ndim(value) != 0:
        return value
    try:
        return np.float64(value)
    except (TypeError, ValueError):
        return value


_RUNTIME_FIELDS = (
    "ds",
    "ds_min",
    "ds_max",
    "lam_min",
    "lam_max",
    "newton_tol",
    "grow",
    "shrink",
    "max_turn_deg",
    "max_corrector_ratio",
    "max_rel_change",
)


class ContinuationOptions(eqx.Module):
    """Step-size and termination settings, validated at construction.

    The float settings are runtime values (NumPy float64 leaves of this pytree: traced by
    ``jit``/``filter_jit``, so a new step size, parameter window or tolerance reuses the
    compiled program); the integer settings fix shapes or loop structure and are static.

    **Fields:** ``ds`` initial step, ``ds_min``/``ds_max`` clamps (units of the norm of z);
    ``max_points`` buffer capacity; ``max_attempts`` cap on all step attempts (default
    4·max_points); ``lam_min``/``lam_max`` parameter bounds (z units); ``newton_tol`` on the
    max-norm of the Newton update and the residual; ``newton_max_iter``; ``easy_iter``: at or
    below this many iterations ds grows by ``grow``, above ``hard_iter`` it shrinks by ``shrink``;
    ``max_turn_deg``: largest angle between consecutive tangents; ``max_corrector_ratio``: the
    corrected point must lie within this fraction of ds from the predictor; ``max_rel_change``:
    largest change of any component per step, relative to (|z_i| + 1) (periods, amplitudes).
    """

    ds: float = eqx.field(converter=_runtime, default=0.02)
    ds_min: float = eqx.field(converter=_runtime, default=1e-7)
    ds_max: float = eqx.field(converter=_runtime, default=0.1)
    max_points: int = eqx.field(static=True, default=400)
    max_attempts: int = eqx.field(static=True, default=0)
    lam_min: float = eqx.field(converter=_runtime, default=-jnp.inf)
    lam_max: float = eqx.field(converter=_runtime, default=jnp.inf)
    newton_tol: float = eqx.field(converter=_runtime, default=1e-10)
    newton_max_iter: int = eqx.field(static=True, default=8)
    easy_iter: int = eqx.field(static=True, default=3)
    hard_iter: int = eqx.field(static=True, default=5)
    grow: float = eqx.field(converter=_runtime, default=1.5)
    shrink: float = eqx.field(converter=_runtime, default=0.5)
    max_turn_deg: float = eqx.field(converter=_runtime, default=20.0)
    max_corrector_ratio: float = eqx.field(converter=_runtime, default=0.5)
    max_rel_change: float = eqx.field(converter=_runtime, default=0.25)

    def __check_init__(self):
        for name in _RUNTIME_FIELDS:
            value = getattr(self, name)
            if not isinstance(value, np.float64) or np.isnan(value):
                raise ValueError(f"{name} must be a real number, got {value!r}")
        for name in ("ds", "ds_min", "ds_max", "newton_tol"):
            if not as_number(name, getattr(self, name)) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if not self.ds_min <= self.ds <= self.ds_max:
            raise ValueError(f"ds must lie in [ds_min, ds_max] = [{self.ds_min:g}, {self.ds_max:g}], got {self.ds:g}")
        if int(self.max_points) < 2:
            raise ValueError(f"max_points must be >= 2, got {self.max_points}")
        if not float(self.lam_min) < float(self.lam_max):
            raise ValueError(f"lam_min must be < lam_max, got {self.lam_min} >= {self.lam_max}")
        if not 0.0 < float(self.max_turn_deg) < 90.0:
            raise ValueError(f"max_turn_deg must be in (0, 90), got {self.max_turn_deg}")
        if not 0.0 < float(self.shrink) < 1.0 <= float(self.grow):
            raise ValueError("shrink must be in (0, 1) and grow >= 1")
        for name in ("max_corrector_ratio", "max_rel_change"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")

    @property
    def attempts(self) -> int:
        return int(self.max_attempts) or 4 * int(self.max_points)


@exportable  # stored (exported) programs return it
class RawBranch(eqx.Module):
    """Fixed-capacity result of :func:`continuation` (arrays padded with NaN past ``count``).

    ``z``: (cap, m+1) points; ``tangent``: (cap, m+1) unit tangents; ``newton_iters``: (cap,);
    ``monitor``: pytree of (cap, ...) arrays from the user's monitor; ``count``: number of
    accepted points (the start included); ``status``: a :class:`Status` code; ``ds``: last step.
    """

    z: jax.Array
    tangent: jax.Array
    newton_iters: jax.Array
    monitor: object
    count: jax.Array
    status: jax.Array
    ds: jax.Array


def batched_zero(like):
    """A float 0 that ``vmap`` batches as it batches ``like`` (finite whatever ``like`` holds,
    and without a tangent). Loop carries started from it are batched from the first iteration,
    so the while loop's batching rule reaches its fixed point in one pass over its body instead
    of two, a saving that nested loops multiply."""
    return 0.0 * jax.lax.stop_gradient(jnp.nan_to_num(jnp.ravel(like)[0]))


def _batched_like(tree, zero):
    """Every leaf of ``tree`` plus ``zero`` (cast to the leaf's dtype): batched like ``zero``."""
    return jax.tree.map(lambda leaf: jnp.asarray(leaf) + zero.astype(jnp.asarray(leaf).dtype), tree)


def dense_bordered_solve(jac, row, rhs):
    """x with [jac; row] x = rhs, jac (m, m+1), row and rhs (m+1,): dense LU (:func:`linalg.solve`)."""
    return linalg.solve(jnp.concatenate([jac, row[None, :]], axis=0), rhs)


def bordered_tangent(jac, direction, solve=dense_bordered_solve):
    """Unit null vector t of ``jac`` (m, m+1) with t·direction > 0 (``solve`` as :func:`dense_bordered_solve`)."""
    t = solve(jac, direction, jnp.zeros(jac.shape[1]).at[-1].set(1.0))
    return t / jnp.linalg.norm(t)


def newton_corrector(residual, w0, row, value, args, tol, max_iter, solve=dense_bordered_solve):
    """Newton on ``[G(w); row·w − value] = 0`` from w0 (traceable).

    Returns ``(w, converged, iterations, finite, jac)``, ``jac`` = ∂G/∂z (m, m+1) at the last
    iterate before the final update (within the tolerance of the solution): callers use it for
    the tangent and the monitor at w, which saves one Jacobian (one compiled copy of the
    integrator's derivatives) per use. Stops as failed as soon as an update is not smaller than
    the previous one (the iterate is leaving the basin). ``solve(jac, row, rhs)`` solves the
    bordered system (:func:`dense_bordered_solve`, or a structured solver of the problem's).
    """

    def full(w):
        g = residual(w, args)
        return g, g

    def cond(state):
        _, _, _, k, done, failed = state
        return (~done) & (~failed) & (k < max_iter)

    def body(state):
        w, _, last_step, k, _, _ = state
        jac, g = jax.jacfwd(full, has_aux=True)(w)
        f = jnp.concatenate([g, (row @ w - value)[None]])
        dw = solve(jac, row, f)
        step = jnp.max(jnp.abs(dw))
        w_new = w - dw
        finite = jnp.all(jnp.isfinite(w_new))
        failed = (~finite) | ((k > 0) & (step > last_step))
        done = (step < tol) & (jnp.max(jnp.abs(f)) < 10.0 * tol + 1e3 * step)
        return w_new, jac, step, k + 1, done & finite, failed

    m = jax.eval_shape(residual, w0, args).shape[0]
    jac0 = jnp.full((m, w0.shape[0]), jnp.nan)
    zero = batched_zero(w0)
    init = (w0, *_batched_like((jac0, jnp.inf, 0, False, False), zero))
    w, jac, _, k, done, failed = jax.lax.while_loop(cond, body, init)
    finite = jnp.all(jnp.isfinite(w))
    return w, done & ~failed, k, finite, jac


class _LoopState(eqx.Module):
    z_buf: jax.Array
    t_buf: jax.Array
    it_buf: jax.Array
    mon_buf: object
    count: jax.Array
    z: jax.Array
    t: jax.Array
    ds: jax.Array
    status: jax.Array
    attempts: jax.Array
    args: object


def _no_monitor(z, jac, args):
    return ()


class Past(eqx.Module):
    """The accepted points before the one a stop tests: ``z`` (cap, m+1) and ``monitor`` (a
    pytree of (cap, ...)) buffers, NaN past ``count`` (the number of points accepted so far; the
    start is ``z[0]``, the previous point ``z[count - 1]``)."""

    z: jax.Array
    monitor: object
    count: jax.Array

    def previous(self, tree):
        """The previous accepted point's entry of a buffer pytree (``self.z``, ``self.monitor``)."""
        return jax.tree.map(lambda b: b[jnp.maximum(self.count - 1, 0)], tree)


def _never_stop(z, monitor, args, past):
    return jnp.asarray(False)


def _same_args(z, args):
    return args


@eqx.filter_jit
def continuation(
    residual: Callable,
    z0,
    direction,
    args,
    options: ContinuationOptions = ContinuationOptions(),
    monitor: Callable = _no_monitor,
    stop: Callable = _never_stop,
    update: Callable = _same_args,
    linear_solve: Callable = dense_bordered_solve,
    weights=None,
) -> RawBranch:
    """Trace the solution curve of ``residual(z, args) = 0`` from ``z0``.

    **Arguments:**
    - ``residual``: ``G(z, args) -> (m,)``, z of shape (m+1,), λ = z[-1].
    - ``z0``: a point on the curve (already corrected), shape (m+1,).
    - ``direction``: (m+1,) vector giving the sense of travel (the first tangent t satisfies
      t·direction > 0).
    - ``args``: pytree passed to ``residual`` (traced: vary it without recompiling, vmap over it).
    - ``options``: :class:`ContinuationOptions`.
    - ``monitor``: ``(z, jac, args) -> pytree`` stored at every accepted point (jac = ∂G/∂z).
    - ``stop``: ``(z, monitor, args, past) -> bool``, True ends the branch with ``USER_STOP``;
      or ``-> int``, a :class:`Status` code (``RUNNING`` to go on) that ends it with that reason;
      ``past``: the points accepted before z (:class:`Past`; the start is ``past.z[0]``), so a
      stop can ask for a condition over more than one point. Not called at the start.
    - ``update``: ``(z, args) -> args`` of the same structure, applied at every accepted point
      (the start included) before the next step: a reference that follows the branch, such as
      the reference orbit of an integral phase condition (the accepted z must still solve the updated
      residual).
    - ``linear_solve``: ``(jac, row, rhs) -> x`` with [jac; row] x = rhs, for the Newton steps
      and tangents (default :func:`dense_bordered_solve`; e.g. a multiple-shooting problem's
      block solver).
    - ``weights``: (m+1,) positive weights W of the step norm ‖v‖² = Σ W_i v_i² (traced), in
      which ds, the pseudo-arclength constraint, the tangent's length, the turning and the
      corrector-distance guards are measured, as AUTO-07p weighs the orbit, its period and
      the parameter in its pseudo-arclength equation; None: the Euclidean norm of z. The
      stored tangents are Euclidean unit vectors either way.

    **Returns:** a :class:`RawBranch`.
    """
    o = options
    z0 = jnp.asarray(z0, dtype=jnp.float64)
    if weights is None:  # the Euclidean norm, written as such (the same program as without weights)
        dual, norm = (lambda v: v), jnp.linalg.norm
    else:
        weights = jnp.asarray(weights, dtype=jnp.float64)

        def dual(v):
            return weights * v

        def norm(v):
            return jnp.sqrt(jnp.sum(weights * v * v))

    cap = int(o.max_points)
    cos_turn = jnp.cos(jnp.deg2rad(o.max_turn_deg))
    d0 = jnp.asarray(direction, dtype=jnp.float64)
    mon_shape = jax.eval_shape(monitor, z0, jax.eval_shape(jax.jacfwd(residual), z0, args), args)
    mon_buf = jax.tree.map(lambda leaf: jnp.full((cap,) + leaf.shape, jnp.nan, dtype=leaf.dtype), mon_shape)
    nan_buf = jnp.full((cap, z0.shape[0]), jnp.nan)
    # The first pass of the loop "steps" by ds = 0 from z0 along ``direction``: it corrects the
    # start, computes its tangent and monitor, and stores it as point 0, with the same code as
    # every later step (one copy of the corrector in the compiled program).
    zero = batched_zero(z0)
    state = _LoopState(
        z_buf=nan_buf,
        t_buf=nan_buf,
        it_buf=jnp.zeros(cap, dtype=jnp.int32),
        mon_buf=mon_buf,
        count=jnp.asarray(0),
        z=z0,
        t=d0 / norm(d0),
        ds=jnp.asarray(0.0),
        status=jnp.asarray(Status.RUNNING, dtype=jnp.int32),
        attempts=jnp.asarray(0),
        # Carried only when an update moves it (else a closed-over constant, as a fixed args is).
        args=() if update is _same_args else jax.tree.map(jnp.asarray, args),
    )
    state = _batched_like(state, zero)
    e_lam = jnp.zeros_like(z0).at[-1].set(1.0)

    def cond(s: _LoopState):
        return s.status == Status.RUNNING

    def current_args(s: _LoopState):
        return args if update is _same_args else s.args

    def next_args(s: _LoopState, w, accept):
        if update is _same_args:
            return s.args
        return jax.tree.map(lambda new, old: jnp.where(accept, new, old), update(w, s.args), s.args)

    def body(s: _LoopState):
        a = current_args(s)
        z_pred = s.z + s.ds * s.t
        lam_pred = z_pred[-1]
        past_max = lam_pred > o.lam_max
        past_min = lam_pred < o.lam_min
        at_bound = past_max | past_min
        bound = jnp.where(past_max, o.lam_max, o.lam_min)
        row = jnp.where(at_bound, e_lam, dual(s.t))
        value = jnp.where(at_bound, bound, dual(s.t) @ z_pred)
        w, converged, iters, finite, jac = newton_corrector(
            residual, z_pred, row, value, a, o.newton_tol, o.newton_max_iter, linear_solve
        )
        first = s.count == 0
        t_unit = bordered_tangent(jac, dual(s.t), linear_solve)
        t_new = t_unit if weights is None else t_unit / norm(t_unit)
        turn_ok = ((t_new @ dual(s.t)) > cos_turn) | first
        near_ok = (norm(w - z_pred) <= o.max_corrector_ratio * s.ds) | first
        change_ok = jnp.max(jnp.abs(w - s.z) / (jnp.abs(s.z) + 1.0)) <= o.max_rel_change
        accept = converged & turn_ok & near_ok & change_ok & jnp.all(jnp.isfinite(t_new))

        # Accepted step: store the point and adapt ds from the Newton effort.
        i = s.count
        mon = monitor(w, jac, a)
        factor = jnp.where(iters <= o.easy_iter, o.grow, jnp.where(iters > o.hard_iter, o.shrink, 1.0))
        ds_ok = jnp.where(first, o.ds, jnp.clip(s.ds * factor, o.ds_min, o.ds_max))
        count_ok = i + 1
        status_ok = jnp.where(at_bound, Status.PARAMETER_BOUND, Status.RUNNING)
        code = stop(w, mon, a, Past(s.z_buf, s.mon_buf, s.count))
        if code.dtype == jnp.bool_:
            code = jnp.where(code, Status.USER_STOP, Status.RUNNING)
        status_ok = jnp.where((code != Status.RUNNING) & ~first, code, status_ok)
        status_ok = jnp.where(count_ok >= cap, Status.MAX_POINTS, status_ok)

        # Rejected step: halve ds; give up below ds_min, saying why the last attempt failed.
        # (A start point that does not converge ends the branch at once: ds is 0 there.)
        ds_bad = s.ds * o.shrink
        reason = jnp.where(
            ~finite,
            Status.NON_FINITE,
            jnp.where(converged & ~turn_ok, Status.STEP_COLLAPSE_TURN, Status.STEP_COLLAPSE_NEWTON),
        )
        status_bad = jnp.where(ds_bad < o.ds_min, reason, Status.RUNNING)

        attempts = s.attempts + 1
        status = jnp.where(accept, status_ok, status_bad)
        status = jnp.where((status == Status.RUNNING) & (attempts >= o.attempts), Status.MAX_ATTEMPTS, status)
        idx = jnp.where(accept, i, cap)  # out-of-range index: the write is dropped
        return _LoopState(
            z_buf=s.z_buf.at[idx].set(w, mode="drop"),
            t_buf=s.t_buf.at[idx].set(t_unit, mode="drop"),
            it_buf=s.it_buf.at[idx].set(iters.astype(jnp.int32), mode="drop"),
            mon_buf=jax.tree.map(lambda b, m: b.at[idx].set(m, mode="drop"), s.mon_buf, mon),
            count=jnp.where(accept, count_ok, s.count),
            z=jnp.where(accept, w, s.z),
            t=jnp.where(accept, t_new, s.t),
            ds=jnp.where(accept, ds_ok, ds_bad),
            status=status.astype(jnp.int32),
            attempts=attempts,
            args=next_args(s, w, accept),
        )

    s = jax.lax.while_loop(cond, body, state)
    return RawBranch(
        z=s.z_buf,
        tangent=s.t_buf,
        newton_iters=s.it_buf,
        monitor=s.mon_buf,
        count=s.count,
        status=s.status,
        ds=s.ds,
    )
