"""Any vector field from its equilibrium to its cycles in two programs, and batches of it (vmap).

For a batch of parameter sets (dicts of scalars), vmapped over its members, the equilibria's
program (:func:`_equilibria_of`)

1. corrects the equilibrium near ``x0`` at λ = lam_min and continues it over [lam_min, lam_max],
   its Hopf points and folds located (:func:`wingrock_jax.equilibrium_branch`);

and the cycles' program (:func:`_cycles_of`)

2. from each located Hopf point (``max_hopf`` slots, under ``vmap``) builds a small cycle
   (:func:`wingrock_jax.periodic.hopf_start`) and continues the cycles
   (:func:`~wingrock_jax.periodic.periodic_branch`: by default with the integral phase
   condition against the last accepted orbit) until λ leaves the range, the period
   passes ``max_period``, the branch returns to its Hopf point, or it stops with its reason,
   locating on the way its folds, period doublings, torus points and branch points of cycles;
3. integrates the orbits of the first ``max_folds`` + ``max_special`` of them (folds first)
   for their peaks (:func:`~wingrock_jax.periodic.located_points`).

:func:`field_sweep` runs the two (one compiled pair for every batch of the same padded size:
sizes are rounded up to powers of two; each program's key holds only its own settings, so a new
``max_points`` of the cycles compiles the cycles' program alone) and turns each member into a :class:`FieldResult`, where :func:`~wingrock_jax.periodic.raw_to_branch` adds the
stability of every cycle and reports the located points (the peaks of those beyond the slots
are integrated there).

Cycles are computed in coordinates y = x − x_H relative to their Hopf equilibrium
(:class:`ShiftedField`): their peaks are amplitudes about it, and the optional phase condition
y_k(0) = 0 puts its section through the equilibrium the cycles surround.
"""

import dataclasses
import json
import math
from collections.abc import Callable
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._continuation import ORDINARY, ContinuationOptions, RawBranch
from ._equilibrium_branch import EquilibriumProblem, equilibrium_branch, equilibrium_options, equilibrium_start
from .bifurcations import LocatedPoints
from .branch import Branch
from .hopf import HopfPoint
from .integrators import FixedStepRK
from .multiple_shooting import MAX_SEGMENT_GROWTH
from .outputs import write_text
from .periodic import (
    INTEGRATION_TOL,
    START_AMPLITUDE,
    START_AMPLITUDES,
    TRIVIAL_TOL,
    cycle_weights,
    first_cycle_of,
    hopf_start,
    located_points,
    periodic_branch,
    raw_to_branch,
    start_doublings,
)
from .program_store import keyed_call
from .records import max_abs_multipliers
from .results import Status
from .shooting import PeriodicOrbitProblem, refined
from .validation import first_cycle_values, point_and_tangent, point_start

# Key added to the cycles' parameter dict (traced, so one program serves every member and Hopf
# point); the user's field never sees it.
SHIFT = "__hopf_equilibrium__"  # the Hopf equilibrium x_H (n,)
DEFAULT_STEPS = 64  # Dopri8 steps per period, the default for a user's field (refined where the error needs it)


class ShiftedField(eqx.Module):
    """``f(y + x_H, p)``: the field in coordinates relative to the Hopf equilibrium x_H, read from
    ``p[SHIFT]`` (so that it is traced: one program for every member and Hopf point)."""

    vector_field: Callable = eqx.field(static=True)

    def __call__(self, y, p):
        return self.vector_field(y + p[SHIFT], {k: v for k, v in p.items() if k != SHIFT})


def cycle_settings(lam_min: float, lam_max: float) -> dict:
    """The default continuation settings of the cycles over [lam_min, lam_max], as keywords of
    :class:`~wingrock_jax.ContinuationOptions` (unchecked: see :func:`cycle_options`):
    ds from 1e-7 to 0.05, 300 points, in the weighted norm of
    :func:`~wingrock_jax.periodic.cycle_weights` (λ in units of the range: a step of 0.05 along λ
    is 1/20 of it; the orbit's phase point in its own units; the period relative to the start's)."""
    return dict(
        ds=0.01,
        ds_min=1e-7,
        ds_max=0.05,
        max_points=300,
        lam_min=float(lam_min),
        lam_max=float(lam_max),
    )


def cycle_options(lam_min: float, lam_max: float, **overrides) -> ContinuationOptions:
    """Continuation settings for the cycles over [lam_min, lam_max]: :func:`cycle_settings`, with
    ``overrides`` of any other fields.

    **Arguments:**
    - ``lam_min``, ``lam_max``: the parameter's range, in its own units.
    - ``overrides``: any field of :class:`~wingrock_jax.ContinuationOptions` (``max_points``,
      ``ds``, ``ds_min``, ``ds_max``, ``newton_tol``, ...), the steps in the weighted norm of
      :func:`~wingrock_jax.periodic.cycle_weights`.

    **Returns:** a :class:`~wingrock_jax.ContinuationOptions`.

    **Raises:** ``ValueError`` for settings that :class:`~wingrock_jax.ContinuationOptions` refuses.
    """
    return ContinuationOptions(**{**cycle_settings(lam_min, lam_max), **overrides})


def range_settings(lam_min: float, lam_max: float) -> dict:
    """The equilibria's Newton tolerance and largest relative change per step over [lam_min,
    lam_max]: the defaults (1e-10, 0.25) times s = max(1, max(|lam_min|, |lam_max|) / 1e3).

    The equilibrium branch crosses the whole range, with steps of up to 1/20 of it. Beyond
    |λ| ≈ 1e3 the pseudo-arclength equation, a sum of terms of size |λ|, cannot be solved to 1e-10
    in float64, and a step limited to a quarter of |λ| + 1 shrinks geometrically as λ nears 0,
    below the smallest step: either way a wide range ended before its Hopf points."""
    scale = max(1.0, max(abs(float(lam_min)), abs(float(lam_max))) / 1e3)
    default = ContinuationOptions()
    return {"newton_tol": float(default.newton_tol) * scale, "max_rel_change": float(default.max_rel_change) * scale}


class FieldPipeline(eqx.Module):
    """The configuration of the pipeline's programs: one compiled pair per pipeline, whatever the
    float settings of its options (step sizes, range, tolerances: traced, see
    :class:`~wingrock_jax.ContinuationOptions`).

    Build it with :func:`field_pipeline`.
    """

    equilibria: EquilibriumProblem
    cycles: PeriodicOrbitProblem
    eq_options: ContinuationOptions
    cycle_options: ContinuationOptions
    amplitude_index: int = eqx.field(static=True)
    max_hopf: int = eqx.field(static=True, default=2)
    max_folds: int = eqx.field(static=True, default=4)
    max_special: int = eqx.field(static=True, default=2)
    store_key: str | None = eqx.field(static=True, default=None)


def field_pipeline(
    vector_field: Callable,
    n: int,
    parameter: str,
    lam_min: float,
    lam_max: float,
    *,
    phase: str = "integral",
    phase_index: int = 0,
    integrator=None,
    eq_options: ContinuationOptions | None = None,
    options: ContinuationOptions | None = None,
    max_hopf: int = 2,
    max_folds: int = 4,
    max_special: int = 2,
    store_key: str | None = None,
) -> FieldPipeline:
    """The configuration of the generic programs for ``vector_field(x, p)``, p a dict of scalars.

    One compiled pair of programs (the equilibria's, the cycles') per pipeline, whatever the
    float settings of its options: new step sizes, range or tolerances reuse them; a new
    ``max_points`` of the cycles compiles the cycles' program again, a new slot count both. Run
    it with :func:`field_sweep`.

    **Arguments:**
    - ``vector_field``: ``f(x, p) -> dx/dt``, x of shape (n,), p a dict of scalars.
    - ``n``: state dimension, ≥ 2.
    - ``parameter``: the continued key of p.
    - ``lam_min``, ``lam_max``: its range, in the units of p, ``lam_min < lam_max``.
    - ``phase``: the phase condition of the cycles (:mod:`wingrock_jax.shooting`):
      ``"integral"`` (AUTO-07p's, against the last orbit) or ``"component"`` (x_k(0) = x_H,k,
      k = ``phase_index``).
    - ``phase_index``: k; the small starting cycle pins component k + 1 mod n at amplitude 1e-3.
    - ``integrator``: the cycles' integrator; ``None`` for
      :class:`~wingrock_jax.integrators.FixedStepRK` with ``DEFAULT_STEPS`` steps.
    - ``eq_options``: continuation settings of the equilibria; ``None`` for
      :func:`equilibrium_options` with :func:`range_settings`.
    - ``options``: continuation settings of the cycles; ``None`` for :func:`cycle_options`
      (pass ``cycle_options(lam_min, lam_max, max_points=..., ds=..., ds_min=..., ds_max=...,
      newton_tol=...)`` to set the cycles' steps).
    - ``max_hopf``: Hopf slots on the equilibrium branch.
    - ``max_folds``: fold slots per equilibrium and cycle branch.
    - ``max_special``: more slots on a cycle branch for its special points of any kind (folds
      first, then period doublings, then torus points, located inside the program; more are
      located afterwards, one by one).
    - ``store_key``: a string that identifies the code of ``vector_field`` (``wingrock continue``
      gives a hash of the field's file and the function's name), or None. With a key the
      program is exported and stored beside the compilation cache, and a fresh process with
      the same key loads it instead of tracing it; a field whose code changes needs a new key.

    **Returns:** a ``FieldPipeline``, the configuration :func:`field_sweep` runs.

    **Raises:** ``ValueError`` unless ``lam_min < lam_max`` and ``n ≥ 2``.
    """
    if not float(lam_min) < float(lam_max):
        raise ValueError(f"the range of {parameter} must have lam_min < lam_max, got [{lam_min}, {lam_max}]")
    if n < 2:
        raise ValueError(f"n must be >= 2 for cycles born at a Hopf point, got {n}")
    cycles = PeriodicOrbitProblem(
        ShiftedField(vector_field), n, parameter, phase_index, integrator or FixedStepRK(DEFAULT_STEPS), phase=phase
    )
    return FieldPipeline(
        equilibria=EquilibriumProblem(vector_field, n, parameter),
        cycles=cycles,
        eq_options=eq_options or equilibrium_options(lam_min, lam_max, **range_settings(lam_min, lam_max)),
        cycle_options=options or cycle_options(lam_min, lam_max),
        amplitude_index=(phase_index + 1) % n,
        max_hopf=int(max_hopf),
        max_folds=int(max_folds),
        max_special=int(max_special),
        store_key=store_key,
    )


def _cycle_branch(pipeline: FieldPipeline, params, max_period, hopf: HopfPoint, hopf_ok, amplitude=START_AMPLITUDE):
    """The cycles from one Hopf point (the first one of ``amplitude``), their special points in
    padded slots; traceable."""
    problem, opts = pipeline.cycles, pipeline.cycle_options
    cparams = {**params, SHIFT: hopf.x}
    at_origin = eqx.tree_at(lambda h: h.x, hopf, jnp.zeros_like(hopf.x))
    z_guess, direction, _ = hopf_start(problem, cparams, at_origin, pipeline.amplitude_index, amplitude)
    z_guess = jnp.where(hopf_ok, z_guess, jnp.nan)  # no Hopf point in this slot: ends at once
    weights = cycle_weights(z_guess, problem.n, opts.lam_max - opts.lam_min, hopf.x)
    return _cycles(pipeline, cparams, z_guess, direction, weights, max_period)


def _cycles(pipeline: FieldPipeline, cparams, z0, direction, weights, max_period, origin=None):
    """A branch of cycles from z0 along ``direction`` (a Hopf start, or a point of a branch to go
    on from, whose first cycle's (amplitude, period) is ``origin``), its located points in padded
    slots; traceable."""
    problem = pipeline.cycles
    raw = periodic_branch(
        problem,
        cparams,
        z0,
        direction,
        pipeline.cycle_options,
        pipeline.amplitude_index,
        max_period,
        weights=weights,
        branch_points=True,
        origin=origin,
    )
    return {"raw": raw, "special": located_points(problem, cparams, raw, pipeline.max_folds + pipeline.max_special)}


def _equilibria_of(pipeline: FieldPipeline, params: dict, z0, direction):
    """The equilibrium branch of every member of the batch ``params`` (dict of (b,) arrays) from
    the start ``z0`` (n + 1,) along ``direction`` (n + 1,) (:func:`equilibrium_branch`'s
    ``start``, always given: a branch from x0 and one restarted from a point run the same
    program), with its Hopf points and folds: an :class:`EquilibriumBranch` of (b, ...) arrays."""

    def one(p):
        return equilibrium_branch(
            pipeline.equilibria, p, None, pipeline.eq_options, max_hopf=pipeline.max_hopf, start=(z0, direction)
        )

    return jax.vmap(one)(params)


def _cycles_of(pipeline: FieldPipeline, params: dict, hopf: HopfPoint, hopf_ok, max_period):
    """The cycles from every Hopf slot of every member: ``hopf`` and ``hopf_ok`` (b, max_hopf, ...)
    from :func:`_equilibria_of`; ``{"raw", "special"}`` of (b, max_hopf, ...) arrays."""

    def one(p, h, ok):
        return jax.vmap(lambda h1, ok1: _cycle_branch(pipeline, p, max_period, h1, ok1))(h, ok)

    return jax.vmap(one)(params, hopf, hopf_ok)


def _batch(pipeline: FieldPipeline, params: dict, z0, direction, max_period):
    """The equilibria (from ``z0`` along ``direction``), then the cycles, of the batch ``params``
    (dict of (b,) arrays). Each program gets the pipeline without the other's settings, so that
    its key holds only its own."""
    equilibria = dataclasses.replace(pipeline, cycles=None, cycle_options=None)
    eq = keyed_call("field-equilibria", pipeline.store_key, _equilibria_of, (equilibria, params, z0, direction))
    cycles = dataclasses.replace(pipeline, equilibria=None, eq_options=None)
    return {
        "equilibria": eq,
        "cycles": keyed_call(
            "field-cycles", pipeline.store_key, _cycles_of, (cycles, params, eq.hopf, eq.hopf_ok, max_period)
        ),
    }


@dataclasses.dataclass
class FieldResult:
    """One member of :func:`field_sweep`.

    **Attributes:**
    - ``params``: its parameter dict (floats).
    - ``equilibrium``: ``{"count", "termination", "folds": [{"param", "x", "status", "tangent"}],
      "unlocated_folds", "points": [{"param", "x", "stable"}]}`` of its equilibrium branch, a
      point stable where every eigenvalue of ∂f/∂x has a negative real part.
    - ``hopf``: the located Hopf points (:class:`~wingrock_jax.hopf.HopfPoint` of concrete
      arrays), in the order met with λ increasing.
    - ``hopf_unlocated``: the number of Hopf brackets beyond the slots or not located.
    - ``branches``: one :class:`~wingrock_jax.branch.Branch` of cycles per entry of ``hopf``
      (``None`` where no small cycle converged next to it); λ in the units of ``params``; ``x0``
      and ``peaks`` relative to that Hopf equilibrium, ``metadata["hopf_equilibrium"]``;
      ``metadata["start"]`` ``{"doublings", "amplitude"}`` of the start that held,
      ``metadata["refinements"]`` and ``["refined_from"]`` the doublings of the resolution that
      carried it on and the point where each took over (:func:`field_sweep`), and what a restart
      from one of its points reads (:func:`restart_cycles`).

    Saved with :meth:`save`, read back with :meth:`load`, and restarted from a fold of its
    equilibria by :func:`field_sweep`'s ``start`` = :meth:`fold_start`.
    """

    params: dict
    equilibrium: dict
    hopf: list
    hopf_unlocated: int
    branches: list

    def fold_start(self, i: int):
        """The start of a restart from the ``i``-th located fold of the equilibria, the way the
        branch went there: ``(z, tangent)``, (n + 1,) each, z = (x, λ) (:func:`field_sweep`'s
        ``start``).

        **Arguments:** ``i``: the fold's index in ``equilibrium["folds"]``.

        **Returns:** ``(z, tangent)``, NumPy arrays.

        **Raises:** ``ValueError`` where there is no such fold, or it was not located."""
        folds = self.equilibrium["folds"]
        if not (isinstance(i, int) and 0 <= i < len(folds)) or folds[i]["x"] is None:
            located = [k for k, fold in enumerate(folds) if fold["x"] is not None]
            raise ValueError(f"i must index a located fold of the equilibria, one of {located}, got {i!r}")
        fold = folds[i]
        return np.array([*fold["x"], fold["param"]], dtype=float), np.array(fold["tangent"], dtype=float)

    def save(self, path) -> None:
        """Write the result atomically: ``path`` with suffix ``.json`` (its parameters,
        equilibria, Hopf points and counts) and each cycle branch by
        :meth:`Branch.save <wingrock_jax.branch.Branch.save>` beside it, as ``STEM-cycles-J``
        (``.npz`` and ``.json``), J its Hopf point's index.

        **Arguments:** ``path``: the path (its suffix, if any, is replaced).

        **Returns:** None."""
        path = Path(path)
        names = []
        for j, branch in enumerate(self.branches):
            names.append(None if branch is None else f"{path.stem}-cycles-{j}")
            if branch is not None:
                branch.save(path.with_name(names[-1]))
        doc = {
            "params": self.params,
            "equilibrium": self.equilibrium,
            "hopf": [_hopf_to_dict(h) for h in self.hopf],
            "hopf_unlocated": int(self.hopf_unlocated),
            "branches": names,
        }
        write_text(path.with_suffix(".json"), json.dumps(doc, indent=2))

    @classmethod
    def load(cls, path) -> "FieldResult":
        """A result written by :meth:`save` (its branches without problem and parameters, as
        :meth:`Branch.load <wingrock_jax.branch.Branch.load>`).

        **Arguments:** ``path``: the path given to :meth:`save`.

        **Returns:** the :class:`FieldResult`."""
        path = Path(path)
        doc = json.loads(path.with_suffix(".json").read_text())
        branches = [None if name is None else Branch.load(path.with_name(name)) for name in doc["branches"]]
        hopf = [_hopf_from_dict(h) for h in doc["hopf"]]
        return cls(doc["params"], doc["equilibrium"], hopf, doc["hopf_unlocated"], branches)


def _hopf_to_dict(hopf: HopfPoint) -> dict:
    """A Hopf point as JSON-ready values (complex vectors as ``[real, imag]`` lists)."""
    out = {}
    for name in ("x", "lam", "frequency", "q", "p", "lyapunov_coefficient", "crossing_speed", "result"):
        value = np.asarray(getattr(hopf, name))
        out[name] = [np.real(value).tolist(), np.imag(value).tolist()] if np.iscomplexobj(value) else value.tolist()
    return out


def _hopf_from_dict(d: dict) -> HopfPoint:
    complex_vector = {k: np.asarray(d[k][0]) + 1j * np.asarray(d[k][1]) for k in ("q", "p")}
    real = {
        k: np.asarray(d[k], dtype=float) for k in ("x", "lam", "frequency", "lyapunov_coefficient", "crossing_speed")
    }
    return HopfPoint(**real, **complex_vector, result=np.asarray(d["result"], dtype=np.int32))


def _member_result(pipeline: FieldPipeline, params: dict, out) -> tuple[FieldResult, list]:
    """The :class:`FieldResult` of one member's program output, and per Hopf point what starting
    again or going on from one of its points needs (:class:`_Part`)."""
    from .plotting import hopf_metadata  # the Hopf record the figures read (imports matplotlib)

    eq = out["equilibria"]
    n = pipeline.equilibria.n
    eq_folds = [
        {
            "param": float(eq.fold_z[i, n]),
            "x": [float(v) for v in eq.fold_z[i, :n]],
            "status": Status.CONVERGED.label,
            "tangent": [float(v) for v in eq.fold_tangent[i]],
        }
        if bool(eq.fold_ok[i])
        else {"param": None, "x": None, "status": "not located", "tangent": None}
        for i in range(min(int(eq.n_fold_brackets), eq.fold_ok.shape[0]))
    ]
    count = int(eq.raw.count)
    stable = np.all(np.real(np.asarray(eq.raw.monitor["eigenvalues"][:count])) < 0, axis=-1)
    equilibrium = {
        "count": count,
        "termination": Status(int(eq.raw.status)).ended(count),
        "folds": eq_folds,
        "unlocated_folds": max(0, int(eq.n_fold_brackets) - len(eq_folds)),
        "points": [
            {"param": float(eq.raw.z[k, n]), "x": [float(v) for v in eq.raw.z[k, :n]], "stable": bool(stable[k])}
            for k in range(count)
        ],
    }
    if count == 0:
        equilibrium["termination"] = Status.NO_EQUILIBRIUM.message
    hopf, branches, parts = [], [], []
    for slot in np.nonzero(np.asarray(eq.hopf_ok))[0]:
        point = jax.tree.map(lambda a: a[slot], eq.hopf)
        cyc = jax.tree.map(lambda a: a[slot], out["cycles"])
        raw: RawBranch = cyc["raw"]
        cparams = {**{k: jnp.asarray(v) for k, v in params.items()}, SHIFT: point.x}
        meta = {
            "hopf": hopf_metadata(point),
            "hopf_equilibrium": [float(v) for v in point.x],
            "parameter": pipeline.equilibria.parameter,
            "params": {k: float(v) for k, v in params.items()},
            "start": {"doublings": 0, "amplitude": START_AMPLITUDE},
            "doublings": 0,
            "refinements": 0,
            "refined_from": [],
        }
        part = _Part(pipeline.cycles, raw, cyc["special"], cparams, meta)
        hopf.append(point)
        branches.append(_branch(part))
        parts.append(part)
    unlocated = int(eq.n_hopf_brackets) - len(hopf)
    return FieldResult(dict(params), equilibrium, hopf, unlocated, branches), parts


@dataclasses.dataclass
class _Part:
    """What a branch of cycles from a Hopf point was made from (concrete arrays): the cycles'
    ``problem`` (at the resolution reached), the continuation's ``raw`` (count 0: no start), its
    ``located`` points' slots, the cycles' parameters and the branch's first metadata (with
    ``"first_cycle"`` for a branch that began at a later point of another: :func:`_first_cycle`)."""

    problem: object
    raw: RawBranch
    located: object
    cparams: dict
    meta: dict


def _first_cycle(part: _Part) -> list:
    """``[amplitude, period]`` of the first cycle of the branch ``part`` belongs to, the one its
    test of a return to the Hopf point measures against (the amplitude: the peak Euclidean
    distance from the Hopf equilibrium over the orbit, the continuation's monitor): its own first
    point's, or ``meta["first_cycle"]`` for a branch restarted from a later point of another."""
    if "first_cycle" in part.meta:
        return [float(v) for v in part.meta["first_cycle"]]
    return first_cycle_of(part.raw)


def _branch(part: _Part):
    """The :class:`~wingrock_jax.branch.Branch` of ``part`` (None where no cycle started); its
    metadata holds what a restart from one of its points needs (:func:`restart_cycles`)."""
    if int(part.raw.count) == 0:
        return None
    meta = {**part.meta, "first_cycle": _first_cycle(part)}
    return raw_to_branch(part.problem, part.cparams, part.raw, located=part.located, metadata=meta)


def field_sweep(
    pipeline: FieldPipeline,
    params_batch: list[dict],
    x0,
    *,
    max_period: float = math.inf,
    refine: int = 2,
    start=None,
) -> list[FieldResult]:
    """Run the pipeline for every parameter dict of ``params_batch``, vmapped (module docstring).

    Where no small cycle converged next to a Hopf point, the start is tried again
    (:func:`_start_again`) at the resolution that the cycle's period and the stiffness of the
    flow there ask for (:func:`~wingrock_jax.periodic.start_doublings`), with first cycles of
    the amplitudes :data:`~wingrock_jax.periodic.START_AMPLITUDES` in turn;
    ``metadata["start"]`` records the doublings and the amplitude that started the branch.

    A branch that lost accuracy (it ended "accuracy lost", or has an "inaccurate" special
    point) goes on from its last accurate point with its integrator at twice the resolution
    (:func:`~wingrock_jax.shooting.refined`), up to ``refine`` times: the points before that
    point are kept with their special points, the rest of the branch is computed again at the
    finer resolution (:func:`_go_on`). ``metadata["refinements"]`` of every branch says how many
    doublings were used, ``metadata["refined_from"]`` the index at which each one took over; a
    branch that still ends "accuracy lost" at the last rung says so in its termination,
    "(after N doublings of the resolution)".

    **Arguments:**
    - ``pipeline``: the configuration, from :func:`field_pipeline`.
    - ``params_batch``: a list of dicts with the same keys, float values (the continued
      parameter's value is ignored: it runs over the range).
    - ``x0``: (n,) the guess of the equilibrium at the start of the range, shared.
    - ``start``: None, or ``(z, tangent)``, (n + 1,) each: the equilibria go on from the point
      z = (x, λ) of a branch along its tangent there, instead of from ``x0`` at the start of the
      range (a restart from a saved fold: its record's ``x`` and ``param``, and ``tangent``;
      ``x0`` then only gives the state's shape). The same program runs either way.
    - ``max_period``: stop a cycle branch once its period passes this, in the field's time unit
      (a runtime value: changing it does not recompile).
    - ``refine``: how many times, in [0, 4], a branch that lost accuracy may go on at twice the
      resolution; each rung compiles one program (the cycles alone, for every branch at that
      resolution at once), only when it is needed.

    **Returns:** a list of :class:`FieldResult`, one per parameter set, in order.

    **Raises:** ``ValueError`` unless ``refine`` is an integer in [0, 4], or for a ``start``
    of the wrong shape, not finite, or with a zero tangent.
    """
    if not (isinstance(refine, int) and 0 <= refine <= 4):
        raise ValueError(f"refine must be an integer in [0, 4], got {refine!r}")
    results, parts = _sweep_once(pipeline, params_batch, x0, max_period, start)
    _start_again(pipeline, results, parts, max_period)
    _refine(pipeline, results, parts, max_period, refine)
    return results


def _refine(pipeline: FieldPipeline, results: list, parts: list, max_period: float, refine: int) -> None:
    """Every branch of ``results`` that lost accuracy goes on at twice the resolution
    (:func:`_go_on`), up to ``refine`` times; one that still ends "accuracy lost" says after
    how many doublings. In place."""
    for _ in range(refine):
        lost = [(i, j) for i, r in enumerate(results) for j, b in enumerate(r.branches) if _lost_accuracy(b)]
        if not lost:
            break
        _go_on(pipeline, results, parts, lost, max_period)
    for b in (b for r in results for b in r.branches):
        if ended_inaccurate(b):
            rungs = b.metadata["refinements"]
            b.termination += f" (after {rungs} doubling{'' if rungs == 1 else 's'} of the resolution)"


ACCURACY_LOST = (Status.INACCURATE, Status.INACCURATE_MULTIPLIER)  # the stops that say "accuracy lost"


def ended_inaccurate(branch) -> bool:
    """Whether the cycle branch ``branch`` (None: no branch) ended "accuracy lost"."""
    return branch is not None and Status.of(branch.termination) in ACCURACY_LOST


# The stops of a branch that ran out of points or of steps, rather than reaching an end
OUT_OF_STEPS = (Status.MAX_POINTS, Status.MAX_ATTEMPTS, Status.STEP_COLLAPSE_NEWTON, Status.STEP_COLLAPSE_TURN)


def needs_multiple_shooting(branch) -> bool:
    """Whether single shooting could not carry the cycle branch ``branch`` (None: no branch) on:
    it ended "accuracy lost", or it ran out of points or steps where its largest multiplier
    had passed ``MAX_SEGMENT_GROWTH``. There the shooting map is ill conditioned: Newton's
    basin shrinks with it, the corrector needs more iterations and the steps stay short,
    where the segments of multiple shooting keep each map well conditioned."""
    if branch is None:
        return False
    if ended_inaccurate(branch):
        return True
    ill_conditioned = len(branch) > 0 and float(max_abs_multipliers(branch)[-1]) > MAX_SEGMENT_GROWTH
    return Status.of(branch.termination) in OUT_OF_STEPS and ill_conditioned


def _lost_accuracy(branch) -> bool:
    return ended_inaccurate(branch) or (
        branch is not None and any(sp.status == Status.INACCURATE.label for sp in branch.special_points)
    )


def _at(pipeline: FieldPipeline, problem) -> FieldPipeline:
    """``pipeline`` with ``problem`` as its cycles' problem (another resolution)."""
    return dataclasses.replace(pipeline, cycles=problem)


def _by_resolution(pairs: list, resolution) -> list:
    """``pairs`` ((member, branch) indices) grouped by ``resolution(i, j)`` (a problem):
    ``[(problem, [pairs]), ...]``, one program for each group."""
    groups = []
    for i, j in pairs:
        problem = resolution(i, j)
        group = next((g for p, g in groups if p == problem), None)
        if group is None:
            groups.append((problem, group := []))
        group.append((i, j))
    return groups


def _refined(problem, doublings: int):
    """``problem`` with its integrator refined ``doublings`` times (:func:`~wingrock_jax.shooting.refined`)."""
    return dataclasses.replace(problem, integrator=refined(problem.integrator, doublings))


def _stacked(trees: list):
    """The pytrees ``trees`` stacked along a new first axis, padded to a power of two (few batch
    sizes, few compilations) with copies of the last."""
    padded = 1 << (len(trees) - 1).bit_length()
    rows = list(trees) + [trees[-1]] * (padded - len(trees))
    return jax.tree.map(lambda *leaves: jnp.asarray(np.stack([np.asarray(a) for a in leaves])), *rows)


def _start_again(pipeline: FieldPipeline, results: list, parts: list, max_period: float) -> None:
    """Every Hopf point whose first small cycle did not converge: started again with its
    integrator doubled :func:`~wingrock_jax.periodic.start_doublings` times, from a first cycle
    of each amplitude of :data:`~wingrock_jax.periodic.START_AMPLITUDES` in turn (a runtime
    value: one program per resolution), until one starts; the branch is then continued at that
    resolution. Replaces the entries of ``results`` and ``parts`` in place."""
    failed = [(i, j) for i, r in enumerate(results) for j, b in enumerate(r.branches) if b is None]
    doublings = {}
    for i, j in failed:
        hopf = results[i].hopf[j]
        at_origin = eqx.tree_at(lambda h: h.x, hopf, jnp.zeros_like(hopf.x))
        doublings[i, j] = start_doublings(pipeline.cycles, parts[i][j].cparams, at_origin)
    for problem, pairs in _by_resolution(failed, lambda i, j: _refined(pipeline.cycles, doublings[i, j])):
        for amplitude in START_AMPLITUDES:
            if not pairs:
                break
            cparams = _stacked([parts[i][j].cparams for i, j in pairs])
            hopf = _stacked([results[i].hopf[j] for i, j in pairs])
            amplitudes = jnp.full(hopf.lam.shape, amplitude)
            args = (_at(pipeline, problem), cparams, hopf, amplitudes, jnp.asarray(float(max_period)))
            out = keyed_call("field-start", pipeline.store_key, _starts, args)
            out = jax.tree.map(np.asarray, out)
            still = []
            for k, (i, j) in enumerate(pairs):
                cycles = jax.tree.map(lambda a: a[k], out)
                if int(cycles["raw"].count) == 0:
                    still.append((i, j))
                    continue
                old = parts[i][j]
                meta = {
                    **old.meta,
                    "start": {"doublings": doublings[i, j], "amplitude": amplitude},
                    "doublings": doublings[i, j],
                }
                parts[i][j] = _Part(problem, cycles["raw"], cycles["special"], old.cparams, meta)
                results[i].branches[j] = _branch(parts[i][j])
            pairs = still


def _starts(pipeline: FieldPipeline, cparams, hopf: HopfPoint, amplitude, max_period):
    """:func:`_cycle_branch` from the Hopf points ``hopf`` (a batch) with first cycles of
    ``amplitude`` (k,), vmapped."""
    return jax.vmap(lambda p, h, a: _cycle_branch(pipeline, p, max_period, h, True, a))(cparams, hopf, amplitude)


def _join_index(branch, raw: RawBranch) -> int:
    """The last accurate point of a branch that lost accuracy, the one to go on from: before an
    "accuracy lost" stop, and before the orbits that make the first "inaccurate" special point
    so (its point and the ones on either side), the last point within the accuracy a special
    point needs (relative integration error at most INTEGRATION_TOL, trivial multiplier within
    TRIVIAL_TOL of 1), and no located point (a zero of a test is no start for locating it again)."""
    join = len(branch) - (2 if branch.termination.startswith("accuracy lost") else 1)
    for sp in branch.special_points:
        if sp.status == Status.INACCURATE.label:
            join = min(join, sp.index - 2)
    error, trivial = np.asarray(branch.metadata["integration_error"]), branch.trivial_multiplier_error
    codes = np.asarray(raw.special)
    while join > 0 and (error[join] > INTEGRATION_TOL or trivial[join] > TRIVIAL_TOL or codes[join] != ORDINARY):
        join -= 1
    return max(join, 0)


def _go_on(pipeline: FieldPipeline, results: list, parts: list, lost: list, max_period: float) -> None:
    """Every branch ``lost`` ((member, branch) pairs) goes on from its last accurate point
    (:func:`_join_index`) with its integrator at twice the resolution, the branches of one
    resolution in one vmapped program; each joined branch replaces its old one in ``results``
    and ``parts``.

    The joined branch holds the points before the join, then the new ones (the join point
    corrected again at the finer resolution first), at most ``max_points`` in all; its special
    points are found on the whole of it again (those before the join are the same points)."""
    cap = int(pipeline.cycle_options.max_points)
    for problem, pairs in _by_resolution(lost, lambda i, j: _refined(parts[i][j].problem, 1)):
        joins = [_join_index(results[i].branches[j], parts[i][j].raw) for i, j in pairs]
        raws = [parts[i][j].raw for i, j in pairs]
        args = (
            _at(pipeline, problem),
            _stacked([parts[i][j].cparams for i, j in pairs]),
            _stacked([raw.z[c] for raw, c in zip(raws, joins)]),
            _stacked([raw.tangent[c] for raw, c in zip(raws, joins)]),
            _stacked([raw.z[0] for raw in raws]),
            _stacked([np.array(_first_cycle(parts[i][j])) for i, j in pairs]),
            jnp.asarray(float(max_period)),
        )
        out = keyed_call("field-segments", pipeline.store_key, _segments, args)
        out = jax.tree.map(np.asarray, out)
        for k, ((i, j), c) in enumerate(zip(pairs, joins)):
            segment = jax.tree.map(lambda a: a[k], out)
            if int(segment["raw"].count) == 0:  # the join point did not converge at the finer resolution
                continue
            old = parts[i][j]
            raw = _joined(old.raw, c, segment["raw"], cap)
            located = _joined_located(old.located, c, segment["special"], int(raw.count))
            meta = {
                **old.meta,
                "doublings": old.meta["doublings"] + 1,
                "refinements": old.meta["refinements"] + 1,
                "refined_from": [*old.meta["refined_from"], c],
            }
            parts[i][j] = _Part(problem, raw, located, old.cparams, meta)
            results[i].branches[j] = _branch(parts[i][j])


def _segments(pipeline: FieldPipeline, cparams, z0, direction, start, origin, max_period):
    """:func:`_cycles` from the points z0 (k, n + 2) along ``direction`` (k, n + 2), vmapped,
    with the step norm of the branches that began at ``start`` (k, n + 2) and their first
    cycles' (amplitude, period) ``origin`` (k, 2) (the return to the Hopf point is tested
    against them)."""
    opts = pipeline.cycle_options

    def one(p, z, d, z_start, first):
        weights = cycle_weights(z_start, pipeline.cycles.n, opts.lam_max - opts.lam_min, p[SHIFT])
        return _cycles(pipeline, p, z, d, weights, max_period, first)

    return jax.vmap(one)(cparams, z0, direction, start, origin)


def _joined(raw: RawBranch, join: int, segment: RawBranch, cap: int) -> RawBranch:
    """``raw``'s points before ``join``, then ``segment``'s (its first one at ``join``), at most
    ``cap`` points (then ending with ``Status.MAX_POINTS``); NumPy arrays of the joined count."""
    count = min(join + int(segment.count), cap)
    take = count - join

    def cat(before, after):
        return np.concatenate([np.asarray(before)[:join], np.asarray(after)[:take]])

    status = Status.MAX_POINTS if join + int(segment.count) > cap else Status(int(segment.status))
    index = np.concatenate(
        [np.where(raw.special_index < join, raw.special_index, -1), _shifted(segment.special_index, join, count)]
    )
    return RawBranch(
        z=cat(raw.z, segment.z),
        tangent=cat(raw.tangent, segment.tangent),
        newton_iters=cat(raw.newton_iters, segment.newton_iters),
        monitor=jax.tree.map(cat, raw.monitor, segment.monitor),
        count=np.asarray(count),
        status=np.asarray(int(status), dtype=np.int32),
        ds=np.asarray(segment.ds),
        special=cat(raw.special, segment.special),
        special_index=index.astype(np.int32),
        special_jacobian=np.concatenate([np.asarray(raw.special_jacobian), np.asarray(segment.special_jacobian)]),
        final=np.asarray(segment.final),
        final_converged=np.asarray(segment.final_converged),
    )


def _shifted(index, join: int, count: int):
    """Indices of a segment's points on the joined branch (−1: unused or past ``count``)."""
    index = np.asarray(index)
    moved = index + join
    return np.where((index >= 0) & (moved < count), moved, -1)


def _joined_located(located: LocatedPoints, join: int, segment: LocatedPoints, count: int) -> LocatedPoints:
    """The located points' slots of :func:`_joined`'s branch: ``located``'s before ``join``, then
    ``segment``'s, moved to their indices on the joined branch."""
    index = np.concatenate([np.where(located.index < join, located.index, -1), _shifted(segment.index, join, count)])
    cat = lambda a, b: np.concatenate([np.asarray(a), np.asarray(b)])  # noqa: E731
    return LocatedPoints(
        cat(located.kind, segment.kind),
        index,
        cat(located.z, segment.z),
        index >= 0,
        cat(located.peaks, segment.peaks),
        jax.tree.map(cat, located.extra, segment.extra),
    )


def check_batch(pipeline: FieldPipeline, params_batch: list[dict], x0) -> list[str]:
    """The sorted keys of ``params_batch``, after checking it against ``pipeline``: at least one
    member, every member a dict with the same keys and number values, every key the field reads
    among them, and ``x0`` of the field's state shape (n,); one-line ``ValueError`` naming
    what is wrong."""
    if not params_batch:
        raise ValueError("params_batch must hold at least one parameter set")
    if not all(isinstance(p, dict) for p in params_batch):
        raise ValueError("every member of params_batch must be a dict of scalars {name: value}")
    keys = sorted(params_batch[0])
    for i, p in enumerate(params_batch):
        if sorted(p) != keys:
            odd = sorted(set(p) ^ set(keys))[0]
            raise ValueError(
                f"every parameter set of params_batch must have the same keys: params_batch[{i}] "
                f"{'lacks' if odd not in p else 'adds'} {odd!r} (params_batch[0] has {', '.join(map(repr, keys))})"
            )
        for k in keys:
            if np.ndim(p[k]) != 0 or not np.issubdtype(np.asarray(p[k]).dtype, np.number):
                raise ValueError(f"params_batch[{i}][{k!r}] must be a number, got {p[k]!r}")
    n, parameter = pipeline.equilibria.n, pipeline.equilibria.parameter
    if np.shape(x0) != (n,):
        raise ValueError(f"x0 must have the pipeline's state shape ({n},) (its n), got shape {np.shape(x0)}")
    point = {**{k: jnp.asarray(float(params_batch[0][k])) for k in keys}, parameter: jnp.asarray(0.0)}
    try:
        out = jax.eval_shape(pipeline.equilibria.vector_field, jnp.zeros(n), point)
    except KeyError as err:
        key = err.args[0] if err.args else None
        if not isinstance(key, str) or key in point:
            raise
        raise ValueError(
            f"the field reads the parameter {key!r}, which the members of params_batch do not hold "
            f"(they hold {', '.join(map(repr, keys))}): add it to every member"
        ) from None
    if getattr(out, "shape", None) != (n,):
        raise ValueError(f"the field must return an array of the state's shape ({n},) (the pipeline's n), got {out}")
    return keys


def _start_of(pipeline: FieldPipeline, x0, start):
    """The equilibria's start ``(z0, direction)``: ``(x0, lam_min)`` along e_λ, or ``start``
    checked."""
    if start is None:
        return equilibrium_start(np.asarray(x0, dtype=float), float(pipeline.eq_options.lam_min))
    return point_and_tangent(*start, pipeline.equilibria.n + 1, "start's ", " (x, λ)")


def _sweep_once(pipeline: FieldPipeline, params_batch: list[dict], x0, max_period: float, start=None):
    if not max_period > 0:
        raise ValueError(f"max_period must be > 0, got {max_period}")
    keys = check_batch(pipeline, params_batch, x0)
    z0, direction = _start_of(pipeline, x0, start)
    size = len(params_batch)
    padded = 1 << (size - 1).bit_length()  # powers of two: few batch sizes, few compilations
    rows = list(params_batch) + [params_batch[-1]] * (padded - size)
    stacked = {k: jnp.asarray([float(p[k]) for p in rows], dtype=jnp.float64) for k in keys}
    out = _batch(pipeline, stacked, jnp.asarray(z0), jnp.asarray(direction), jnp.asarray(float(max_period)))
    out = jax.tree.map(np.asarray, out)
    members = [_member_result(pipeline, params_batch[i], jax.tree.map(lambda a: a[i], out)) for i in range(size)]
    return [r for r, _ in members], [p for _, p in members]


__all__ = [
    "FieldPipeline",
    "FieldResult",
    "ShiftedField",
    "cycle_options",
    "cycle_settings",
    "field_pipeline",
    "check_batch",
    "field_sweep",
    "range_settings",
]


def restart_cycles(
    pipeline: FieldPipeline,
    branch,
    point,
    *,
    max_period: float = math.inf,
    refine: int = 2,
):
    """The cycles of a branch continued again from one of its special points, the way it went
    there, as AUTO-07p restarts from a labelled solution: typically with other settings (a wider
    range, more points, other steps: ``pipeline``'s cycle options; another period bound).

    ``branch`` may be the one in memory or one read back by :meth:`Branch.load
    <wingrock_jax.branch.Branch.load>` in another process: its metadata holds what the restart
    needs (the member's parameters, its Hopf equilibrium, its first cycle, its resolution), and
    the two restarts are the same. The continuation is the one that carries a branch on at a
    finer resolution (:func:`field_sweep`'s refinement): single shooting under the pipeline's
    phase condition, at the resolution the branch ended at, the same special points located on
    the way, and where it loses accuracy it goes on at twice the resolution, up to ``refine``
    times. Its test of a return to the Hopf point measures against the first cycle of the
    original branch.

    **Arguments:**
    - ``pipeline``: the :func:`field_pipeline` of the field (the range and steps may differ
      from the original run's).
    - ``branch``: a :class:`~wingrock_jax.branch.Branch` of cycles from :func:`field_sweep` or
      from this function.
    - ``point``: one of its ``special_points`` (its ``z`` and ``extra["tangent"]``).
    - ``max_period``: a stop, in the field's time unit.
    - ``refine``: how many more times it may double the resolution, in [0, 4].

    **Returns:** the :class:`~wingrock_jax.branch.Branch` of cycles, its first point the restart
    point corrected again; or None where that cycle does not converge.

    **Raises:** ``ValueError`` for a branch whose metadata lacks what a restart needs (not one
    of :func:`field_sweep`), or a point without ``z`` or tangent.
    """
    meta = branch.metadata
    missing = [k for k in ("params", "hopf_equilibrium", "first_cycle", "doublings") if k not in meta]
    if missing:
        raise ValueError(
            f"branch's metadata holds no {', '.join(map(repr, missing))}: restart a branch of field_sweep or restart_cycles"
        )
    z, tangent = point_start(point)
    return restart_from_values(
        pipeline,
        meta["params"],
        meta["hopf_equilibrium"],
        z,
        tangent,
        meta["first_cycle"],
        max_period=max_period,
        doublings=int(meta["doublings"]),
        refine=refine,
    )


def restart_from_values(
    pipeline: FieldPipeline,
    params: dict,
    hopf_x,
    z,
    tangent,
    first_cycle,
    *,
    max_period: float = math.inf,
    doublings: int = 0,
    refine: int = 2,
):
    """:func:`restart_cycles` from the values it reads off a branch (``wingrock continue --from``
    reads them off a saved document).

    **Arguments:**
    - ``pipeline``, ``max_period``, ``refine``: as :func:`restart_cycles`.
    - ``params``: the member's parameters (a dict of floats; the continued one is ignored).
    - ``hopf_x``: (n,) the equilibrium at the Hopf point the branch was born at: its states are
      measured from it (as a :func:`field_sweep` branch's ``x0`` and ``peaks`` are).
    - ``z``: (n + 2,) the cycle (x0 − x_H, T, λ): a special point's ``z``.
    - ``tangent``: (n + 2,) the branch's tangent there (a special point's ``extra["tangent"]``):
      the first step goes along it, so that the branch goes on the way it went.
    - ``first_cycle``: (2,) the (amplitude, period) of the branch's first cycle from its Hopf point,
      for its test of a return there (amplitude: the peak Euclidean distance from x_H over the
      orbit; a branch's ``metadata["first_cycle"]``).
    - ``doublings``: the doublings of the pipeline's resolution to continue at (the branch's
      ``metadata["doublings"]``: the resolution it ended at).

    **Returns:** as :func:`restart_cycles`; the branch's metadata carries ``first_cycle`` on.

    **Raises:** ``ValueError`` for ``z``, ``tangent`` or ``first_cycle`` of the wrong shape or not
    finite, or a zero tangent.
    """
    z, tangent = point_and_tangent(z, tangent, pipeline.cycles.n + 2)
    first_cycle = first_cycle_values(first_cycle)
    values = {"z": z, "tangent": tangent, "first_cycle": first_cycle}
    if not (isinstance(refine, int) and 0 <= refine <= 4):
        raise ValueError(f"refine must be an integer in [0, 4], got {refine!r}")
    problem = _refined(pipeline.cycles, int(doublings))
    cparams = {**{k: jnp.asarray(float(v)) for k, v in params.items()}, SHIFT: jnp.asarray(hopf_x, dtype=jnp.float64)}
    one = {k: jnp.asarray(v)[None] for k, v in values.items()}
    args = (
        _at(pipeline, problem),
        jax.tree.map(lambda v: v[None], cparams),
        one["z"],
        one["tangent"],
        one["z"],
        one["first_cycle"],
        jnp.asarray(float(max_period)),
    )
    out = jax.tree.map(lambda a: np.asarray(a)[0], keyed_call("field-segments", pipeline.store_key, _segments, args))
    meta = {
        "hopf_equilibrium": [float(v) for v in np.asarray(hopf_x)],
        "parameter": pipeline.cycles.parameter,
        "params": {k: float(v) for k, v in params.items()},
        "first_cycle": [float(v) for v in first_cycle],
        "doublings": int(doublings),
        "refinements": 0,
        "refined_from": [],
    }
    part = _Part(problem, out["raw"], out["special"], cparams, meta)
    result = FieldResult(dict(params), {}, [], 0, [_branch(part)])
    if result.branches[0] is not None:
        _refine(pipeline, [result], [[part]], max_period, refine)
    return result.branches[0]
