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

The loop has two more modes, both through the same corrector call (one copy of the residual
and its Jacobian in a compiled program; only the bordering row changes). *Locating*: where a
test function of the caller's changes sign between the last stored point and the next, Illinois
steps in arclength along the last tangent (row c = t, v = t·z + s) move onto its zero, which is
stored as a point of the branch; the branch then goes on from it, as AUTO-07p's does.
*Finishing*: once the branch has ended, one more solve that the caller asks for (a row pinning
λ at a value found from the branch's special points, say).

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
    "locate_tol",
)


class ContinuationOptions(eqx.Module):
    """Step-size and termination settings, validated at construction.

    The float settings are runtime values (NumPy float64 leaves of this pytree: traced by
    ``jit``/``filter_jit``, so a new step size, parameter window or tolerance reuses the
    compiled program); the integer settings fix shapes or loop structure and are static.

    **Arguments:**
    - ``ds``: the initial step; ``ds_min``, ``ds_max``: its clamps (units of the step norm).
    - ``max_points``: buffer capacity (static); ``max_attempts``: cap on all step attempts
      (static; default 4·max_points).
    - ``lam_min``, ``lam_max``: parameter bounds (units of z's last component).
    - ``newton_tol``: on the max-norm of the Newton update and the residual;
      ``newton_max_iter`` (static).
    - ``easy_iter``, ``hard_iter`` (static): at or below ``easy_iter`` Newton iterations ds grows
      by ``grow``, above ``hard_iter`` it shrinks by ``shrink``.
    - ``max_turn_deg``: largest angle between consecutive tangents [deg].
    - ``max_corrector_ratio``: the corrected point must lie within this fraction of ds from the
      predictor.
    - ``max_rel_change``: largest change of any component per step, relative to (|z_i| + 1)
      (periods, amplitudes).
    - ``locate_tol``: a special point is located once the regula-falsi step in arclength is
      below this fraction of its bracket's length, or its test below this fraction of the test
      at the bracket's ends; ``locate_max_iter`` (static): steps allowed per bracket.

    **Raises:** ``ValueError`` (one line, naming the setting) for a value out of its range.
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
    locate_tol: float = eqx.field(converter=_runtime, default=1e-12)
    locate_max_iter: int = eqx.field(static=True, default=16)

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
        for name in ("max_corrector_ratio", "max_rel_change", "locate_tol"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")

    @property
    def attempts(self) -> int:
        return int(self.max_attempts) or 4 * int(self.max_points)


LOCATE_NEWTON_ITER = 30  # Newton iterations allowed for each location step
LOCATE_NEWTON_TOL = 1e-12  # the corrector's tolerance for them (and for a final solve)
LOCATE_FALLBACK = 1e-8  # a bracket's best iterate within this fraction of its test's scale is located
ORDINARY = -1  # RawBranch.special of a point that is no special point
START_ZERO = 1e-6  # a sign change whose zero lies this fraction of the first step from the start is the start's


def unlocated_code(test):
    """RawBranch.special of a point whose segment from the previous point holds a sign change
    of test ``test`` that could not be located (−2 − test)."""
    return -2 - test


def sign_changes(raw: "RawBranch", test: int):
    """How many sign changes of test ``test`` a branch had, located or not; traceable.

    **Arguments:** ``raw``: the branch; ``test``: the test's index.

    **Returns:** an integer scalar."""
    return jnp.sum((raw.special == test) | (raw.special == unlocated_code(test)))


@exportable  # stored (exported) programs return it
class RawBranch(eqx.Module):
    """Fixed-capacity result of :func:`continuation` (arrays padded with NaN past ``count``).

    **Attributes:**
    - ``z``: (cap, m+1) points; ``tangent``: (cap, m+1) unit tangents; ``newton_iters``: (cap,).
    - ``monitor``: pytree of (cap, ...) arrays from the caller's monitor.
    - ``count``: number of accepted points (the start included); ``status``: a :class:`Status`
      code; ``ds``: the last step.
    - ``special`` (cap,): :data:`ORDINARY`, k ≥ 0 where the point is the located zero of test k
      (:func:`continuation`'s ``tests``), or :func:`unlocated_code` (k) where test k changed
      sign on the segment from the previous point but was not located.
    - ``special_index`` (S,), ``special_jacobian`` (S, m, m+1): the first S located points'
      indices (−1: unused) and ∂G/∂z there (the corrector's last Jacobian: their IFT
      derivatives need no other).
    - ``final`` (m+1,), ``final_converged``: the solve that :func:`continuation`'s ``finish``
      asked for once the branch had ended (NaN and False without one).
    """

    z: jax.Array
    tangent: jax.Array
    newton_iters: jax.Array
    monitor: object
    count: jax.Array
    status: jax.Array
    ds: jax.Array
    special: jax.Array
    special_index: jax.Array
    special_jacobian: jax.Array
    final: jax.Array
    final_converged: jax.Array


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
    integrator's derivatives) per use. Stops as failed as soon as an update is larger than the
    previous one while the residual has not halved (the iterate is leaving the basin). ``solve(jac, row, rhs)`` solves the
    bordered system (:func:`dense_bordered_solve`, or a structured solver of the problem's).
    """

    def full(w):
        g = residual(w, args)
        return g, g

    def cond(state):
        *_, k, done, failed = state
        return (~done) & (~failed) & (k < max_iter)

    def body(state):
        w, _, last_step, last_size, k, _, _ = state
        jac, g = jax.jacfwd(full, has_aux=True)(w)
        f = jnp.concatenate([g, (row @ w - value)[None]])
        dw = solve(jac, row, f)
        step = jnp.max(jnp.abs(dw))
        size = jnp.max(jnp.abs(f))
        w_new = w - dw
        finite = jnp.all(jnp.isfinite(w_new))
        # Leaving the basin: the update grows while the residual does not halve. A growing
        # update alone is no sign: where the Jacobian varies fast (a long period, a stiff
        # flow) the second update of a converging solve can exceed the first while the
        # residual falls a hundredfold.
        failed = (~finite) | ((k > 0) & (step > last_step) & (size > 0.5 * last_size))
        done = (step < tol) & (size < 10.0 * tol + 1e3 * step)
        return w_new, jac, step, size, k + 1, done & finite, failed

    m = jax.eval_shape(residual, w0, args).shape[0]
    jac0 = jnp.full((m, w0.shape[0]), jnp.nan)
    zero = batched_zero(w0)
    init = (w0, *_batched_like((jac0, jnp.inf, jnp.inf, 0, False, False), zero))
    w, jac, _, _, k, done, failed = jax.lax.while_loop(cond, body, init)
    finite = jnp.all(jnp.isfinite(w))
    return w, done & ~failed, k, finite, jac


class _LoopState(eqx.Module):
    z_buf: jax.Array
    t_buf: jax.Array
    it_buf: jax.Array
    mon_buf: object
    sp_buf: jax.Array
    count: jax.Array
    z: jax.Array
    t: jax.Array
    ds: jax.Array
    status: jax.Array
    attempts: jax.Array
    args: object
    located: "_Locating"
    finishing: jax.Array
    ended: jax.Array
    final: jax.Array
    final_ok: jax.Array


class _Iterate(eqx.Module):
    """A corrected point with what storing it needs: ``w``, its Euclidean and step-norm unit
    tangents, Newton iterations, ∂G/∂z, all tests, the located test's value ``f``, the monitor."""

    w: jax.Array
    t_unit: jax.Array
    t_new: jax.Array
    iters: jax.Array
    jac: jax.Array
    f_all: jax.Array
    f: jax.Array
    mon: object


class _Locating(eqx.Module):
    """The location of a test function's zero in progress (the loop's second mode).

    ``f_prev`` (k,): the tests at the last stored point (at a located point, the located test's
    value on the far side, so that its zero is not bracketed again); ``active``: locating; ``test``:
    which; ``s0, f0`` the bracket end, ``s1, f1`` the latest iterate (arclength from the last
    stored point along its tangent, and the test's value); ``far`` (m+1,) the point past the
    zero that opened the bracket, ``f_far`` (k,) its tests, ``f_scale`` the larger |test| at the
    bracket's ends, ``s_far`` its arclength; ``iters``
    this bracket's steps, ``total`` all location steps; ``suppress`` (k,) tests not to bracket
    at the next point (a location failed), ``pending`` the code that point is stored with;
    ``best``: the iterate of smallest |test| in this bracket;
    ``jac`` (S, m, m+1), ``index`` (S,), ``found`` the located points' Jacobians, indices, number.
    """

    f_prev: jax.Array
    active: jax.Array
    test: jax.Array
    s0: jax.Array
    f0: jax.Array
    s1: jax.Array
    f1: jax.Array
    far: jax.Array
    f_far: jax.Array
    f_scale: jax.Array
    s_far: jax.Array
    iters: jax.Array
    total: jax.Array
    suppress: jax.Array
    pending: jax.Array
    best: "_Iterate"
    jac: jax.Array
    index: jax.Array
    found: jax.Array


def _no_monitor(z, jac, args):
    return ()


class Past(eqx.Module):
    """The accepted points before the one a stop tests: ``z`` (cap, m+1), ``monitor`` (a
    pytree of (cap, ...)) and ``special`` (cap,) (:attr:`RawBranch.special`) buffers, NaN past
    ``count`` (the number of points accepted so far; the start is ``z[0]``, the previous point
    ``z[count - 1]``)."""

    z: jax.Array
    monitor: object
    special: jax.Array
    count: jax.Array

    def previous(self, tree):
        """The previous accepted point's entry of a buffer pytree (``self.z``, ``self.monitor``)."""
        return jax.tree.map(lambda b: b[jnp.maximum(self.count - 1, 0)], tree)


def _never_stop(z, monitor, args, past):
    return jnp.asarray(False)


def _same_args(z, args):
    return args


def _no_tests(z, tangent, monitor, args):
    return jnp.zeros(0)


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
    tests: Callable = _no_tests,
    max_located: int = 8,
    finish: Callable | None = None,
    bound: Callable | None = None,
) -> RawBranch:
    """Trace the solution curve of ``residual(z, args) = 0`` from ``z0``, locating the zeros of
    its test functions on the way.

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
    - ``tests``: ``(z, tangent, monitor, args) -> (k,)`` test functions at a corrected point
      (``tangent`` its Euclidean unit tangent; NaN where a test is not defined there). When one
      changes sign between the last stored point and the next, that point is not stored: the
      next steps are regula-falsi (Illinois) steps in arclength along the last tangent onto the
      zero, each corrected by the same corrector (``[G(w); tᵀw − s] = 0``), and the zero is
      stored as a point of the branch (``RawBranch.special``), from which the branch goes on.
      A zero not located within ``options.locate_max_iter`` steps is recorded as unlocated on
      the segment of the point that bracketed it (which is then stored).
    - ``max_located``: how many located points keep their Jacobian (static).
    - ``finish``: ``(past, args) -> (z_guess, row, value)``, called once the branch has ended
      (``past`` the whole branch, a :class:`Past`): one more solve of ``[G(w); row·w − value] = 0``
      from z_guess by the same corrector (e.g. a point of the branch at a parameter value that
      depends on its special points), returned as ``RawBranch.final``; a NaN guess fails at once.
    - ``bound``: ``(z, args) -> (passed, row, value, code)``, a bound of the branch besides λ's
      (e.g. a period bound): where a step's predictor z passes it, the step is corrected onto
      ``row·w = value`` instead, as at λ's bounds, and the branch ends on it with the
      :class:`Status` ``code``; None: none.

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
    jac_shape = jax.eval_shape(jax.jacfwd(residual), z0, args)
    mon_shape = jax.eval_shape(monitor, z0, jac_shape, args)
    mon_buf = jax.tree.map(lambda leaf: jnp.full((cap,) + leaf.shape, jnp.nan, dtype=leaf.dtype), mon_shape)
    n_tests = jax.eval_shape(tests, z0, z0, mon_shape, args).shape[0]
    n_slots = int(max_located) if n_tests else 0
    nan_buf = jnp.full((cap, z0.shape[0]), jnp.nan)
    no_tests = jnp.full(n_tests, jnp.nan)
    # The first pass of the loop "steps" by ds = 0 from z0 along ``direction``: it corrects the
    # start, computes its tangent and monitor, and stores it as point 0, with the same code as
    # every later step (one copy of the corrector in the compiled program).
    zero = batched_zero(z0)
    state = _LoopState(
        z_buf=nan_buf,
        t_buf=nan_buf,
        it_buf=jnp.zeros(cap, dtype=jnp.int32),
        mon_buf=mon_buf,
        sp_buf=jnp.full(cap, ORDINARY, dtype=jnp.int32),
        count=jnp.asarray(0),
        z=z0,
        t=d0 / norm(d0),
        ds=jnp.asarray(0.0),
        status=jnp.asarray(Status.RUNNING, dtype=jnp.int32),
        attempts=jnp.asarray(0),
        # Carried only when an update moves it (else a closed-over constant, as a fixed args is).
        args=() if update is _same_args else jax.tree.map(jnp.asarray, args),
        located=_Locating(
            f_prev=no_tests,
            active=jnp.asarray(False),
            test=jnp.asarray(0),
            s0=jnp.asarray(0.0),
            f0=jnp.asarray(0.0),
            s1=jnp.asarray(0.0),
            f1=jnp.asarray(0.0),
            far=jnp.zeros_like(z0),
            f_far=no_tests,
            f_scale=jnp.asarray(0.0),
            s_far=jnp.asarray(0.0),
            iters=jnp.asarray(0),
            total=jnp.asarray(0),
            suppress=jnp.zeros(n_tests, dtype=bool),
            pending=jnp.asarray(ORDINARY, dtype=jnp.int32),
            best=_Iterate(
                w=jnp.full_like(z0, jnp.nan),
                t_unit=jnp.full_like(z0, jnp.nan),
                t_new=jnp.full_like(z0, jnp.nan),
                iters=jnp.asarray(0),
                jac=jnp.full(jac_shape.shape, jnp.nan),
                f_all=no_tests,
                f=jnp.asarray(jnp.inf),
                mon=jax.tree.map(lambda leaf: jnp.full(leaf.shape, jnp.nan, dtype=leaf.dtype), mon_shape),
            ),
            jac=jnp.full((n_slots,) + jac_shape.shape, jnp.nan),
            index=jnp.full(n_slots, -1, dtype=jnp.int32),
            found=jnp.asarray(0),
        ),
        finishing=jnp.asarray(False),
        ended=jnp.asarray(Status.RUNNING, dtype=jnp.int32),
        final=jnp.full_like(z0, jnp.nan),
        final_ok=jnp.asarray(False),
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
        a, loc = current_args(s), s.located
        locating = loc.active
        # The predictor: a tangent step, or (locating) the regula-falsi arclength s_try on the
        # chord from the last stored point to the far point, at that arclength.
        s_try = loc.s1 - loc.f1 * (loc.s1 - loc.s0) / (loc.f1 - loc.f0)
        s_try = jnp.where(jnp.isfinite(s_try), s_try, 0.5 * (loc.s0 + loc.s1))
        z_chord = s.z + (s_try / loc.s_far) * (loc.far - s.z)
        z_pred = jnp.where(locating, z_chord, s.z + s.ds * s.t)
        lam_pred = z_pred[-1]
        past_max = (lam_pred > o.lam_max) & ~locating
        past_min = (lam_pred < o.lam_min) & ~locating
        at_bound = past_max | past_min
        lam_bound = jnp.where(past_max, o.lam_max, o.lam_min)
        # A step past a bound is corrected onto the bound. Its corrected point may lie near the
        # predictor, or near the tangent step cut where it meets the bound, within that
        # fraction of ds (so that a bound nearer than ds_min is reached: the uncut predictor
        # can lie farther than ds_max / 2 beyond it).
        reach = jnp.where(at_bound, (lam_bound - s.z[-1]) / (lam_pred - s.z[-1]), 1.0)
        z_cut = jnp.where(at_bound, s.z + reach * (z_pred - s.z), z_pred)
        row = jnp.where(at_bound, e_lam, dual(s.t))
        value = jnp.where(at_bound, lam_bound, jnp.where(locating, dual(s.t) @ s.z + s_try, dual(s.t) @ z_pred))
        other_bound = jnp.asarray(False)
        if bound is not None:  # the other bound, hit exactly where the step passes it (not at the start)
            passed, b_row, b_value, b_code = bound(z_pred, a)
            other_bound = passed & ~locating & ~at_bound & (s.count > 0)
            row = jnp.where(other_bound, b_row, row)
            value = jnp.where(other_bound, b_value, value)
        if finish is not None:  # the branch has ended: the one solve it asks for
            f_guess, f_row, f_value = finish(Past(s.z_buf, s.mon_buf, s.sp_buf, s.count), a)
            z_pred = jnp.where(s.finishing, f_guess, z_pred)
            row = jnp.where(s.finishing, f_row, row)
            value = jnp.where(s.finishing, f_value, value)
        # Locating (or finishing), Newton may take more iterations: at a branch point the
        # bordered matrix itself is singular, and Newton converges there only linearly.
        # Their tolerance is tighter too: the tests are computed from the Jacobian of the
        # iterate before the last update, as the tangent is.
        slow = locating | s.finishing
        max_iter = jnp.where(slow, jnp.maximum(o.newton_max_iter, LOCATE_NEWTON_ITER), o.newton_max_iter)
        tol = jnp.where(slow, jnp.minimum(o.newton_tol, LOCATE_NEWTON_TOL), o.newton_tol)
        w, converged, iters, finite, jac = newton_corrector(
            residual, z_pred, row, value, a, tol, max_iter, linear_solve
        )
        first = s.count == 0
        t_unit = bordered_tangent(jac, dual(s.t), linear_solve)
        t_new = t_unit if weights is None else t_unit / norm(t_unit)
        turn_ok = ((t_new @ dual(s.t)) > cos_turn) | first
        near_ok = (norm(w - z_pred) <= o.max_corrector_ratio * s.ds) | first
        near_cut = norm(w - z_cut) <= o.max_corrector_ratio * jnp.maximum(reach * s.ds, o.ds_min)
        near_ok = near_ok | (at_bound & (reach > 0) & near_cut)  # the bound ahead, not behind
        change_ok = jnp.max(jnp.abs(w - s.z) / (jnp.abs(s.z) + 1.0)) <= o.max_rel_change
        t_ok = jnp.all(jnp.isfinite(t_new))
        accept_step = converged & turn_ok & near_ok & change_ok & t_ok
        i = s.count
        mon = monitor(w, jac, a)
        f_all = jnp.asarray(tests(w, t_unit, mon, a), dtype=jnp.float64)

        # Location: one Illinois step on the bracket; located once the step is small.
        f = f_all[loc.test] if n_tests else jnp.asarray(0.0)
        loc_ok = converged & t_ok & jnp.isfinite(f)
        crossed = f * loc.f1 < 0
        small_step = jnp.abs(s_try - loc.s1) <= o.locate_tol * jnp.abs(loc.s_far)
        located = loc_ok & (small_step | (jnp.abs(f) <= o.locate_tol * loc.f_scale))
        give_up = ~located & (~loc_ok | (loc.iters + 1 >= o.locate_max_iter))
        # The best iterate so far (smallest |test|) is kept: where the corrector fails next to
        # the zero (at a branch point its own matrix is singular) or the steps run out, a best
        # iterate within LOCATE_FALLBACK of the bracket's scale is the located point.
        better = locating & loc_ok & (jnp.abs(f) < jnp.abs(loc.best.f))
        use_best = locating & give_up & (jnp.abs(loc.best.f) <= LOCATE_FALLBACK * loc.f_scale)
        current = _Iterate(w, t_unit, t_new, iters, jac, f_all, f, mon)
        best = jax.tree.map(lambda c, b: jnp.where(better, c, b), current, loc.best)
        chosen = jax.tree.map(lambda c, b: jnp.where(use_best, b, c), current, loc.best)
        w, t_unit, t_new, iters = chosen.w, chosen.t_unit, chosen.t_new, chosen.iters
        jac, f_all, f, mon = chosen.jac, chosen.f_all, chosen.f, chosen.mon
        located, give_up = located | use_best, give_up & ~use_best

        # A point that would be stored (an accepted step, or a located zero) opens a bracket
        # where a test other than the one just located changed sign since the last stored point.
        would_store = jnp.where(locating, located, accept_step) & ~s.finishing
        just_located = jax.nn.one_hot(loc.test, n_tests, dtype=bool) & locating
        signs_differ = jnp.sign(f_all) * jnp.sign(loc.f_prev) < 0
        opens = jnp.isfinite(f_all) & jnp.isfinite(loc.f_prev) & signs_differ & ~loc.suppress & ~just_located
        opens = opens & would_store & ~first
        # A zero at the start itself (a restart from a located special point, whose test is
        # zero there to round-off, of either sign) is no new bracket: the start is that point.
        at_start = (s.count == 1) & (jnp.abs(loc.f_prev) <= START_ZERO * jnp.abs(loc.f_prev - f_all))
        opens = opens & ~at_start
        opening = jnp.any(opens)
        theta = jnp.where(opens, loc.f_prev / (loc.f_prev - f_all), jnp.inf)
        new_test = jnp.argmin(theta) if n_tests else jnp.asarray(0)
        store = would_store & ~opening
        store_located = store & locating

        # A stored point: its buffers, the step size from the Newton effort, the stop tests.
        factor = jnp.where(iters <= o.easy_iter, o.grow, jnp.where(iters > o.hard_iter, o.shrink, 1.0))
        ds_ok = jnp.where(first, o.ds, jnp.where(locating, s.ds, jnp.clip(s.ds * factor, o.ds_min, o.ds_max)))
        count_ok = i + 1
        status_ok = jnp.where(at_bound, Status.PARAMETER_BOUND, Status.RUNNING)
        if bound is not None:
            status_ok = jnp.where(other_bound, b_code, status_ok)
        code = stop(w, mon, a, Past(s.z_buf, s.mon_buf, s.sp_buf, s.count))
        if code.dtype == jnp.bool_:
            code = jnp.where(code, Status.USER_STOP, Status.RUNNING)
        status_ok = jnp.where((code != Status.RUNNING) & ~first, code, status_ok)
        status_ok = jnp.where(count_ok >= cap, Status.MAX_POINTS, status_ok)
        special = jnp.where(store_located, loc.test, loc.pending).astype(jnp.int32)

        # A rejected step (not while locating): halve ds; give up below ds_min, saying why the
        # last attempt failed. (A start point that does not converge ends the branch at once.)
        ds_bad = s.ds * o.shrink
        reason = jnp.where(
            ~finite,
            Status.NON_FINITE,
            jnp.where(converged & ~turn_ok, Status.STEP_COLLAPSE_TURN, Status.STEP_COLLAPSE_NEWTON),
        )
        status_bad = jnp.where(ds_bad < o.ds_min, reason, Status.RUNNING)
        rejected = ~locating & ~accept_step & ~s.finishing

        attempts = s.attempts + jnp.where(locating, 0, 1)
        total = loc.total + jnp.where(locating, 1, 0)
        status = jnp.where(store, status_ok, jnp.where(rejected, status_bad, Status.RUNNING))
        over = (attempts >= o.attempts) | (total >= o.attempts)
        status = jnp.where((status == Status.RUNNING) & over, Status.MAX_ATTEMPTS, status)
        # An ending branch with a ``finish`` runs once more, for that solve, and then ends.
        ending = (status != Status.RUNNING) & ~s.finishing & (finish is not None)
        ended = jnp.where(ending, status, s.ended)
        status = jnp.where(s.finishing, s.ended, jnp.where(ending, Status.RUNNING, status))
        idx = jnp.where(store, i, cap)  # out-of-range index: the write is dropped
        slot = jnp.where(store_located, loc.found, n_slots)
        # The next mode: a new bracket [last stored point, w]; the same bracket narrowed; or none.
        go_on = locating & ~located & ~give_up
        f_new = f_all[new_test] if n_tests else jnp.asarray(0.0)
        f_prev_new = jnp.where(just_located, loc.f_far, f_all)
        nxt = _Locating(
            f_prev=jnp.where(store, f_prev_new, loc.f_prev),
            active=opening | go_on,
            test=jnp.where(opening, new_test, loc.test),
            s0=jnp.where(opening, 0.0, jnp.where(crossed, loc.s1, loc.s0)),
            f0=jnp.where(opening, loc.f_prev[new_test] if n_tests else 0.0, jnp.where(crossed, loc.f1, 0.5 * loc.f0)),
            s1=jnp.where(opening, dual(s.t) @ (w - s.z), s_try),
            f1=jnp.where(opening, f_new, f),
            far=jnp.where(opening, w, loc.far),
            f_far=jnp.where(opening, f_all, loc.f_far),
            f_scale=jnp.where(opening, jnp.maximum(jnp.abs(f_new), jnp.abs(loc.f_prev[new_test])), loc.f_scale)
            if n_tests
            else loc.f_scale,
            s_far=jnp.where(opening, dual(s.t) @ (w - s.z), loc.s_far),
            iters=jnp.where(opening, 0, loc.iters + 1),
            total=total,
            suppress=jnp.where(store & ~locating, False, loc.suppress | (just_located & give_up)),
            pending=jnp.where(
                store & ~locating, ORDINARY, jnp.where(locating & give_up, unlocated_code(loc.test), loc.pending)
            ).astype(jnp.int32),
            best=eqx.tree_at(lambda b: b.f, best, jnp.where(opening, jnp.inf, best.f)),
            jac=loc.jac.at[slot].set(jac, mode="drop") if n_slots else loc.jac,
            index=loc.index.at[slot].set(i.astype(jnp.int32), mode="drop") if n_slots else loc.index,
            found=loc.found + jnp.where(store_located, 1, 0),
        )
        return _LoopState(
            z_buf=s.z_buf.at[idx].set(w, mode="drop"),
            t_buf=s.t_buf.at[idx].set(t_unit, mode="drop"),
            it_buf=s.it_buf.at[idx].set(iters.astype(jnp.int32), mode="drop"),
            mon_buf=jax.tree.map(lambda b, m: b.at[idx].set(m, mode="drop"), s.mon_buf, mon),
            sp_buf=s.sp_buf.at[idx].set(special, mode="drop"),
            count=jnp.where(store, count_ok, s.count),
            z=jnp.where(store, w, s.z),
            t=jnp.where(store, t_new, s.t),
            ds=jnp.where(store, ds_ok, jnp.where(rejected, ds_bad, s.ds)),
            status=status.astype(jnp.int32),
            attempts=attempts,
            args=next_args(s, w, store),
            located=nxt,
            finishing=ending,
            ended=ended.astype(jnp.int32),
            final=jnp.where(s.finishing, w, s.final),
            final_ok=jnp.where(s.finishing, converged & finite, s.final_ok),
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
        special=s.sp_buf,
        special_index=s.located.index,
        special_jacobian=s.located.jac,
        final=s.final,
        final_converged=s.final_ok,
    )
