"""Batch detuning sweeps: whole periodic branches for many (ω, δ, ε) in one compiled program.

Every member of a batch of oscillator parameter sets (one model) runs the whole-branch program
of :mod:`wingrock_jax.branch_program` (Hopf point, start, continuation, stability, folds, jump)
under ``jax.vmap`` and, through ``shard_map``, with the batch split over every device JAX sees.
A member that fails (no Hopf point, a start that does not converge, a branch that ends early)
keeps its own status and does not stop the others: its start is replaced by NaN, which ends its
continuation after a few rejected steps. Batches are padded to a bucket size (a power of two
times the device count) so that a new batch size rarely recompiles.

Large sweeps on several GPUs or hosts: start every process with ``jax.distributed.initialize()``
(coordinator address, process count and id from the arguments or the cluster's environment)
before calling :func:`sweep`, with the same arguments in every process. The mesh then spans all
devices of all hosts; each process feeds its own shards of the batch and the results are
gathered to every process (README, "Batch detuning sweeps").
"""

import dataclasses
import math

import equinox as eqx
import jax
import numpy as np
from jax.sharding import NamedSharding, PartitionSpec

from .branch_program import (
    BATCH_AXIS,
    OK,
    OUTCOME_MESSAGES,
    Config,
    branch_from_output,
    configure,
    mesh,
    run,
)
from .continuation import ContinuationOptions, Status
from .models import get_model, wing_rock_params
from .orbit import cycle_near_fold, quasi_static_jumps
from .periodic import STABILITY_TOL
from .shooting import PeriodicOrbitProblem
from .stability_loss import first_loss
from .validation import check_alpha_window, check_parameter_values, round_significant
from .wing_rock import N_STEPS, default_options

NO_LARGE_CYCLE = (
    "no stable large cycle at the jump α in the α window (the branch leaves the window before it "
    "turns stable)"
)  # a record's missing_reason where hysteresis width and jump size are unknown
NO_LOWER_FOLD = (
    "no fold of the large cycles in the α window: they reach below its lower bound, and so does the hysteresis"
)  # missing_reason of a simulated jump (its size is known) whose hysteresis width is not
DEFAULT_CHUNK = 256  # members per compiled call; longer sweeps run in chunks with a progress bar
MAX_SHARD = 8  # members per device per call when sharded (see sweep(): larger shards stalled)
JUMP_STEP_DEG = 0.005  # α step (resolution) of the quasi-static jump simulations
JUMP_COARSE_STEP_DEG = 0.05  # their first, coarse pass



def bucket_size(n: int, n_devices: int = 1) -> int:
    """Padded batch size: ``n_devices`` times the next power of two of ``ceil(n / n_devices)``."""
    per = -(-int(n) // int(n_devices))
    return int(n_devices) * (1 << max(per - 1, 0).bit_length())


@dataclasses.dataclass
class SweepResult:
    """Results of :func:`sweep` for B members (NumPy arrays, leading axis B).

    ``omega``, ``delta``, ``eps`` (B,) the parameter sets; ``hopf_alpha_deg``, ``hopf_frequency``
    [rad/s], ``lyapunov`` (B,); ``outcome`` (B,) an ``OUTCOME_MESSAGES`` code; ``raw``: dict of
    the batched continuation buffers (``z`` (B, cap, n + 2) with λ = α [deg], ``tangent``,
    ``monitor``, ``count``, ``status``); ``fold_*`` (B, max_folds, ...) padded fold slots in branch
    order (``fold_index`` -1 when unused, ``fold_ok`` located and inside its bracket);
    ``n_fold_brackets`` (B,) folds detected (more than ``max_folds`` means some were dropped);
    ``jump_alpha_deg``, ``has_jump``, ``upper_z``, ``upper_ok``, ``upper_peaks`` [rad]: the stable
    large cycle at the jump α. ``model`` and ``config`` (problem, options, fold slots) describe
    the run.
    """

    model: str
    config: Config
    omega: np.ndarray
    delta: np.ndarray
    eps: np.ndarray
    data: dict

    @property
    def problem(self) -> PeriodicOrbitProblem:
        return self.config.problem

    @property
    def max_folds(self) -> int:
        return self.config.max_folds

    def __len__(self) -> int:
        return int(self.omega.shape[0])

    def __getattr__(self, name):
        data = self.__dict__.get("data", {})
        if name in data:
            return data[name]
        raise AttributeError(name)

    def termination(self, i: int) -> str:
        """Why member ``i`` ended: the start failure, or the continuation's Status message."""
        outcome = int(self.data["outcome"][i])
        if outcome != OK:
            return OUTCOME_MESSAGES[outcome]
        return Status(int(self.data["raw"]["status"][i])).message

    def record(self, i: int, simulate_jump: bool = True) -> dict:
        """The sweep record of member ``i`` (degrees, seconds). Where the hysteresis width or
        jump size is None, ``missing_reason`` says why (the start failure, :data:`NO_LARGE_CYCLE`,
        :data:`NO_LOWER_FOLD`, or a large cycle next to its fold that was not found).

        ``"first_loss"``: where the small attractor first loses stability, and of which type
        (:func:`wingrock_jax.stability_loss.first_loss`; a torus or period-doubling α is
        interpolated between branch points, ``"located": false``, about 0.002 deg off).
        ``"jump_from"`` says where ``jump_alpha_deg`` comes from: "hopf" or "fold" when the small
        attractor is lost there; where it is lost earlier, at a torus or period-doubling point
        (the motion may linger near it, so the jump lies between that point and the fold),
        "simulation": a quasi-static simulation (:func:`wingrock_jax.orbit.quasi_static_jumps`,
        final steps of ``JUMP_STEP_DEG``, ``"jump_resolution_deg"``) gives the jump α, the large
        cycle's peak roll, the jump size and the hysteresis width; with ``simulate_jump=False``
        the fold instead, "fold_upper_bound"."""
        return self._records([i], simulate_jump)[0]

    def records(self, simulate_jumps: bool = True) -> list[dict]:
        """One sweep record per member, in input order (see :meth:`record`). The members that
        need a jump simulation run through one batched program (the 64-member design grid has
        ten: 0.2 s warm, about 3 s with its compilation, on 2 CPU cores; README, "Batch detuning
        sweeps")."""
        return self._records(range(len(self)), simulate_jumps)

    def _records(self, members, simulate: bool) -> list[dict]:
        pairs = [self._fold_record(i) for i in members]
        todo = [(i, rec, loss) for i, (rec, loss) in zip(members, pairs) if rec.get("jump_from") == "fold_upper_bound"]
        if simulate and todo:
            self._simulated_jumps(todo)
        return [rec for rec, _ in pairs]

    def _fold_record(self, i: int) -> tuple[dict, dict | None]:
        """Member ``i``'s record with the jump at the Hopf point or the fold, and its first loss
        of stability (with the branch index ``"index"`` of the last stable point before it)."""
        d = self.data
        params = {"omega": float(self.omega[i]), "delta": float(self.delta[i]), "eps": float(self.eps[i])}
        rec = {"params": params, "termination": self.termination(i)}
        if int(d["outcome"][i]) != OK:
            rec.update(folds=[], hysteresis_width_deg=None, jump=None, jump_size_deg=None, hopf=None,
                       missing_reason=rec["termination"])
            return rec, None
        n = self.problem.n
        folds = []
        for s in range(self.max_folds):
            if int(d["fold_index"][i, s]) < 0:
                continue
            z, pk = d["fold_z"][i, s], d["fold_peaks"][i, s]
            folds.append(
                {
                    "alpha_deg": float(z[n + 1]),
                    "period_s": float(z[n]),
                    "peak_roll_deg": math.degrees(float(pk[1])),
                    "peak_beta_deg": math.degrees(float(pk[0])),
                    "status": "converged" if bool(d["fold_ok"][i, s]) else "guess",
                }
            )
        subcritical = float(d["lyapunov"][i]) > 0
        rec["hopf"] = {
            "alpha_deg": float(d["hopf_alpha_deg"][i]),
            "frequency_rad_s": float(d["hopf_frequency"][i]),
            "period_s": 2.0 * math.pi / float(d["hopf_frequency"][i]),
            "lyapunov_coefficient": float(d["lyapunov"][i]),
            "criticality": "subcritical" if subcritical else "supercritical",
        }
        rec["folds"] = folds
        rec["folds_dropped"] = max(int(d["n_fold_brackets"][i]) - self.max_folds, 0)
        jump = bool(d["has_jump"][i])
        rec["jump"] = jump
        if not jump:
            rec["hysteresis_width_deg"] = 0.0
            rec["jump_size_deg"] = 0.0
            rec["jump_alpha_deg"] = None
            return rec, None
        jump_alpha = float(d["jump_alpha_deg"][i])
        rec["jump_alpha_deg"] = jump_alpha
        rec["jump_at"] = "hopf" if subcritical else "fold"
        raw = d["raw"]
        loss = first_loss(raw["z"][i][:, -1], raw["monitor"]["multipliers"][i], subcritical=subcritical,
                          hopf_alpha_deg=rec["hopf"]["alpha_deg"], count=int(raw["count"][i]))
        located = loss is not None and loss["type"] in ("hopf", "fold")  # else interpolated
        if loss is not None and loss["type"] == "fold" and folds:
            loss["alpha_deg"] = folds[0]["alpha_deg"]  # the located fold
        rec["first_loss"] = None if loss is None else {"type": loss["type"], "alpha_deg": loss["alpha_deg"], "located": located}
        rec["jump_from"] = rec["jump_at"] if loss is None or loss["type"] in ("hopf", "fold") else "fold_upper_bound"
        if not bool(d["upper_ok"][i]) and subcritical and folds:
            self._large_cycle_near_fold(i, rec)
            return rec, loss
        if not bool(d["upper_ok"][i]):
            rec["hysteresis_width_deg"] = None
            rec["jump_size_deg"] = None
            rec["missing_reason"] = NO_LARGE_CYCLE
            return rec, loss
        small_roll = 0.0 if subcritical else folds[0]["peak_roll_deg"]
        rec["jump_size_deg"] = math.degrees(float(d["upper_peaks"][i, 1])) - small_roll
        rec["upper_peak_roll_deg"] = math.degrees(float(d["upper_peaks"][i, 1]))
        rec["hysteresis_width_deg"] = max(jump_alpha - folds[-1]["alpha_deg"], 0.0) if folds else 0.0
        return rec, loss

    def _large_cycle_near_fold(self, i: int, rec: dict) -> None:
        """Width and jump size of a subcritical member ``i`` whose large cycle at the Hopf α was
        not found by the branch program: just past a Bautin point it lies a hair past its fold
        (1.7e-5 deg at ω = 4.345), where Newton at fixed α does not converge. The stable arc
        beyond the last fold still attracts there, so the width is the Hopf α minus that fold's
        α, and the cycle comes from :func:`~wingrock_jax.orbit.cycle_near_fold` (roll pinned)."""
        d, raw, n = self.data, self.data["raw"], self.problem.n
        roll = get_model(self.model).roll_index
        alpha = rec["jump_alpha_deg"]
        slot = max(s for s in range(self.max_folds) if int(d["fold_index"][i, s]) >= 0)
        z_fold, k_fold = d["fold_z"][i, slot], int(d["fold_index"][i, slot])
        lam, count = raw["z"][i][:, -1], int(raw["count"][i])
        stable = np.all(np.abs(raw["monitor"]["multipliers"][i][:, 1:]) < 1.0 + STABILITY_TOL, axis=1)
        beyond = [k for k in range(k_fold + 1, count) if lam[k] >= alpha]
        rec["hysteresis_width_deg"] = max(alpha - z_fold[n + 1], 0.0)
        z = None
        if beyond and np.all(stable[k_fold + 1 : beyond[0] + 1]):
            params = wing_rock_params(14.3, self.omega[i], self.delta[i], self.eps[i])
            z = cycle_near_fold(self.problem, params, alpha, z_fold, raw["z"][i][beyond[0]], roll)
        if z is None:
            rec["jump_size_deg"] = None
            rec["missing_reason"] = (
                f"the stable large cycle at the jump α lies {alpha - z_fold[n + 1]:.2g} deg past its fold, "
                "where it was not found (Newton with the roll pinned failed)")
            return
        rec["upper_peak_roll_deg"] = math.degrees(abs(float(z[roll])))  # p(0) = 0: φ(0) is the roll extremum
        rec["jump_size_deg"] = rec["upper_peak_roll_deg"]  # from rest

    def _simulated_jumps(self, todo) -> None:
        """Fill in the jumps of ``todo`` = [(member, record, first loss), ...] from one batched
        quasi-static simulation (:func:`~wingrock_jax.orbit.quasi_static_jumps`), each started
        on the small cycle at the last stable branch point before its loss, at the fine-grid α
        just below the loss, and run up to the fold."""
        raw, n = self.data["raw"], self.problem.n
        roll = get_model(self.model).roll_index
        members = [i for i, _, _ in todo]
        ks = [loss["index"] for _, _, loss in todo]
        small = [float(raw["monitor"]["peaks"][i][k, roll]) for i, k in zip(members, ks)]
        out = quasi_static_jumps(
            self.problem,
            _stack_params(self.omega[members], self.delta[members], self.eps[members]),
            [round(math.floor(loss["alpha_deg"] / JUMP_STEP_DEG) * JUMP_STEP_DEG, 9) for _, _, loss in todo],
            [raw["z"][i][k, :n] for i, k in zip(members, ks)],
            small,
            [rec["jump_alpha_deg"] + JUMP_STEP_DEG for _, rec, _ in todo],
            index=roll, coarse_step=JUMP_COARSE_STEP_DEG, fine_step=JUMP_STEP_DEG,
        )
        for b, (_, rec, _) in enumerate(todo):  # b: position in the batch
            rec["jump_resolution_deg"] = JUMP_STEP_DEG
            alpha = float(out["lam_jump"][b])
            if not math.isfinite(alpha):  # no jump seen up to the fold: keep the fold's values
                rec["jump_note"] = "the quasi-static simulation did not jump before the fold; jump α from the fold"
                rec["jump_from"] = "fold"
                continue
            after = math.degrees(float(out["peak_after"][b]))
            rec["jump_from"] = "simulation"
            rec["jump_alpha_deg"] = round(alpha, 9)  # on the step grid, without float noise
            rec["upper_peak_roll_deg"] = after
            rec["jump_size_deg"] = after - math.degrees(small[b])  # from the small cycle at its loss
            rec.pop("missing_reason", None)
            if len(rec["folds"]) < 2:  # the small cycle's fold only
                rec["hysteresis_width_deg"] = None
                rec["missing_reason"] = NO_LOWER_FOLD
            else:
                rec["hysteresis_width_deg"] = max(alpha - rec["folds"][-1]["alpha_deg"], 0.0)

    def branch(self, i: int):
        """Member ``i``'s branch as a :class:`~wingrock_jax.branch.Branch`, its folds located
        (the same object :func:`~wingrock_jax.branch_program.wing_rock_branch` returns)."""
        out = jax.tree.map(lambda a: a[i], self.data)
        params = wing_rock_params(14.3, self.omega[i], self.delta[i], self.eps[i])
        record = self.record(i, simulate_jump=False)
        meta = {"model": self.model, "params": record["params"], "hopf": record["hopf"]}
        return branch_from_output(self.config, params, out, get_model(self.model).state_names, meta)


def _validated_batch(omega, delta, eps):
    arrays = [np.atleast_1d(np.asarray(v, dtype=float)) for v in (omega, delta, eps)]
    try:
        arrays = np.broadcast_arrays(*arrays)
    except ValueError:
        raise ValueError(
            f"omega, delta and eps must have one length (or length 1), got {', '.join(str(a.size) for a in arrays)}"
        ) from None
    if arrays[0].ndim != 1 or arrays[0].size == 0:
        raise ValueError("omega, delta and eps must be non-empty 1-D sequences")
    check_parameter_values(dict(zip(("omega", "delta", "eps"), arrays)))
    return [np.ascontiguousarray(a) for a in arrays]


def _stack_params(omega, delta, eps):
    base = wing_rock_params(14.3)
    batch = jax.tree.map(lambda leaf: np.broadcast_to(np.asarray(leaf), (omega.size,) + np.shape(leaf)).copy(), base)
    return eqx.tree_at(lambda p: (p.omega, p.delta, p.eps), batch, (omega, delta, eps))


def _to_device(leaves, devices):
    """Leaves (batch axis first) split along the batch axis over ``devices``."""
    if len(devices) == 1:
        return jax.device_put(leaves, devices[0])
    batch = NamedSharding(mesh(devices), PartitionSpec(BATCH_AXIS))
    return [jax.make_array_from_callback(x.shape, batch, lambda index, x=x: x[index]) for x in leaves]


def _to_host(tree):
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        tree = multihost_utils.process_allgather(tree, tiled=True)
    return jax.tree.map(np.asarray, tree)


def sweep(
    omega,
    delta=0.2,
    eps=1.0,
    *,
    model: str = "augmented",
    alpha_min_deg: float = 12.0,
    alpha_max_deg: float = 16.5,
    options: ContinuationOptions | None = None,
    n_steps: int = N_STEPS,
    max_folds: int = 2,
    devices=None,
    chunk_size: int = DEFAULT_CHUNK,
    progress: bool = False,
) -> SweepResult:
    """Periodic branches, folds and jumps for a batch of oscillator parameter sets.

    **Arguments:**
    - ``omega`` [rad/s], ``delta`` [1/s], ``eps`` [1/(rad·s)]: 1-D sequences of one length, or
      scalars / length-1 sequences broadcast to it (member i is ``(omega[i], delta[i], eps[i])``;
      for a grid product see :func:`grid`).
    - ``model``: "augmented" (or "lateral", which ignores the oscillator).
    - ``alpha_min_deg``, ``alpha_max_deg``: the α window [deg] of every branch.
    - ``options``: continuation settings (default: :func:`wingrock_jax.wing_rock.default_options`,
      the single-branch settings, so members equal :func:`~wingrock_jax.branch_program.wing_rock_branch`).
    - ``max_folds``: fold slots per member (folds beyond it are counted, not located).
    - ``devices``: devices to shard the batch over (default ``jax.devices()``, all hosts).
    - ``chunk_size``: members per compiled call (rounded to a bucket); longer sweeps run chunk
      by chunk, with a rich progress bar when ``progress``. On several devices at most
      ``MAX_SHARD`` members per device per call. ``chunk_size=1`` on one device runs the members
      one after another through the unbatched program of
      :func:`~wingrock_jax.branch_program.wing_rock_branch` (the same compiled program when
      ``max_folds`` is ``branch_program.MAX_FOLDS``): on a CPU that is as fast per member as a
      batch (``vmap`` does the batch's arithmetic member by member) and compiles nothing new.

    **Returns:** a :class:`SweepResult` (``.records()`` gives the sweep records).
    """
    alpha_min_deg, alpha_max_deg = check_alpha_window(alpha_min_deg, alpha_max_deg)
    get_model(model)
    omega, delta, eps = _validated_batch(omega, delta, eps)
    if int(max_folds) < 1:
        raise ValueError(f"max_folds must be >= 1, got {max_folds}")
    if int(chunk_size) < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
    options = options or default_options(alpha_min_deg, alpha_max_deg)
    config, guess = configure(model, "p", n_steps, options, int(max_folds))
    devices = tuple(devices or jax.devices())
    total = omega.size
    if len(devices) > 1:
        # Workaround: on 2 forced CPU host devices a shard of 32 members never finished, while
        # shards of 8 run (and equal the unsharded results to 1e-14). Cause not found yet.
        chunk_size = min(int(chunk_size), MAX_SHARD * len(devices))
    unbatched = int(chunk_size) == 1 and len(devices) == 1
    chunk = min(bucket_size(min(int(chunk_size), total), len(devices)), bucket_size(total, len(devices)))
    starts = list(range(0, total, chunk))
    pieces = []
    bar = _progress(progress and len(starts) > 1, len(starts))
    for lo in starts:
        if unbatched:
            params = wing_rock_params(14.3, omega[lo], delta[lo], eps[lo])
            pieces.append(jax.tree.map(lambda a: np.asarray(a)[None], run(config, None, (params, guess))))
        else:
            hi = min(lo + chunk, total)
            size = bucket_size(hi - lo, len(devices)) if len(starts) == 1 else chunk
            pad = np.r_[np.arange(lo, hi), np.full(size - (hi - lo), hi - 1)]  # pad with copies
            batch_guess = jax.tree.map(lambda a: np.broadcast_to(a, (size,) + np.shape(a)).copy(), guess)
            args = (_stack_params(omega[pad], delta[pad], eps[pad]), batch_guess)
            out = _to_host(run(config, devices, args, place=lambda leaves: _to_device(leaves, devices)))
            pieces.append(jax.tree.map(lambda a: a[: hi - lo], out))
        if bar is not None:
            bar[0].advance(bar[1])
    if bar is not None:
        bar[0].stop()
    data = jax.tree.map(lambda *xs: np.concatenate(xs), *pieces)
    return SweepResult(model=model, config=config, omega=omega, delta=delta, eps=eps, data=data)


def _progress(enabled: bool, total: int):
    if not enabled:
        return None
    from rich.console import Console
    from rich.progress import Progress

    bar = Progress(console=Console(stderr=True), transient=True)
    task = bar.add_task("sweep chunks", total=total)
    bar.start()
    return bar, task


def grid(omega, delta=(0.2,), eps=(1.0,)):
    """The grid product of three value lists as flat (omega, delta, eps) arrays, ω fastest.

    Order: for each ε, for each δ, every ω (so ``reshape(len(eps), len(delta), len(omega))``
    gives the grid back). Values are rounded to 12 significant digits
    (:func:`~wingrock_jax.validation.round_significant`), so a ``numpy.linspace`` grid gives
    records without float noise.
    """
    tidy = [np.array([round_significant(v) for v in np.atleast_1d(values)]) for values in (eps, delta, omega)]
    e, d, w = np.meshgrid(*tidy, indexing="ij")
    return w.ravel(), d.ravel(), e.ravel()
