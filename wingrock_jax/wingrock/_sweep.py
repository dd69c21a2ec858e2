"""Batch detuning sweeps: whole periodic branches for many (ω, δ, ε) in few compiled programs.

Every member of a batch of oscillator parameter sets (one model) runs the whole-branch program
of :mod:`wingrock_jax.wingrock.branch_program` (Hopf point, start, continuation, stability, folds, jump)
under ``jax.vmap``, in blocks of ``chunk_size`` members. One worker thread per device feeds its
device the next block as soon as the last one is done (on a CPU, one device per core:
:func:`wingrock_jax.use_all_cores`), so a slow block holds up only its own device. A member that
fails (no Hopf point, a start that does not converge, a branch that ends early) keeps its own
status and does not stop the others: its start is replaced by NaN, which ends its continuation
after a few rejected steps. Blocks are padded to a bucket size (a power of two) so that a new
batch size rarely recompiles.

Several processes or hosts: start every process with ``jax.distributed.initialize()`` (on CPUs
with ``jax_cpu_collectives_implementation = "gloo"``) before calling :func:`sweep`, with the same
arguments in every process. Each process computes its share of every round of blocks on its own
devices and the rounds are gathered to every process (docs: "A detuning sweep on every core and
across machines").
"""

import collections
import concurrent.futures
import contextlib
import dataclasses
import math
import queue

import equinox as eqx
import jax
import numpy as np

from .._continuation import ContinuationOptions
from ..bifurcations import KINDS
from ..console import progress as show_progress
from ..periodic import is_stable
from ..records import ending
from ..results import Status
from ..shooting import PeriodicOrbitProblem
from ..validation import as_real, round_significant
from .branch_program import (
    Config,
    branch_from_output,
    configure,
    run,
)
from .jump import hysteresis_width
from .models import get_model, wing_rock_params
from .orbit import cycle_near_fold, quasi_static_jumps
from .problem import N_STEPS, default_options
from .ranges import check_alpha_window, check_parameter_values
from .records import cycle_record, hopf_record_from_values, loss_record
from .stability_loss import first_loss

NO_LARGE_CYCLE = (
    "no stable large cycle at the jump α in the α window (the branch leaves the window before it "
    "turns stable)"
)  # a record's missing_reason where hysteresis width and jump size are unknown
NO_LOWER_FOLD = "no fold of the large cycles in the α window: they reach below its lower bound, and so does the hysteresis"  # missing_reason of a simulated jump (its size is known) whose hysteresis width is not
# Members per compiled call (a block). Small blocks of neighbouring parameter sets waste few lanes:
# under vmap every member of a block runs until its longest branch ends.
DEFAULT_CHUNK = 16
JUMP_STEP_DEG = 0.005  # α step (resolution) of the quasi-static jump simulations
JUMP_COARSE_STEP_DEG = 0.05  # their first, coarse pass


def bucket_size(n: int, n_devices: int = 1) -> int:
    """Padded batch size: ``n_devices`` times the next power of two of ``ceil(n / n_devices)``."""
    per = -(-int(n) // int(n_devices))
    return int(n_devices) * (1 << max(per - 1, 0).bit_length())


@dataclasses.dataclass
class SweepResult:
    """Results of :func:`sweep` for B members (NumPy arrays, leading axis B); ``len(result)`` is B.

    Read it member by member with :meth:`records` (JSON-ready records in degrees and seconds) or
    :meth:`branch` (a full :class:`~wingrock_jax.branch.Branch`). Every key of ``data`` reads as
    an attribute too (``result.hopf_alpha_deg``); ``problem`` and ``max_folds`` are the
    config's.

    **Attributes:**
    - ``model``: the model's name.
    - ``config``: the run's problem, continuation options and fold slots.
    - ``omega``, ``delta``, ``eps``: (B,) the parameter sets [rad/s, 1/s, 1/(rad·s)].
    - ``data``: the batched outputs: ``hopf_alpha_deg``, ``hopf_frequency`` [rad/s],
      ``lyapunov_coefficient`` (B,); ``outcome`` (B,) a :class:`~wingrock_jax.results.Status` code
      (``CONVERGED``, ``HOPF_FAILED``, ``START_FAILED``); ``raw``: the batched
      :class:`~wingrock_jax.RawBranch` (``z`` (B, cap, n + 2) with λ = α [deg],
      ``tangent``, ``monitor``, ``count``, ``status``); ``points``: the batched
      :class:`~wingrock_jax.bifurcations.LocatedPoints` (B, max_folds, ...), padded
      special-point slots, the folds first in branch order (``kind`` the slot's kind code,
      ``index`` the point's index on the branch, -1 when unused, ``ok`` a used slot);
      ``n_fold_brackets`` (B,) folds detected, located or not (more than ``max_folds`` means
      some were dropped); ``jump_alpha_deg``,
      ``has_jump``, ``upper_z``, ``upper_ok``, ``upper_peaks`` [rad]: the stable large cycle at
      the jump α.
    """

    model: str
    config: Config
    omega: np.ndarray
    delta: np.ndarray
    eps: np.ndarray
    data: dict

    @property
    def problem(self) -> PeriodicOrbitProblem:
        """The shooting problem every member was computed with."""
        return self.config.problem

    @property
    def max_folds(self) -> int:
        """The number of special-point slots per member."""
        return self.config.max_folds

    def __len__(self) -> int:
        return int(self.omega.shape[0])

    def __getattr__(self, name):
        data = self.__dict__.get("data", {})
        if name in data:
            return data[name]
        raise AttributeError(name)

    def termination(self, i: int) -> str:
        """Why member ``i`` ended.

        **Arguments:**
        - ``i``: the member's index, in input order.

        **Returns:** the start failure's or the continuation's
        :class:`~wingrock_jax.results.Status` message.
        """
        outcome = Status(int(self.data["outcome"][i]))
        if outcome != Status.CONVERGED:
            return outcome.message
        return Status(int(self.data["raw"].status[i])).message

    def record(self, i: int, simulate_jump: bool = True) -> dict:
        """The sweep record of member ``i``, in degrees and seconds.

        Where the hysteresis width or jump size is None, ``missing_reason`` says why (the start
        failure, :data:`NO_LARGE_CYCLE`, :data:`NO_LOWER_FOLD`, or a large cycle next to its fold
        that was not found). ``"first_loss"``: where the small attractor first loses stability, and of which type
        (:func:`wingrock_jax.wingrock.stability_loss.first_loss`; a torus or period-doubling α is
        interpolated between branch points, ``"located": false``, about 0.002 deg off).
        ``"jump_from"`` says where ``jump_alpha_deg`` comes from: "hopf" or "fold" when the small
        attractor is lost there; where it is lost earlier, at a torus or period-doubling point
        (the motion may linger near it, so the jump lies between that point and the fold),
        "simulation": a quasi-static simulation (:func:`wingrock_jax.wingrock.orbit.quasi_static_jumps`,
        final steps of ``JUMP_STEP_DEG``, ``"jump_resolution_deg"``) gives the jump α, the large
        cycle's peak roll, the jump size and the hysteresis width; with ``simulate_jump=False``
        the fold instead, "fold_upper_bound".

        **Arguments:**
        - ``i``: the member's index, in input order.
        - ``simulate_jump``: simulate the jump where the small attractor is lost before its fold;
          ``False`` keeps the fold as an upper bound.

        **Returns:** the record, a JSON-ready dict (the fields: docs, "Outputs, field by field").
        """
        return self._records([i], simulate_jump)[0]

    def records(self, simulate_jumps: bool = True) -> list[dict]:
        """One sweep record per member, in input order (see :meth:`record`).

        **Arguments:**
        - ``simulate_jumps``: simulate the jump of the members whose small attractor is lost at a
          torus or period-doubling point before its fold (all such members in one batched
          program); ``False`` keeps the fold as an upper bound (``"fold_upper_bound"``).

        **Returns:** a list of dicts, one per member, in degrees and seconds (the fields:
        docs, "Outputs, field by field").
        """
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
        rec = {"params": params, **ending(self.termination(i))}
        if int(d["outcome"][i]) != Status.CONVERGED:
            rec.update(
                folds=[],
                hysteresis_width_deg=None,
                jump=None,
                jump_size_deg=None,
                hopf=None,
                missing_reason=rec["termination"],
            )
            return rec, None
        n, slots = self.problem.n, d["points"]
        folds = []
        for s in range(self.max_folds):
            if int(slots.index[i, s]) < 0 or KINDS[int(slots.kind[i, s])] != "fold":
                continue
            z = slots.z[i, s]
            status = (Status.CONVERGED if bool(slots.ok[i, s]) else Status.GUESS).label
            folds.append({**cycle_record(z[n + 1], z[n], slots.peaks[i, s], self.model), "status": status})
        subcritical = float(d["lyapunov_coefficient"][i]) > 0
        rec["hopf"] = hopf_record_from_values(
            d["hopf_alpha_deg"][i], d["hopf_frequency"][i], d["lyapunov_coefficient"][i]
        )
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
        loss = first_loss(
            raw.z[i][:, -1],
            raw.monitor["multipliers"][i],
            subcritical=subcritical,
            hopf_alpha_deg=rec["hopf"]["alpha_deg"],
            count=int(raw.count[i]),
        )
        located = loss is not None and loss["type"] in ("hopf", "fold")  # else interpolated
        if loss is not None and loss["type"] == "fold" and folds:
            loss["alpha_deg"] = folds[0]["alpha_deg"]  # the located fold
        rec["first_loss"] = loss_record(
            None if loss is None else {"type": loss["type"], "alpha_deg": loss["alpha_deg"], "located": located}
        )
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
        upper_roll = cycle_record(jump_alpha, 0.0, d["upper_peaks"][i], self.model)["peak_roll_deg"]
        rec["jump_size_deg"] = upper_roll - small_roll
        rec["upper_peak_roll_deg"] = upper_roll
        rec["hysteresis_width_deg"] = hysteresis_width(jump_alpha, [f["alpha_deg"] for f in folds])
        return rec, loss

    def _large_cycle_near_fold(self, i: int, rec: dict) -> None:
        """Width and jump size of a subcritical member ``i`` whose large cycle at the Hopf α was
        not found by the branch program: just past a Bautin point it lies a hair past its fold
        (1.7e-5 deg at ω = 4.345), where Newton at fixed α does not converge. The stable arc
        beyond the last fold still attracts there, so the width is the Hopf α minus that fold's
        α, and the cycle comes from :func:`~wingrock_jax.wingrock.orbit.cycle_near_fold` (roll pinned)."""
        slots, raw, n = self.data["points"], self.data["raw"], self.problem.n
        roll = get_model(self.model).roll_index
        alpha = rec["jump_alpha_deg"]
        slot = max(
            s for s in range(self.max_folds) if int(slots.index[i, s]) >= 0 and KINDS[int(slots.kind[i, s])] == "fold"
        )
        z_fold, k_fold = slots.z[i, slot], int(slots.index[i, slot])
        lam, count = raw.z[i][:, -1], int(raw.count[i])
        stable = is_stable(raw.monitor["multipliers"][i])
        beyond = [k for k in range(k_fold + 1, count) if lam[k] >= alpha]
        rec["hysteresis_width_deg"] = hysteresis_width(alpha, [z_fold[n + 1]])
        z = None
        if beyond and np.all(stable[k_fold + 1 : beyond[0] + 1]):
            params = wing_rock_params(14.3, self.omega[i], self.delta[i], self.eps[i])
            z = cycle_near_fold(self.problem, params, alpha, z_fold, raw.z[i][beyond[0]], roll)
        if z is None:
            rec["jump_size_deg"] = None
            rec["missing_reason"] = (
                f"the stable large cycle at the jump α lies {alpha - z_fold[n + 1]:.2g} deg past its fold, "
                "where it was not found (Newton with the roll pinned failed)"
            )
            return
        rec["upper_peak_roll_deg"] = math.degrees(abs(float(z[roll])))  # p(0) = 0: φ(0) is the roll extremum
        rec["jump_size_deg"] = rec["upper_peak_roll_deg"]  # from rest

    def _simulated_jumps(self, todo) -> None:
        """Fill in the jumps of ``todo`` = [(member, record, first loss), ...] from one batched
        quasi-static simulation (:func:`~wingrock_jax.wingrock.orbit.quasi_static_jumps`), each started
        on the small cycle at the last stable branch point before its loss, at the fine-grid α
        just below the loss, and run up to the fold."""
        raw, n = self.data["raw"], self.problem.n
        roll = get_model(self.model).roll_index
        members = [i for i, _, _ in todo]
        ks = [loss["index"] for _, _, loss in todo]
        small = [float(raw.monitor["peaks"][i][k, roll]) for i, k in zip(members, ks)]
        out = quasi_static_jumps(
            self.problem,
            _stack_params(self.omega[members], self.delta[members], self.eps[members]),
            [round(math.floor(loss["alpha_deg"] / JUMP_STEP_DEG) * JUMP_STEP_DEG, 9) for _, _, loss in todo],
            [raw.z[i][k, :n] for i, k in zip(members, ks)],
            small,
            [rec["jump_alpha_deg"] + JUMP_STEP_DEG for _, rec, _ in todo],
            index=roll,
            coarse_step=JUMP_COARSE_STEP_DEG,
            fine_step=JUMP_STEP_DEG,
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
                rec["hysteresis_width_deg"] = hysteresis_width(alpha, [f["alpha_deg"] for f in rec["folds"]])

    def branch(self, i: int):
        """Member ``i``'s branch, its folds located.

        **Arguments:**
        - ``i``: the member's index, in input order.

        **Returns:** a :class:`~wingrock_jax.branch.Branch` (the same object
        :func:`~wingrock_jax.wingrock.branch_program.wing_rock_branch` returns), λ = α [deg].
        """
        out = jax.tree.map(lambda a: a[i], self.data)
        params = wing_rock_params(14.3, self.omega[i], self.delta[i], self.eps[i])
        record = self.record(i, simulate_jump=False)
        meta = {"model": self.model, "params": record["params"], "hopf": record["hopf"]}
        return branch_from_output(self.config, params, out, get_model(self.model).state_names, meta)


def _validated_batch(omega, delta, eps):
    arrays = [np.atleast_1d(as_real(name, v)) for name, v in (("omega", omega), ("delta", delta), ("eps", eps))]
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


def _local_devices(devices) -> tuple:
    """``devices`` (default: every device of this process), refused when one belongs to another
    process: each process runs its share of a sweep on its own devices (see :func:`sweep_chunks`),
    and an empty sequence (nothing to run on)."""
    if devices is not None and len(devices) == 0:
        raise ValueError("devices must name at least one of this process's devices (jax.local_devices()), got none")
    devices = tuple(devices or jax.local_devices())
    foreign = [d for d in devices if d.process_index != jax.process_index()]
    if foreign:
        raise ValueError(f"devices must belong to this process (jax.local_devices()), got {foreign[0]}")
    return devices


def _allgather(tree):
    """Every process's part (same shapes everywhere), concatenated along the batch axis in
    process order, on every process (complex leaves travel as float pairs)."""
    from jax.experimental import multihost_utils

    complex_ = jax.tree.map(np.iscomplexobj, tree)
    floats = jax.tree.map(lambda a, c: np.ascontiguousarray(a).view(np.float64) if c else a, tree, complex_)
    gathered = multihost_utils.process_allgather(floats, tiled=True)
    return jax.tree.map(lambda a, c: np.asarray(a).view(np.complex128) if c else np.asarray(a), gathered, complex_)


def _run_block(config, guess, device, omega, delta, eps, batched: bool) -> dict:
    """The program's output for these members on ``device`` (NumPy, leading axis = members)."""
    if not batched:
        params = wing_rock_params(14.3, omega[0], delta[0], eps[0])
        out = run(config, False, (params, guess), place=lambda leaves: jax.device_put(leaves, device))
        return jax.tree.map(lambda a: np.asarray(a)[None], out)
    size = omega.size
    batch_guess = jax.tree.map(lambda a: np.broadcast_to(a, (size,) + np.shape(a)).copy(), guess)
    args = (_stack_params(omega, delta, eps), batch_guess)
    return jax.tree.map(np.asarray, run(config, True, args, place=lambda leaves: jax.device_put(leaves, device)))


def _on_devices(devices, jobs):
    """``job(device)`` for each of ``jobs`` (an iterable of callables), results in job order: one
    worker thread per device takes the next job as soon as its device is free (so one long
    batch does not hold the others up), with at most two jobs per device under way (flat
    memory). XLA runs each device's program on about one core and releases the GIL meanwhile."""
    free = queue.SimpleQueue()
    for d in devices:
        free.put(d)

    def work(job):
        device = free.get()
        try:
            return job(device)
        finally:
            free.put(device)

    with concurrent.futures.ThreadPoolExecutor(len(devices), thread_name_prefix="wingrock-sweep") as pool:
        pending = collections.deque()
        try:
            for i, job in enumerate(jobs):
                pending.append(pool.submit(work, job))
                if i == 0:  # the program is traced, compiled or loaded once, before other devices ask for it
                    concurrent.futures.wait(pending)
                if len(pending) >= 2 * len(devices):
                    yield pending.popleft().result()
            while pending:
                yield pending.popleft().result()
        finally:
            for f in pending:
                f.cancel()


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
    - ``options``: continuation settings (default: :func:`wingrock_jax.wingrock.problem.default_options`,
      the single-branch settings, so members equal :func:`~wingrock_jax.wingrock.branch_program.wing_rock_branch`).
    - ``n_steps``: Dopri8 steps per period of the shooting integrator.
    - ``max_folds``: fold slots per member, ≥ 1 (folds beyond it are counted, not located).
    - ``devices``: this process's devices to run blocks on, one block per device at a time
      (default ``jax.local_devices()``; on a CPU one per core with
      :func:`wingrock_jax.use_all_cores`). With several processes (``jax.distributed.initialize``)
      each runs its share of the members on its own devices and every process gets all the
      results.
    - ``chunk_size``: members per compiled call (a block; rounded up to a power of two, and
      smaller when there are fewer members per device), with a rich progress bar over the blocks
      when ``progress``. ``chunk_size=1`` runs the members one by one through the unbatched
      program of :func:`~wingrock_jax.wingrock.branch_program.wing_rock_branch` (the same compiled
      program when ``max_folds`` is ``branch_program.MAX_FOLDS``): no batch program to compile.

    **Returns:** a :class:`SweepResult` (``.records()`` gives the sweep records). For long sweeps
    :func:`sweep_chunks` gives the same members chunk by chunk.

    **Raises:** ``ValueError`` (one line) for parameters that are not real, of different
    lengths or out of their ranges, an unknown model, ``max_folds`` < 1 or ``chunk_size`` < 1.
    """
    pieces = list(
        sweep_chunks(
            omega,
            delta,
            eps,
            model=model,
            alpha_min_deg=alpha_min_deg,
            alpha_max_deg=alpha_max_deg,
            options=options,
            n_steps=n_steps,
            max_folds=max_folds,
            devices=devices,
            chunk_size=chunk_size,
            progress=progress,
        )
    )
    data = jax.tree.map(lambda *xs: np.concatenate(xs), *(p.data for p in pieces))
    omega, delta, eps = (np.concatenate([getattr(p, k) for p in pieces]) for k in ("omega", "delta", "eps"))
    return SweepResult(model=model, config=pieces[0].config, omega=omega, delta=delta, eps=eps, data=data)


def sweep_chunks(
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
):
    """The members of :func:`sweep` (same arguments) as a generator of :class:`SweepResult`,
    one per round of chunks, consecutive members in input order: a long sweep streams to its
    output (``wingrock sweep`` keeps only the records) while memory stays flat (about 100 kB of
    branch buffers per member of a round). Arguments are checked before the first chunk runs.

    With P processes a round is P chunks: process p computes the p-th (padded with copies of the
    round's last member), and the round's outputs are gathered to every process.
    """
    alpha_min_deg, alpha_max_deg = check_alpha_window(alpha_min_deg, alpha_max_deg)
    get_model(model)
    omega, delta, eps = _validated_batch(omega, delta, eps)
    if int(max_folds) < 1:
        raise ValueError(f"max_folds must be >= 1, got {max_folds}")
    if isinstance(chunk_size, bool) or int(chunk_size) != chunk_size or int(chunk_size) < 1:
        raise ValueError(f"chunk_size must be an integer >= 1, got {chunk_size}")
    devices = _local_devices(devices)
    if jax.process_count() > 1:
        # Open the CPU collectives (gloo) now, while the processes are in step: their context
        # set-up times out after 30 s, and a process may compile for minutes longer than another
        # (XLA:CPU's cache key holds the device id, so each process compiles for its own device).
        # A collective on an open context waits as long as it takes.
        _allgather({"ready": np.ones(1)})
    options = options or default_options(alpha_min_deg, alpha_max_deg)
    config, guess = configure(model, "p", n_steps, options, int(max_folds))
    return _chunks(config, guess, devices, model, omega, delta, eps, int(chunk_size), progress)


def _chunks(config, guess, devices, model, omega, delta, eps, chunk_size, progress):
    n_proc, rank = jax.process_count(), jax.process_index()
    total = omega.size
    batched = chunk_size > 1
    share = -(-total // n_proc)  # members per process
    block = bucket_size(min(chunk_size, -(-share // len(devices)))) if batched else 1  # members per call
    # A round: every process's blocks, computed on its devices, then gathered (one process: one
    # block per round, in order, as the devices finish them).
    per_process = block * (len(devices) if n_proc > 1 else 1)
    rounds = range(0, total, per_process * n_proc)
    bar = contextlib.ExitStack()  # the progress line over the rounds, closed with the generator
    advance = bar.enter_context(
        show_progress("wingrock sweep: chunks of branches", forced=progress and len(rounds) > 1, total=len(rounds))
    )

    def end(lo):  # one past the last member of the round starting at ``lo``
        return min(lo + per_process * n_proc, total)

    def job(hi, start):
        mine = np.minimum(np.arange(start, start + block), hi - 1)  # padded with copies of the last member
        return lambda device: _run_block(config, guess, device, omega[mine], delta[mine], eps[mine], batched)

    def jobs():
        for lo in rounds:
            first = lo + rank * per_process
            for start in range(first, first + per_process, block):
                yield job(end(lo), start)

    outputs = _on_devices(devices, jobs())
    try:
        for lo in rounds:
            hi = end(lo)
            parts = [next(outputs) for _ in range(per_process // block)]
            out = jax.tree.map(lambda *xs: np.concatenate(xs), *parts) if len(parts) > 1 else parts[0]
            if n_proc > 1:
                out = _allgather(out)
            out = jax.tree.map(lambda a: a[: hi - lo], out)
            yield SweepResult(
                model=model, config=config, omega=omega[lo:hi], delta=delta[lo:hi], eps=eps[lo:hi], data=out
            )
            advance()
    finally:
        outputs.close()
        bar.close()


def grid(omega, delta=(0.2,), eps=(1.0,)):
    """The grid product of three value lists as flat (omega, delta, eps) arrays, ω fastest.

    Order: for each ε, for each δ, every ω (so ``reshape(len(eps), len(delta), len(omega))``
    gives the grid back). Values are rounded to 12 significant digits
    (:func:`~wingrock_jax.validation.round_significant`), so a ``numpy.linspace`` grid gives
    records without float noise.

    **Arguments:**
    - ``omega``: ω values [rad/s] (a scalar or a sequence).
    - ``delta``: δ values [1/s].
    - ``eps``: ε values [1/(rad·s)].

    **Returns:** ``(omega, delta, eps)``, three flat NumPy arrays of length
    ``len(omega) · len(delta) · len(eps)``, for :func:`sweep`.
    """
    tidy = [np.array([round_significant(v) for v in np.atleast_1d(values)]) for values in (eps, delta, omega)]
    e, d, w = np.meshgrid(*tidy, indexing="ij")
    return w.ravel(), d.ravel(), e.ravel()
