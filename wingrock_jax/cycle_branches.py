"""Cycle branches that switch to multiple shooting when they become unstable, and the branches
that leave their branch points and period doublings.

:func:`continue_cycles` runs the jitted continuation in *stages*. A stage uses one shooting
formulation and stops (besides the usual reasons) when its conditioning passes
``max_growth``: ‖M‖ for single shooting, the worst segment's ‖J_i‖ for multiple shooting
(:func:`~wingrock_jax.multiple_shooting.segment_growth`). The next stage continues from the last
point with a multiple-shooting partition chosen from the growth of the flow there
(:func:`~wingrock_jax.multiple_shooting.partition`). Single shooting stays in use for as
long as it is well conditioned; ``metadata["shooting"]`` records every stage. The stages are
joined into one :class:`~wingrock_jax.branch.Branch` with its special points: fold, period
doubling, torus and branch points (the test of :mod:`wingrock_jax.branch_points`), all located
by the continuation's own corrector (:class:`~wingrock_jax.periodic.CycleTests`).

:func:`switch_branches` follows, to a given depth, the branch leaving every branch point
(along the second tangent) and every period doubling (the period-doubled cycle); each child
records its parent and the special point it came from.
"""

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._continuation import ORDINARY, ContinuationOptions, continuation, dense_bordered_solve
from .branch import Branch, SpecialPoint
from .branch_points import branch_point_vector, doubled_problem, period_doubling_start, second_tangent
from .multiple_shooting import (
    MAX_SEGMENT_GROWTH,
    MultipleShootingProblem,
    partition,
    segment_growth,
    to_single,
)
from .periodic import (
    INTEGRATION_TOL,
    TRIVIAL_TOL,
    CycleArgs,
    CycleTests,
    PeriodBound,
    PeriodicMonitor,
    cycle_weights,
    raw_to_branch,
    returned_to_hopf,
    state_scale,
)
from .program_store import keyed_call
from .results import Status
from .shooting import PeriodicOrbitProblem, refined

SWITCH_KINDS = ("branch_point", "period_doubling")
RETURNED = Status.RETURNED.message
PERIOD_BOUND = Status.PERIOD_BOUND.message
REFINE_AT = INTEGRATION_TOL / 4  # a stage's relative error estimate above this: refine its integrator
REFINE_TRIVIAL_AT = TRIVIAL_TOL / 4  # or its trivial multiplier's error |μ_0 − 1| above this


class ShootingMonitor(eqx.Module):
    """:class:`~wingrock_jax.periodic.PeriodicMonitor`'s record, plus ``growth`` (the shooting
    map's conditioning) and ``bp_vector`` (the branch-point test's vector); with multiple
    shooting, the period-doubling test from the segment blocks
    (:meth:`~wingrock_jax.multiple_shooting.MultipleShootingProblem.period_doubling_test`)."""

    problem: PeriodicOrbitProblem | MultipleShootingProblem
    scale: jax.Array | None = None  # (n,) the states' units of ``growth`` (traced; None: 1)

    def __call__(self, z, jac, params):
        # PeriodicMonitor reads only ``params`` from its CycleArgs (the rest is for its stop).
        args = CycleArgs(params, z, jnp.asarray(jnp.inf), jnp.zeros(self.problem.n))
        out = PeriodicMonitor(self.problem)(z, jac, args)
        if isinstance(self.problem, MultipleShootingProblem):
            out["pd_test"] = self.problem.period_doubling_test(jac)
        return {**out, "growth": segment_growth(self.problem, jac, self.scale), "bp_vector": branch_point_vector(jac)}


class StageStop(eqx.Module):
    """Stop when the conditioning passes ``max_growth``, the period passes ``max_period``, the
    integration error estimate (relative to 1 + max|x0|) passes ``max_error`` or the trivial
    multiplier's error |μ_0 − 1| passes ``max_trivial`` (the stage is refined: an inaccurate
    monodromy matrix, on a strongly unstable cycle, though the orbit closes), or (``from_hopf`` > 0, a stage that starts at a Hopf point) the orbit has shrunk
    back to that Hopf point (:func:`~wingrock_jax.periodic.returned_to_hopf`). The bounds are runtime values (float64 leaves: a new
    bound does not recompile)."""

    n: int = eqx.field(static=True)
    max_growth: float = eqx.field(converter=np.float64)
    max_period: float = eqx.field(converter=np.float64)
    from_hopf: float = eqx.field(converter=np.float64, default=0.0)
    max_error: float = eqx.field(converter=np.float64, default=math.inf)
    max_trivial: float = eqx.field(converter=np.float64, default=math.inf)

    def __call__(self, z, monitor, params, past):
        error = monitor["integration_error"] / (1.0 + jnp.max(jnp.abs(z[: self.n])))
        trivial = jnp.abs(monitor["multipliers"][0] - 1.0)
        stop = (monitor["growth"] > self.max_growth) | (z[self.n] > self.max_period) | (error > self.max_error)
        stop = stop | (trivial > self.max_trivial)
        return stop | ((self.from_hopf > 0) & returned_to_hopf(z, monitor, past, self.n))


def _stage(problem, params, z0, direction, options, stop, weights, scale):
    solve = problem.bordered_solve if isinstance(problem, MultipleShootingProblem) else dense_bordered_solve
    return continuation(
        problem.residual,
        z0,
        direction,
        params,
        options,
        ShootingMonitor(problem, scale),
        stop,
        linear_solve=solve,
        weights=weights,
        tests=CycleTests(branch_points=True),
        bound=PeriodBound(problem.n, stop.max_period),
    )


@dataclasses.dataclass
class CycleBranch:
    """A branch from :func:`continue_cycles`: the joined branch and the stages it was computed in.

    **Attributes:**
    - ``branch``: the :class:`~wingrock_jax.branch.Branch`, all stages joined. Its ``metadata``
      holds ``"shooting"``: one record per stage (``method`` ``"single"`` or ``"multiple"``,
      ``segments``, ``first_point``/``last_point`` on the joined branch (``None`` if its start
      failed), ``max_growth`` (the largest conditioning met), ``ended`` (why the stage
      stopped)); and ``"parent"`` and ``"origin"`` for a switched branch.
    - ``problem``: the single-shooting problem it belongs to (for a period-doubled branch, the
      doubled one).
    - ``stages``: the problem of each stage.
    - ``stage_of``: (N,) the stage index of each point.
    - ``z``, ``tangent``: N arrays, each point's unknowns and tangent in its stage's layout.
    """

    branch: Branch
    problem: PeriodicOrbitProblem
    stages: list
    stage_of: np.ndarray
    z: list
    tangent: list


def continue_cycles(
    problem: PeriodicOrbitProblem,
    params,
    z0,
    direction,
    options: ContinuationOptions = ContinuationOptions(),
    *,
    start_problem=None,
    amplitude_index: int = -1,
    max_growth: float = MAX_SEGMENT_GROWTH,
    max_period: float = math.inf,
    shooting: str = "auto",
    refine: int = 4,
    max_stages: int = 12,
    weighted: bool = False,
    centre=None,
    metadata: dict | None = None,
    store_key: str | None = None,
) -> CycleBranch:
    """Continue cycles from ``z0`` (a point of ``start_problem``, default ``problem``).

    **Arguments:**
    - ``problem``: the single-shooting problem.
    - ``params``: the field's parameters (a pytree).
    - ``z0``, ``direction``: the first point and the direction of the first step, as
      :func:`~wingrock_jax.continuation` takes them, in ``start_problem``'s layout;
    - ``options``: continuation settings; ``max_points`` bounds the joined branch, all its
      stages together;
    - ``start_problem``: the problem ``z0`` belongs to (a multiple-shooting or period-doubled
      one); ``None`` for ``problem``;
    - ``amplitude_index``: >= 0 for a branch from a Hopf point (the component its start pins):
      its first stage stops where the orbit shrinks back to that point; -1: never;
    - ``max_growth``: the conditioning bound of a stage (default 1e3); ``max_period``: a stop;
    - ``shooting``: ``"auto"`` (single shooting while ‖M‖ ≤ max_growth, then multiple shooting,
      re-partitioned whenever a segment passes the bound), ``"single"`` (never switch) or
      ``"multiple"`` (from the start);
    - ``refine``: how many times a stage may double its integrator's resolution
      (:func:`~wingrock_jax.shooting.refined`) when the step-doubling error estimate of a point
      passes ``REFINE_AT`` (a quarter of the "inaccurate" tolerance, so that the points kept
      stay below it): a branch whose period grows keeps its accuracy; past the last rung it
      goes on, and its points say "inaccurate" where they are;
    - ``max_stages``: at most this many stages;
    - ``weighted``: measure the steps in the weighted norm of
      :func:`~wingrock_jax.periodic.cycle_weights` (``options`` in its units, as
      :func:`~wingrock_jax._field_sweep.cycle_options`), else in the Euclidean norm of z;
      ``centre`` (n,): the equilibrium the cycles are born at, whose size (1 + |centre_i|) sets
      the states' units in that norm and in the conditioning of the shooting map (None: 1);
    - ``metadata``: entries added to the branch's ``metadata``.
    - ``store_key``: the field's code key, as for :func:`~wingrock_jax.field_pipeline`: with
      one, each stage's program is stored and a fresh process loads it; None: traced here.

    **Returns:** a :class:`CycleBranch`.

    **Raises:** ``ValueError`` for a ``shooting`` not among the three, ``max_growth`` ≤ 1, or
    ``refine`` not an integer in [0, 6].
    """
    if shooting not in ("auto", "single", "multiple"):
        raise ValueError(f"shooting must be 'auto', 'single' or 'multiple', got {shooting!r}")
    if not max_growth > 1.0:
        raise ValueError(f"max_growth must be > 1, got {max_growth}")
    if not (isinstance(refine, int) and 0 <= refine <= 6):
        raise ValueError(f"refine must be an integer in [0, 6], got {refine!r}")
    scale = state_scale(centre)
    current = start_problem or problem
    resolution = problem  # the single-shooting problem at the resolution reached (partitions take its steps)
    z = jnp.asarray(z0, dtype=jnp.float64)
    direction = jnp.asarray(direction, dtype=jnp.float64)
    switching = shooting != "single"
    if shooting == "multiple" and not isinstance(current, MultipleShootingProblem):
        current, z, direction = _repartition(resolution, current, z, direction, params, max_growth, scale)
    stages, raws = [], []
    for _ in range(max_stages):
        stop = StageStop(
            problem.n,
            max_growth if switching else math.inf,
            float(max_period),
            float(amplitude_index >= 0 and not stages),  # a later stage starts away from the Hopf point
            REFINE_AT if refine > 0 else math.inf,
            REFINE_TRIVIAL_AT if refine > 0 else math.inf,
        )
        weights = cycle_weights(z, problem.n, options.lam_max - options.lam_min, centre) if weighted else None
        stage_args = (current, params, z, direction, options, stop, weights, scale)
        raw = keyed_call("cycle-stage", store_key, _stage, stage_args)
        # max_points bounds the joined branch, whatever its stages (a later stage's first point
        # is the last one of the stage before)
        used = sum(int(r.count) for r in raws) - max(len(raws) - 1, 0)
        room = int(options.max_points) - used + (1 if raws else 0)
        if int(raw.count) > room:
            ended = (jnp.asarray(room, dtype=raw.count.dtype), jnp.asarray(Status.MAX_POINTS, dtype=raw.status.dtype))
            raw = eqx.tree_at(lambda r: (r.count, r.status), raw, ended)
        stages.append(current)
        raws.append(raw)
        count = int(raw.count)
        # Past a bound at its last point (the start included: a stage that cannot leave an
        # ill-conditioned or under-resolved start ends there), unless it ended on the range or
        # its capacity.
        if count == 0 or Status(int(raw.status)) in (Status.PARAMETER_BOUND, Status.PERIOD_BOUND, Status.MAX_POINTS):
            break
        last = count - 1
        z_last, t_last = raw.z[last], raw.tangent[last]
        growth = float(raw.monitor["growth"][last])
        grown = switching and growth > max_growth
        trivial = _trivial_error(raw, last)
        under_resolved = _relative_error(raw, last, problem.n) > REFINE_AT
        # A trivial multiplier off 1 on an accurate orbit whose single-shooting map is already
        # ill-conditioned (past the square root of the bound) is the product's amplification of
        # the flow's error: segments, not a finer step, cure it, and keep the rungs for later.
        if switching and not under_resolved and trivial > REFINE_TRIVIAL_AT and growth > math.sqrt(max_growth):
            grown = grown or not isinstance(current, MultipleShootingProblem)
        coarse = refine > 0 and (under_resolved or (trivial > REFINE_TRIVIAL_AT and not grown))
        if float(z_last[problem.n]) > max_period or not (grown or coarse):
            break
        if coarse:
            refine -= 1
            resolution = dataclasses.replace(resolution, integrator=refined(resolution.integrator))
            last = _restart_index(raw, last)
            raws[-1] = eqx.tree_at(lambda r: r.count, raw, jnp.asarray(last + 1, dtype=raw.count.dtype))
            z_last, t_last = raw.z[last], raw.tangent[last]
        try:
            if grown or isinstance(current, MultipleShootingProblem):
                current, z, direction = _repartition(resolution, current, z_last, t_last, params, max_growth, scale)
            else:
                current, z, direction = dataclasses.replace(current, integrator=resolution.integrator), z_last, t_last
        except ValueError:
            break
        if last == 0:  # the start itself was past a bound (or is where to refine from): start again from it
            stages.pop()
            raws.pop()
    return _join(problem, params, stages, raws, max_growth, max_period, metadata or {})


def _restart_index(raw, last: int) -> int:
    """Where a stage that stops at point ``last`` to be refined goes on from: ``last``, unless a
    special point lies within one point of it. Such a point's accuracy window (its orbit and
    its neighbours') holds the stop's under-resolved orbit, so the finer stage goes on from the
    last ordinary point before it and locates it again; the coarse points after that are dropped."""
    codes = np.asarray(raw.special)
    k = last
    while k > 0 and (codes[k] != ORDINARY or codes[k - 1] != ORDINARY):
        k -= 1
    return k


def _trivial_error(raw, k) -> float:
    """Point k's trivial multiplier error |μ_0 − 1| (as the stop reads it)."""
    return abs(complex(raw.monitor["multipliers"][k][0]) - 1.0)


def _relative_error(raw, k, n) -> float:
    """Point k's step-doubling error estimate relative to 1 + max|x0| (as the stop reads it)."""
    return float(raw.monitor["integration_error"][k]) / (1.0 + float(np.max(np.abs(np.asarray(raw.z[k, :n])))))


def _repartition(resolution, current, z, direction, params, max_growth, scale):
    """The multiple-shooting problem for the orbit z of ``current`` at the step size of
    ``resolution`` (a single-shooting problem), z and direction in it; ``scale``: the states'
    units of the growth (:func:`~wingrock_jax.multiple_shooting.in_units`)."""
    target, z_new = partition(resolution, current, z, params, max_growth=max_growth, scale=scale)
    n = resolution.n
    direction = jnp.asarray(direction)
    x0_dir, _, lam_dir = current.split(direction)
    d_new = jnp.zeros_like(z_new).at[:n].set(x0_dir).at[n].set(direction[n]).at[-1].set(lam_dir)
    return target, z_new, d_new


def _join(problem, params, stages, raws, max_growth, max_period, metadata) -> CycleBranch:
    parts, records, stage_of, zs, ts, errors, unconfirmed = [], [], [], [], [], [], []
    offset = 0
    for i, (stage, raw) in enumerate(zip(stages, raws)):
        count = int(raw.count)
        method = "multiple" if isinstance(stage, MultipleShootingProblem) else "single"
        segments = stage.segments if isinstance(stage, MultipleShootingProblem) else 1
        ended = Status(int(raw.status)).message
        if count == 0:  # its start did not converge: the branch ends here, saying why
            records.append(
                {
                    "method": method,
                    "segments": segments,
                    "first_point": None,
                    "last_point": None,
                    "max_growth": None,
                    "ended": ended,
                }
            )
            continue
        part = raw_to_branch(stage, params, raw, metadata={})
        z = np.asarray(raw.z[:count])
        t = np.asarray(raw.tangent[:count])
        for sp in part.special_points:
            sp.extra = {**sp.extra, "shooting_stage": i}
            sp.extra["z_stage"] = [float(v) for v in sp.z]
            sp.z = np.asarray(to_single(stage, jnp.asarray(sp.z)))
            if "tangent" in sp.extra:  # in single shooting's layout, as z
                sp.extra["tangent"] = [float(v) for v in to_single(stage, jnp.asarray(sp.extra["tangent"]))]
        skip = 1 if parts else 0  # a later stage starts at the last point of the one before
        first = offset - skip if parts else 0
        for sp in part.special_points:
            sp.index += first
        parts.append((part, skip))
        stage_of += [i] * (count - skip)
        zs += list(z[skip:])
        ts += list(t[skip:])
        errors += part.metadata["integration_error"][skip:]
        unconfirmed += [{**u, "index": u["index"] + first} for u in part.metadata["unconfirmed"]]
        records.append(
            {
                "method": method,
                "segments": segments,
                "first_point": first,
                "last_point": first + count - 1,
                "max_growth": float(np.max(np.asarray(raw.monitor["growth"][:count]))),
                "ended": ended,
            }
        )
        offset = first + count
    if not parts:
        branch = raw_to_branch(stages[0], params, raws[0], metadata={})
        termination = branch.termination
        errors, unconfirmed = branch.metadata["integration_error"], branch.metadata["unconfirmed"]
    else:
        cat = lambda name: np.concatenate([getattr(p, name)[s:] for p, s in parts])  # noqa: E731
        branch = Branch(
            lam=cat("lam"),
            period=cat("period"),
            x0=cat("x0"),
            peaks=cat("peaks"),
            multipliers=cat("multipliers"),
            stable=cat("stable"),
            tangent_lam=cat("tangent_lam"),
            special_points=sorted([sp for p, _ in parts for sp in p.special_points], key=lambda s: s.index),
            termination="",
            state_names=parts[0][0].state_names,
            problem=problem,
            params=params,
        )
        termination = _termination(raws[-1], branch, max_growth, max_period)
    branch.termination = termination
    # as raw_to_branch records them: per point, and the brackets not confirmed (on the joined branch)
    branch.metadata = {**metadata, "shooting": records, "integration_error": errors, "unconfirmed": unconfirmed}
    return CycleBranch(branch, problem, list(stages), np.asarray(stage_of, dtype=int), zs, ts)


def _termination(raw, branch, max_growth, max_period) -> str:
    status = Status(int(raw.status))
    if status != Status.USER_STOP:
        return status.ended(len(branch.lam))
    if branch.period[-1] > max_period:
        return PERIOD_BOUND
    count = int(raw.count)
    if float(raw.monitor["growth"][count - 1]) > max_growth:
        return Status.CONDITIONING_BOUND.message
    if _relative_error(raw, count - 1, branch.x0.shape[1]) > REFINE_AT:
        return Status.UNDER_RESOLVED.message
    if _trivial_error(raw, count - 1) > REFINE_TRIVIAL_AT:
        return Status.INACCURATE_MULTIPLIER.message
    return RETURNED


def switch_start(cycle: CycleBranch, sp: SpecialPoint, params, ds: float):
    """Where the branch leaving the special point ``sp`` of ``cycle`` starts.

    **Returns:** ``(problem, start_problem, z0, direction)`` for :func:`continue_cycles` (the
    doubled problems at a period doubling), z0 = the special point + ds·direction (the
    continuation's first pass corrects it on the plane ``direction·z = direction·z0``, which
    the new branch crosses and the old one does not near the point).
    """
    if sp.kind not in SWITCH_KINDS:
        raise ValueError(f"switching needs a special point of kind {' or '.join(SWITCH_KINDS)}, got {sp.kind!r}")
    stage = cycle.stages[sp.extra["shooting_stage"]]
    z_sp = jnp.asarray(sp.extra["z_stage"])
    # the branch's tangent next to the point (at a branch point itself the bordered matrix that
    # gives the tangent is singular), in the point's own shooting stage
    before, after = cycle.branch.sides(sp)
    t_branch = cycle.tangent[before]
    if cycle.stage_of[before] != sp.extra["shooting_stage"]:
        t_branch = cycle.tangent[after]
    if sp.kind == "branch_point":
        direction = jnp.asarray(second_tangent(stage, params, z_sp, t_branch))
        return cycle.problem, stage, z_sp + ds * direction, direction
    doubled_stage, z2, direction = period_doubling_start(stage, params, z_sp, t_branch)
    direction = jnp.asarray(direction)
    return doubled_problem(cycle.problem), doubled_stage, z2 + ds * direction, direction


def switch_branches(
    root: CycleBranch,
    params,
    options: ContinuationOptions,
    *,
    depth: int = 1,
    kinds: tuple = SWITCH_KINDS,
    **kwargs,
) -> list[CycleBranch]:
    """``root`` and the branches leaving its branch points and period doublings, recursively to
    ``depth`` levels (breadth first).

    Each child's ``branch.metadata`` holds ``"parent"`` (its parent's index in the returned
    list) and ``"origin"`` (``{"type", "param", "period", "index"}`` of the special point it
    left, ``index`` the point on the parent's branch). A child starts one step of
    ``options.ds`` away from the special point (:func:`switch_start`). Only special points
    located (``"converged"``) are switched at.

    **Arguments:**
    - ``root``: the :class:`CycleBranch` to switch from.
    - ``params``: the field's parameters (a pytree), as ``root`` was computed with.
    - ``options``: the continuation settings of every child.
    - ``depth``: how many levels of children, ≥ 0.
    - ``kinds``: the special points switched at, among ``"branch_point"`` and
      ``"period_doubling"``.
    - ``kwargs``: passed to :func:`continue_cycles` (``max_growth``, ``max_period``,
      ``shooting``).

    **Returns:** a list of :class:`CycleBranch`, ``root`` first, then the children breadth first.

    **Raises:** ``ValueError`` for a negative ``depth`` or an unknown kind in ``kinds``.
    """
    if depth < 0:
        raise ValueError(f"depth must be >= 0, got {depth}")
    bad = [k for k in kinds if k not in SWITCH_KINDS]
    if bad:
        raise ValueError(f"kinds must be among {', '.join(SWITCH_KINDS)}, got {bad[0]!r}")
    out = [root]
    frontier = [0]
    for _ in range(depth):
        next_frontier = []
        for parent in frontier:
            for sp in out[parent].branch.special_points:
                if sp.kind not in kinds or sp.status != Status.CONVERGED.label:
                    continue
                base, start, z0, direction = switch_start(out[parent], sp, params, options.ds)
                origin = {"type": sp.kind, "param": float(sp.lam), "period": float(sp.period), "index": int(sp.index)}
                child = continue_cycles(
                    base,
                    params,
                    z0,
                    direction,
                    options,
                    start_problem=start,
                    metadata={"parent": parent, "origin": origin},
                    **kwargs,
                )
                _drop_origin(child, sp)
                out.append(child)
                next_frontier.append(len(out) - 1)
        frontier = next_frontier
    return out


def _drop_origin(child: CycleBranch, sp: SpecialPoint) -> None:
    """Remove from a switched branch the special point it started at, found again at its first
    segment (the branch point of the doubled problem at a period doubling, or the branch point
    itself), so that no point is reported twice."""
    kind = "branch_point"
    child.branch.special_points = [
        p
        for p in child.branch.special_points
        if not (p.kind == kind and p.index == 0 and abs(p.lam - sp.lam) <= 1e-6 * (1 + abs(sp.lam)))
    ]


__all__ = [
    "CycleBranch",
    "ShootingMonitor",
    "StageStop",
    "continue_cycles",
    "switch_branches",
    "switch_start",
]
