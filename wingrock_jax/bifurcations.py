"""Detect and locate bifurcations of periodic orbits (and folds of equilibria) along a branch.

Detection brackets sign changes of test functions stored at every point: the λ-component of the
tangent (fold, LPC), det(M + I) (period doubling, a multiplier through −1), Π(μ_i μ_j − 1)
over nontrivial multipliers (torus / Neimark–Sacker, a complex pair through the unit circle)
and, on branches whose monitor stores it (:mod:`wingrock_jax.branch_points`), the determinant
of the corrector's bordered matrix [∂G/∂z; tᵀ] (branch point of cycles, where ∂G/∂z loses rank).

Location is one function, :func:`locate`, for every kind, from a point or on a bracketing
segment of the branch. The located point is the root of a square extended system
``[G(z); g(z)] = 0``; for folds and period doublings g is the minimally augmented test function,
the last component of the solution of the bordered system

    [[A, b], [cᵀ, 0]] [v; g] = [0; 1],     A = ∂G/∂u (fold)  or  M + I (period doubling),

which vanishes exactly where A is singular (b, c: singular vectors of A at the guess; at the
root g's derivative does not depend on them, so holding them constant is exact). From a point,
Newton solves that system (:func:`wingrock_jax.roots.newton`); on a segment, regula falsi on the
test function along the branch reaches the same point with first derivatives only (much cheaper
to trace and compile, also under vmap: the branch programs use it). Either way the point is
differentiable in the parameters by the implicit function theorem on the extended system
(:mod:`wingrock_jax.roots`), whose second derivatives are traced only when it is differentiated.
A branch point is located on its segment alone and carries no derivative: its extended system
is singular there (∂G/∂z has a two-dimensional null space).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import linalg
from .continuation import bordered_tangent, newton_corrector
from .program_store import exportable
from .results import MESSAGES, Status
from .roots import Solution, implicit_root, newton
from .shooting import PeriodicOrbitProblem, floquet_multipliers, period_doubling_test, torus_test
from .validation import positive_number

KINDS = ("fold", "period_doubling", "torus", "branch_point")
# kinds whose extended system is regular at the point (an IFT derivative); every cycle monitor
# records their tests (a branch point's needs the monitor's "bp_vector")
REGULAR_KINDS = KINDS[:3]


class SlotKind(eqx.Module):
    """The kind of a special-point slot as a traced value: ``position`` (an index into the
    static ``kinds``), so that one compiled locator serves slots of every kind in ``kinds``
    (:func:`special_slots`) and computes only those kinds' tests."""

    position: jax.Array
    kinds: tuple = eqx.field(static=True)


def kinds_of(raw) -> tuple:
    """The special-point kinds a branch's monitor records (REGULAR_KINDS, and "branch_point" when
    the monitor stores its vector), in KINDS order."""
    return REGULAR_KINDS + (("branch_point",) if "bp_vector" in raw.monitor else ())


def _bordered_g(a, b, c):
    m = a.shape[0]
    big = jnp.zeros((m + 1, m + 1)).at[:m, :m].set(a).at[:m, m].set(b).at[m, :m].set(c)
    return jnp.linalg.solve(big, jnp.zeros(m + 1).at[m].set(1.0))[m]


def _fold_matrix(problem, z, params):
    n1 = z.shape[0] - 1
    return jax.jacfwd(lambda u: problem.residual(jnp.concatenate([u, z[n1:]]), params))(z[:n1])


def _pd_matrix(problem, z, params):
    return problem.monodromy(z, params) + jnp.eye(problem.n)


def _test_value(kind, problem, z, params, b, c):
    if kind == "fold":
        return _bordered_g(_fold_matrix(problem, z, params), b, c)
    if kind == "period_doubling":
        return _bordered_g(_pd_matrix(problem, z, params), b, c)
    return torus_test(floquet_multipliers(problem.monodromy(z, params)))


def extended_system(kind: str, problem: PeriodicOrbitProblem, z, params, b, c):
    """The square extended system [G(z); g(z)] of ``kind`` at z (n + 2,), shape (n + 2,), with
    the bordering vectors (b, c) of :func:`bordering_vectors`: the located point is its root."""
    g = _test_value(kind, problem, z, params, b, c)
    return jnp.concatenate([problem.residual(z, params), g[None]])


def _system(z, args):
    kind, problem, params, b, c = args
    return extended_system(kind, problem, z, params, b, c)


def _system_at(z, args):
    """:func:`_system` with the bordering vectors of the point ``z_ref`` (held constant); ``kind``
    a regular kind's name or a :class:`SlotKind` over regular kinds (the system of that kind)."""
    kind, problem, params, z_ref = args
    if isinstance(kind, SlotKind):
        branches = [lambda z, k=k: _system_at(z, (k, problem, params, z_ref)) for k in kind.kinds]
        return jax.lax.switch(kind.position, branches, z)
    b, c = jax.lax.stop_gradient(bordering_vectors(kind, problem, z_ref, params))
    return extended_system(kind, problem, z, params, b, c)


def bordering_vectors(kind: str, problem: PeriodicOrbitProblem, z, params):
    """(b, c): left/right singular vectors of the smallest singular value at z (or zeros)."""
    if kind == "torus":
        m = problem.n + 1
        return jnp.zeros(m), jnp.zeros(m)
    a = _fold_matrix(problem, z, params) if kind == "fold" else _pd_matrix(problem, z, params)
    u, _, vt = jnp.linalg.svd(a)
    return u[:, -1], vt[-1]


def _moved(problem, z, z_guess, max_move):
    """Whether z is another root than the guess's point: the point's identity by continuity is
    its orbit's size ‖x0‖ (invariant under a symmetry x -> -x, which moves the phase point by
    half a period) and its period, each allowed to change by at most ``max_move`` (relative)."""
    n = problem.n
    size, size0 = jnp.linalg.norm(z[:n]), jnp.linalg.norm(z_guess[:n])
    move = jnp.maximum(jnp.abs(size - size0) / size0, jnp.abs(z[n] - z_guess[n]) / jnp.abs(z_guess[n]))
    return move > max_move


def locate(
    kind,
    problem: PeriodicOrbitProblem,
    z_guess,
    params,
    *,
    segment=None,
    max_move: float | None = None,
    tol: float = 1e-12,
    max_steps: int = 40,
    throw: bool = False,
) -> Solution:
    """Locate a special point of ``kind`` (fold, period doubling, torus; branch point on a
    segment only) near ``z_guess`` (n + 2,), or on the branch segment from ``z_guess`` given by
    ``segment``. On a segment ``kind`` may be a :class:`SlotKind` (a traced choice among kinds),
    so that one compiled locator serves slots of every kind (:func:`special_slots`).

    **Arguments:**
    - ``problem``: the branch's problem (a shooting problem; for folds any problem with a
      ``residual``, e.g. an equilibrium problem).
    - ``params``: parameter pytree; every float leaf may be traced and differentiated.
    - ``segment``: ``(t_a, z_b, f_a)``: the unit tangent at z_guess = z_a, the next branch point
      and the test function's value at z_a (for a fold t_a's λ-component), whose sign changes
      before z_b (:func:`_zero_on_segment`); without it, Newton on the extended system from
      z_guess (which, like the bordering vectors, carries no derivative).
    - ``max_move``: if given, a converged point whose orbit's size or period differs from the
      guess's by more than this (relative) is another root: result ``Status.MOVED`` (a Newton
      solve can land on another fold family where the guess's no longer exists). A positive
      finite number (one-line ``ValueError`` otherwise: NaN would accept any root).
    - ``tol``, ``max_steps``: on the Newton update (or the segment's arclength step) and its
      iterations; ``throw``: raise (also under ``jit``) with the result's message instead.

    **Returns:** a :class:`~wingrock_jax.roots.Solution`: ``value`` z (n + 2,), ``result``
    (``Status.CONVERGED``, ``MAX_STEPS``, ``SOLVE_NON_FINITE`` or ``MOVED``), ``iterations``,
    ``residual`` (max|[G; g]| from a point, |test function| on a segment) and ``jacobian``
    ∂G/∂z (n + 1, n + 2) at the last iterate (within ``tol`` of z). ``value`` is differentiable
    in ``params`` (IFT); traceable under ``jit``/``vmap``/``shard_map``.
    """
    if isinstance(kind, str) and kind not in KINDS:
        raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
    if not isinstance(kind, str) and segment is None:
        raise ValueError("a traced kind code needs a segment (from a point, Newton's system is the kind's own)")
    if max_move is not None:
        max_move = positive_number("max_move", max_move)
    z_guess = jax.lax.stop_gradient(jnp.asarray(z_guess, dtype=jnp.float64))
    if segment is None:
        b, c = jax.lax.stop_gradient(bordering_vectors(kind, problem, z_guess, params))
        sol = newton(_system, z_guess, (kind, problem, params, b, c), tol=tol, max_steps=max_steps)
        sol = eqx.tree_at(lambda s: s.jacobian, sol, sol.jacobian[:-1])
    else:
        t_a, z_b, f_a = jax.lax.stop_gradient(segment)
        w, ok, f_abs, jac, k = _zero_on_segment(
            problem, jax.lax.stop_gradient(params), z_guess, t_a, z_b, kind, f_a, tol=tol, max_iter=max_steps
        )
        finite = jnp.all(jnp.isfinite(w))
        result = jnp.where(ok, Status.CONVERGED, jnp.where(finite, Status.MAX_STEPS, Status.SOLVE_NON_FINITE))
        sol = Solution(_with_derivative(kind, problem, params, w), result.astype(jnp.int32), k, f_abs, jac)
    if max_move is not None:
        moved = (sol.result == Status.CONVERGED) & _moved(problem, sol.value, z_guess, max_move)
        sol = eqx.tree_at(lambda s: s.result, sol, jnp.where(moved, Status.MOVED, sol.result).astype(jnp.int32))
    if throw:
        value = eqx.branched_error_if(sol.value, sol.result != Status.CONVERGED, sol.result, MESSAGES)
        sol = eqx.tree_at(lambda s: s.value, sol, value)
    return sol


locate_jit = eqx.filter_jit(locate)


def _with_derivative(kind, problem, params, w):
    """The located point w with its IFT derivative in ``params`` where its kind has one (a
    branch point has none: w as it is)."""
    if isinstance(kind, str):
        return w if kind == "branch_point" else implicit_root(_system_at, w, (kind, problem, params, w))
    regular = tuple(k for k in kind.kinds if k in REGULAR_KINDS)
    if len(regular) == len(kind.kinds):
        return implicit_root(_system_at, w, (kind, problem, params, w))
    # branch-point slots (the last kind) keep w; the others take their regular system's root
    position = jnp.minimum(kind.position, len(regular) - 1)
    value = implicit_root(_system_at, w, (SlotKind(position, regular), problem, params, w))
    return jnp.where(kind.position < len(regular), value, w)


def segment_test(kind, problem: PeriodicOrbitProblem, jac, row):
    """The test function of ``kind`` at a point of the branch from ∂G/∂z there (n + 1, n + 2):
    the λ-component of the unit tangent (fold; ``row`` orients it), det(M + I) (period
    doubling), Π(μ_i μ_j − 1) (torus), M the monodromy matrix (first derivatives only), or
    det([∂G/∂z; rowᵀ]) over the product of its rows' norms (branch point: Hadamard's bound, so
    it lies in [−1, 1] with any number of shooting segments; :func:`~wingrock_jax.branch_points.
    branch_point_vector` stores the same scale). ``kind``: a name, or a :class:`SlotKind`."""
    if isinstance(kind, SlotKind):  # a traced choice: every test of its kinds, the one picked
        return jnp.stack([segment_test(k, problem, jac, row) for k in kind.kinds])[kind.position]
    if kind == "fold":
        return bordered_tangent(jac, row)[-1]
    if kind == "branch_point":
        return linalg.scaled_det(jnp.concatenate([jac, row[None, :]], axis=0))
    monodromy = problem.monodromy_from_jacobian(jac)
    if kind == "period_doubling":
        return period_doubling_test(monodromy)
    return torus_test(floquet_multipliers(monodromy))


def _zero_on_segment(
    problem: PeriodicOrbitProblem, params, z_a, t_a, z_b, kind, f_a, *, tol: float = 1e-12, max_iter: int = 40
):
    """The special point of ``kind`` (fold, period doubling, torus, branch point; or a
    :class:`SlotKind`) on the branch between consecutive points z_a and z_b; traceable.

    The branch is parametrised by pseudo-arclength s along the unit tangent ``t_a`` at z_a:
    z(s) solves ``G(z) = 0, t_a·(z − z_a) = s`` (Newton), and the point is the zero of the test
    function (:func:`segment_test`) at z(s), found by regula falsi (Illinois) on
    s ∈ [0, t_a·(z_b − z_a)]: the point is confirmed by its test function, located. A fold
    solves the fold system [G(z) = 0, t_λ(z) = 0]; it is the same point as
    :func:`locate`'s minimally augmented system (the fold matrix ∂G/∂(x0, T) is singular exactly
    where the tangent has no λ-component; ``tests/test_normal_forms.py`` checks they agree),
    reached with first derivatives only (likewise period doublings and torus points). That
    traces and compiles several times faster than Newton on the augmented system, whose Jacobian
    needs second-order forward derivatives through the integrator. Not differentiable: :func:`locate` gives the point its
    derivative.

    **Arguments:** ``z_a`` (n + 2,), ``t_a`` (n + 2,) unit tangent at z_a; ``z_b`` (n + 2,);
    ``kind``; ``f_a`` the test function's value at z_a (for a fold t_a's λ-component), whose
    sign changes before z_b; ``tol`` on |Δs| and the Newton updates.

    **Returns:** ``(z (n + 2,), converged, |test| at z, ∂G/∂z (n + 1, n + 2) at z, iterations)``
    (the Jacobian of the last Newton iterate, within ``tol`` of z).
    """
    base = t_a @ z_a
    s_b = t_a @ (z_b - z_a)
    zero = 0.0 * s_b  # batched like the inputs: the loop's batching is then fixed at once
    # (s0, f0): bracket end; (s1, f1): latest iterate. The first pass evaluates z_b (s = s_b).
    jac0 = jnp.full((z_a.shape[0] - 1, z_a.shape[0]), jnp.nan) + zero
    f_a = f_a + zero
    init = (zero, f_a, zero, f_a, z_b, jac0, zero == 0, zero.astype(jnp.int32), zero + jnp.inf)

    def cond(c):
        _, _, _, f1, _, _, ok, k, step = c
        going = ok & jnp.isfinite(f1) & (jnp.abs(step) > tol) & (f1 != 0) & (k < max_iter)
        return (k == 0) | going

    def body(c):
        s0, f0, s1, f1, w, _, _, k, _ = c
        first = k == 0
        s = jnp.where(first, s_b, s1 - f1 * (s1 - s0) / (f1 - f0))
        w_new, f, ok, jac = _point_and_jacobian(
            problem, params, jnp.where(first, z_b, w + (s - s1) * t_a), t_a, base + s, tol, kind
        )
        crossed = f * f1 < 0
        s0, f0 = jnp.where(crossed, s1, s0), jnp.where(crossed, f1, 0.5 * f0)  # Illinois
        return s0, f0, s, f, w_new, jac, ok, k + 1, jnp.where(first, jnp.inf, s - s1)

    _, _, _, f, w, jac, ok, k, step = jax.lax.while_loop(cond, body, init)
    converged = ok & jnp.all(jnp.isfinite(w)) & ((jnp.abs(step) <= tol) | (f == 0))
    return w, converged, jnp.abs(f), jac, k


@eqx.filter_jit  # the problem may hold arrays (multiple shooting's segments, the integral phase
# condition's reference orbit): traced, not hashed
def _point_and_jacobian(problem, params, w_guess, row, value, tol, kind="fold"):
    w, ok, _, _, jac = newton_corrector(problem.residual, w_guess, row, value, params, tol, 30)
    return w, segment_test(kind, problem, jac, row), ok, jac


def point_on_branch(problem, params, w_guess, row, value, tol):
    """Newton on ``[G(w); row·w − value] = 0`` (30 iterations at most, ``tol`` on the update);
    returns ``(w (n + 2,), λ-component of the unit tangent at w, converged)``.

    Jitted (one trace shared by every use inside a program)."""
    return _point_and_jacobian(problem, params, w_guess, row, value, tol)[:3]


def _sign_changes(values, count):
    """(len − 1,) whether the test function changes sign between points k and k + 1 (both
    finite, k + 1 < count); the one bracketing rule, traced or eager."""
    k = jnp.arange(values.shape[0] - 1)
    return (
        jnp.isfinite(values[:-1])
        & jnp.isfinite(values[1:])
        & (k + 1 < count)
        & (jnp.sign(values[:-1]) * jnp.sign(values[1:]) < 0)
    )


def brackets(test_values: np.ndarray) -> np.ndarray:
    """Indices k with a sign change of the test function between points k and k + 1 (NumPy,
    for a finished branch)."""
    v = jnp.asarray(test_values)
    return np.nonzero(np.asarray(_sign_changes(v, v.shape[0])))[0]


def first_sign_changes(values, count, size):
    """The first ``size`` indices k < count − 1 where ``values`` changes sign between k and k + 1
    (padded with −1), and the number of such k; traceable."""
    return first_brackets(_sign_changes(values, count), size)


def first_brackets(mask, size):
    """The first ``size`` indices where ``mask`` (N − 1,) holds (padded with −1), and their number."""
    return jnp.nonzero(mask, size=size, fill_value=-1)[0], jnp.sum(mask)


def complex_pair_crosses(mu_a, mu_b):
    """Whether the nontrivial multiplier nearest the unit circle is complex on both sides of a
    bracket (a torus bracket; otherwise a real pair with μ_i μ_j = 1). ``mu_a``, ``mu_b`` (..., n)
    multipliers, the trivial one first; traceable."""

    def complex_critical(mu):
        rest = mu[..., 1:]
        pick = jnp.argmin(jnp.abs(jnp.abs(rest) - 1.0), axis=-1)
        return jnp.abs(jnp.take_along_axis(rest, pick[..., None], axis=-1)[..., 0].imag) > 1e-8

    return complex_critical(mu_a) & complex_critical(mu_b)


def test_values(kind: str, raw) -> jax.Array:
    """(N,) the test function of ``kind`` at the points of a branch: the tangent's λ-component
    (fold), the monitor's ``pd_test`` (period doubling) or ``ns_test`` (torus), or the tangent
    dotted with the monitor's ``bp_vector`` (branch point)."""
    if kind == "fold":
        return raw.tangent[:, -1]
    if kind == "branch_point":
        return jnp.sum(raw.tangent * raw.monitor["bp_vector"], axis=-1)
    return raw.monitor["pd_test" if kind == "period_doubling" else "ns_test"]


def bracket_mask(kind: str, raw) -> jax.Array:
    """(N − 1,) the brackets of ``kind`` on a branch: a sign change of its test function
    between points k and k + 1 (k + 1 < count), for a torus with a complex pair on both sides."""
    mask = _sign_changes(test_values(kind, raw), raw.count)
    if kind == "torus":
        mu = raw.monitor["multipliers"]
        mask &= complex_pair_crosses(mu[:-1], mu[1:])
    return mask


@exportable
class LocatedPoints(eqx.Module):
    """Special points of a branch located inside a compiled program, in padded slots.

    ``kind`` (k,) codes (index into KINDS); ``index`` (k,) the bracket (the branch point just
    before the point; -1: an unused slot); ``z`` (k, n + 2) the located unknowns; ``ok`` (k,)
    located and inside the bracket; ``residual`` (k,) |test function| there; ``peaks`` (k, n)
    peak |x_i| of the point's orbit; ``extra``: a pytree of (k, ...) arrays, slot by slot the
    :attr:`~wingrock_jax.branch.SpecialPoint.extra` of the fold slots (e.g.
    ``{"dlam_dparams": {name: (k,)}}``; ignored in slots of other kinds). A batch has a leading
    member axis on every array.
    """

    kind: jax.Array
    index: jax.Array
    z: jax.Array
    ok: jax.Array
    residual: jax.Array
    peaks: jax.Array
    extra: dict

    def by_bracket(self) -> dict:
        """The used slots of one branch (concrete arrays) as {(kind name, bracket index): slot
        values}, the values ``(z, ok, residual, peaks, extra)`` with ``extra`` in Python floats."""
        out = {}
        for s in range(int(np.shape(self.index)[0])):
            k = int(self.index[s])
            if k >= 0:
                kind = KINDS[int(self.kind[s])]
                extra = jax.tree.map(lambda a: float(a[s]), self.extra) if kind == "fold" else {}
                out[(kind, k)] = (
                    np.asarray(self.z[s]),
                    bool(self.ok[s]),
                    float(self.residual[s]),
                    np.asarray(self.peaks[s]),
                    extra,
                )
        return out


def special_slots(problem, params, raw, size: int, kinds: tuple | None = None):
    """The first ``size`` special points of a branch, located inside a traced program in padded
    slots: its folds first (in branch order), then its period doublings, its torus points and
    its branch points (``kinds``, a subset of KINDS in that order; default :func:`kinds_of`
    the branch), so a branch with few folds has room for the others without more slots (each
    slot is a lane of the vmapped locator, run to the slowest).

    A point is bracketed (:func:`bracket_mask`) between points k and k + 1 and located on that
    segment (:func:`locate`), against point k as the reference (``problem.with_reference``:
    with the integral phase condition, the reference point k + 1 was computed with). All slots
    go through one vmapped locator (one compiled copy of its corrector, the kind a
    :class:`SlotKind` when there are several kinds). ``raw``: the branch's
    :class:`~wingrock_jax.continuation.RawBranch`.

    **Returns:** ``(slots, codes, solution, located, n_brackets)``: ``slots`` (size,) the bracket
    indices (−1: an unused slot, whose solve starts from NaN and ends at once); ``codes`` (size,)
    their kinds (index into KINDS); ``solution`` the slots' :class:`~wingrock_jax.roots.Solution`
    (a leading slot axis); ``located`` (size,) a used slot whose solve converged; ``n_brackets``
    {kind: all the branch's brackets of that kind (their sum may exceed ``size``)}.
    """
    kinds = kinds_of(raw) if kinds is None else tuple(kinds)
    masks = [bracket_mask(kind, raw) for kind in kinds]
    n1 = masks[0].shape[0]
    flat, _ = first_brackets(jnp.concatenate(masks), size)  # kind by kind, each in branch order
    used = flat >= 0
    which = jnp.where(used, flat // n1, 0)
    slots = jnp.where(used, flat % n1, -1)
    codes = jnp.asarray([KINDS.index(kind) for kind in kinds])[which]
    ks = jnp.maximum(slots, 0)
    f_a = jnp.stack([test_values(kind, raw) for kind in kinds])[which, ks]
    seg_a = jnp.where(used[:, None], raw.z[ks], jnp.nan)

    def one(position, z_a, t_a, z_b, f):
        kind = kinds[0] if len(kinds) == 1 else SlotKind(position, kinds)
        return locate(kind, problem.with_reference(z_a), z_a, params, segment=(t_a, z_b, f))

    solution = jax.vmap(one)(which, seg_a, raw.tangent[ks], raw.z[ks + 1], f_a)
    n_brackets = {kind: jnp.sum(mask) for kind, mask in zip(kinds, masks)}
    return slots, codes, solution, used & (solution.result == Status.CONVERGED), n_brackets


def interpolate_guess(z: np.ndarray, values: np.ndarray, k: int) -> np.ndarray:
    """Linear interpolation between branch points k, k+1 at the zero of the test function."""
    a, b = values[k], values[k + 1]
    theta = a / (a - b)
    return z[k] + theta * (z[k + 1] - z[k])


def is_inside_bracket(z_loc: np.ndarray, z: np.ndarray, k: int) -> bool:
    """Whether a located point lies near the bracketing segment (guards against converging to
    a different special point): closer to the segment than the segment is long."""
    a, b = z[k], z[k + 1]
    seg = b - a
    length = np.linalg.norm(seg)
    theta = np.clip(np.dot(z_loc - a, seg) / length**2, 0.0, 1.0)
    return bool(np.linalg.norm(z_loc - (a + theta * seg)) <= max(length, 1e-9))
