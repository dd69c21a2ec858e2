"""Batch detuning sweeps: whole periodic branches for many (ω, δ, ε) in one compiled program.

For every member of a batch of oscillator parameter sets (one model) the program

1. locates the Hopf point of the trivial state (:func:`~wingrock_jax.hopf.locate_hopf`, from one
   guess shared by the batch: the trivial state's Hopf α and frequency do not depend on the
   oscillator, its first Lyapunov coefficient does);
2. builds and corrects a small cycle next to it (:func:`hopf_start`, a traceable equivalent of
   :func:`~wingrock_jax.periodic.start_from_hopf`);
3. continues the periodic branch (:func:`~wingrock_jax.periodic.continue_periodic`, adaptive
   steps per member);
4. brackets the folds (sign changes of the λ-component of the tangent) into ``max_folds`` padded
   slots and locates each on its bracketing segment (:func:`fold_on_segment`);
5. finds the jump: the α where the small-amplitude attractor disappears with α increasing (the
   Hopf point when it is subcritical, else the first fold) and the stable large cycle at that α
   on the branch after the last fold, corrected by Newton with α pinned.

All of it runs under ``jax.vmap`` and, through ``shard_map``, with the batch split over every
device JAX sees. A member that fails (no Hopf point, a start that does not converge, a branch
that ends early) keeps its own status and does not stop the others: its start is replaced by NaN,
which ends its continuation after a few rejected steps. Batches are padded to a bucket size (a
power of two times the device count) so that a new batch size rarely recompiles.

Large sweeps on several GPUs or hosts: start every process with ``jax.distributed.initialize()``
(coordinator address, process count and id from the arguments or the cluster's environment)
before calling :func:`sweep`, with the same arguments in every process. The mesh then spans all
devices of all hosts; each process feeds its own shards of the batch and the results are
gathered to every process (see ``docs/readme_sweep.md``).
"""

import dataclasses
import functools
import hashlib
import math
import pickle
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from .continuation import ContinuationOptions, Status, bordered_tangent, newton_corrector
from . import hopf as _hopf
from ._params_access import set_param
from .hopf import HopfPoint, lyapunov_coefficient
from .models import get_model, wing_rock_params
from .periodic import STABILITY_TOL, continue_periodic, raw_to_branch
from .shooting import PeriodicOrbitProblem, peak_abs
from .validation import check_alpha_window, check_nonnegative, check_positive
from .wing_rock import N_STEPS, default_options, wing_rock_hopf, wing_rock_problem

DEG = math.pi / 180.0
START_AMPLITUDE = 1e-3  # largest state component of the first small cycle (as start_from_hopf)
PEAK_SAMPLES = 256  # samples per period for peaks at located points (as raw_to_branch)
DEFAULT_CHUNK = 256  # members per compiled call; longer sweeps run in chunks with a progress bar

# Member outcome codes (``SweepResult.outcome``), beside the continuation's own Status.
OK = 0
HOPF_FAILED = 1
START_FAILED = 2
OUTCOME_MESSAGES = {
    OK: "ok",
    HOPF_FAILED: "Hopf point not located from the shared guess",
    START_FAILED: "no small cycle converged near the Hopf point",
}
_BATCH_AXIS = "batch"


class HopfGuess(eqx.Module):
    """The shared starting guess of the Hopf system: x (n,), λ [rad], frequency, q (n,) complex."""

    x: jax.Array
    lam: jax.Array
    omega: jax.Array
    q: jax.Array


def hopf_newton(vector_field, params, parameter: str, guess: HopfGuess, *, tol: float = 1e-13, max_iter: int = 40) -> HopfPoint:
    """The Hopf point near ``guess`` by plain Newton on the core's extended Hopf system.

    The same system, start and normalisation as :func:`wingrock_jax.hopf.locate_hopf`, iterated
    with ``jnp.linalg.solve`` instead of optimistix, because optimistix/lineax solves fail to
    trace inside ``shard_map`` (JAX 0.10); not differentiable. Uses the core's private
    ``_hopf_system`` and ``_crossing_speed`` (hopf.py) so the two paths cannot drift apart.
    """
    n = guess.x.shape[0]
    c = jnp.real(guess.q) / jnp.linalg.norm(jnp.real(guess.q))
    q0 = guess.q / (c @ guess.q)
    y0 = jnp.concatenate([guess.x, jnp.stack([guess.lam, guess.omega]), jnp.real(q0), jnp.imag(q0)])
    args = (vector_field, n, parameter, params, c)

    def cond(state):
        _, step, k = state
        return (step > tol) & (k < max_iter) & jnp.isfinite(step)

    def body(state):
        y, _, k = state
        f = _hopf._hopf_system(y, args)
        dy = jnp.linalg.solve(jax.jacfwd(_hopf._hopf_system)(y, args), f)
        return y - dy, jnp.max(jnp.abs(dy)), k + 1

    y, step, _ = jax.lax.while_loop(cond, body, (y0, 1e300 + 0.0 * y0[0], jnp.zeros((), jnp.int32)))
    x, lam, omega = y[:n], y[n], y[n + 1]
    q = y[n + 2 : 2 * n + 2] + 1j * y[2 * n + 2 :]
    p_at = set_param(params, parameter, lam)
    l1, q, p = lyapunov_coefficient(vector_field, x, p_at, omega, q)
    speed = _hopf._crossing_speed(vector_field, x, p_at, parameter, lam, q, p)
    return HopfPoint(x, lam, omega, q, p, l1, speed, step <= 1e3 * tol)


def hopf_start(problem: PeriodicOrbitProblem, params, hopf, amplitude_index: int, amplitude: float = START_AMPLITUDE):
    """A corrected small cycle next to the Hopf point; traceable (jit / vmap).

    Same construction as :func:`wingrock_jax.periodic.start_from_hopf` (the normal-form guess of
    :func:`wingrock_jax.hopf.hopf_cycle_guess`, λ offset clipped to 0.05, Newton with the state
    component ``amplitude_index`` pinned), written in ``jax.numpy`` so that it runs inside the
    batch program. ``amplitude_index`` is static; the caller checks it is the component of
    largest amplitude.

    **Returns:** ``(z0 (n + 2,), direction (n + 2,), ok)``; ``ok`` is False when Newton failed or
    ``amplitude_index`` is not this member's largest component.
    """
    j = amplitude_index
    q = hopf.q
    theta = jnp.pi / 2 - jnp.angle(q[problem.phase_index])
    shape = 2.0 * jnp.real(q * jnp.exp(1j * theta))
    index_ok = jnp.argmax(jnp.abs(shape)) == j
    shape = jnp.where(shape[j] < 0, -shape, shape)
    r = amplitude / jnp.abs(shape[j])
    speed = hopf.crossing_speed
    safe_speed = jnp.where(speed != 0, speed, 1.0)
    dlam = jnp.where(speed != 0, -(r**2) * hopf.lyapunov * hopf.omega / safe_speed, 0.0)
    x0 = hopf.x + r * shape
    lam_h = hopf.lam / problem.parameter_scale
    lam_z = (hopf.lam + dlam) / problem.parameter_scale
    lam_z = lam_h + jnp.clip(lam_z - lam_h, -0.05, 0.05)
    z_guess = jnp.concatenate([x0, jnp.stack([2.0 * jnp.pi / hopf.omega, lam_z])])
    row = jnp.zeros(problem.n + 2).at[j].set(1.0)
    z0, _, ok = _point_on_branch(problem, params, z_guess, row, z_guess[j], 1e-12)
    return z0, row * jnp.sign(z0[j]), ok & index_ok


def _first_indices(mask, size):
    """The first ``size`` indices where ``mask`` holds, padded with -1; and how many there are."""
    idx = jnp.nonzero(mask, size=size, fill_value=-1)[0]
    return idx, jnp.sum(mask)


class _Config(eqx.Module):
    """Everything static in the batch program (hashable: part of the compiled program's key)."""

    problem: PeriodicOrbitProblem
    options: ContinuationOptions
    amplitude_index: int = eqx.field(static=True)
    max_folds: int = eqx.field(static=True)


def _peaks(problem, z, params):
    return peak_abs(problem.trajectory(z, params, PEAK_SAMPLES))


def _member(config: _Config, params, guess: HopfGuess):
    """The whole computation for one parameter set (vmapped by :func:`_batch_program`)."""
    problem, opts = config.problem, config.options
    n = problem.n
    cap = int(opts.max_points)
    hopf = hopf_newton(problem.vector_field, params, problem.parameter, guess)
    hopf_ok = hopf.converged & jnp.isfinite(hopf.lam) & (jnp.abs(hopf.lam - guess.lam) < 1e-3)
    z0, direction, start_ok = hopf_start(problem, params, hopf, config.amplitude_index)
    start_ok = start_ok & hopf_ok
    z0 = jnp.where(start_ok, z0, jnp.nan)  # a failed start ends that member's branch at once
    raw = continue_periodic(problem, params, z0, direction, opts, config.amplitude_index)

    # Folds: sign changes of the λ-component of the tangent between consecutive points.
    lam_t = raw.tangent[:, -1]
    k = jnp.arange(cap - 1)
    finite = jnp.isfinite(lam_t[:-1]) & jnp.isfinite(lam_t[1:]) & (k + 1 < raw.count)
    fold_mask = finite & (jnp.sign(lam_t[:-1]) * jnp.sign(lam_t[1:]) < 0)
    slots, n_brackets = _first_indices(fold_mask, config.max_folds)
    used = slots >= 0
    ks = jnp.maximum(slots, 0)
    seg_a = jnp.where(used[:, None], raw.z[ks], jnp.nan)  # padded slots: NaN, done at once
    z_fold, fold_ok, res = jax.vmap(lambda za, ta, zb: fold_on_segment(problem, params, za, ta, zb))(
        seg_a, raw.tangent[ks], raw.z[ks + 1]
    )
    fold_ok = used & fold_ok
    fold_peaks = jax.vmap(lambda z: _peaks(problem, z, params))(z_fold)
    n_folds = jnp.sum(used)

    # The jump: where the small attractor disappears as α increases, and the stable large
    # cycle at that α on the branch after the last fold.
    subcritical = hopf.lyapunov > 0
    alpha_h = hopf.lam / problem.parameter_scale
    jump_alpha = jnp.where(subcritical, alpha_h, z_fold[0, -1])
    has_jump = start_ok & (subcritical | (n_folds > 0))
    last = jnp.where(n_folds > 0, ks[jnp.maximum(n_folds - 1, 0)] + 1, 0)
    lam = raw.z[:, -1]
    mu = raw.monitor["multipliers"]
    stable = jnp.all(jnp.abs(mu[:, 1:]) < 1.0 + STABILITY_TOL, axis=1)
    idx = jnp.arange(cap - 1)
    cross = (
        (idx >= last)
        & (idx + 1 < raw.count)
        & ((lam[:-1] - jump_alpha) * (lam[1:] - jump_alpha) <= 0)
        & stable[:-1]
        & stable[1:]
    )
    k_up = jnp.argmax(cross)
    up_found = jnp.any(cross) & has_jump
    s = (jump_alpha - lam[k_up]) / (lam[k_up + 1] - lam[k_up])
    up_guess = raw.z[k_up] + jnp.clip(s, 0.0, 1.0) * (raw.z[k_up + 1] - raw.z[k_up])
    e_lam = jnp.zeros(n + 2).at[-1].set(1.0)
    z_up, _, up_conv = _point_on_branch(problem, params, up_guess, e_lam, jump_alpha, 1e-12)
    up_ok = up_found & up_conv
    up_peaks = _peaks(problem, z_up, params)
    outcome = jnp.where(~hopf_ok, HOPF_FAILED, jnp.where(~start_ok, START_FAILED, OK))
    return {
        "hopf_alpha_deg": alpha_h,
        "hopf_frequency": hopf.omega,
        "lyapunov": hopf.lyapunov,
        "outcome": outcome,
        "raw": {f.name: getattr(raw, f.name) for f in dataclasses.fields(raw)},
        "n_fold_brackets": n_brackets,
        "fold_index": slots,
        "fold_z": z_fold,
        "fold_ok": fold_ok,
        "fold_residual": res,
        "fold_peaks": fold_peaks,
        "jump_alpha_deg": jump_alpha,
        "has_jump": has_jump,
        "upper_z": z_up,
        "upper_ok": up_ok,
        "upper_peaks": up_peaks,
    }


def fold_on_segment(problem: PeriodicOrbitProblem, params, z_a, t_a, z_b, *, tol: float = 1e-12, max_iter: int = 40):
    """The fold (limit point) of the branch between consecutive points z_a and z_b; traceable.

    The branch is parametrised by pseudo-arclength s along the unit tangent ``t_a`` at z_a:
    z(s) solves ``G(z) = 0, t_a·(z − z_a) = s`` (Newton), and the fold is the zero of the
    λ-component of the tangent at z(s), found by regula falsi (Illinois) on s ∈ [0, t_a·(z_b − z_a)].
    This is the same point as :func:`wingrock_jax.bifurcations.locate`'s minimally augmented
    fold system (the fold matrix ∂G/∂(x0, T) is singular exactly where the tangent has no
    λ-component) reached with first derivatives only, so the batch program traces and compiles
    several times faster (second-order forward mode through the integrator dominated both).
    Not differentiable in ``params``: use :func:`~wingrock_jax.bifurcations.locate` for gradients.

    **Arguments:** ``z_a`` (n + 2,), ``t_a`` (n + 2,) unit tangent at z_a whose λ-component
    changes sign before ``z_b`` (n + 2,); ``tol`` on |Δs| and the Newton updates.

    **Returns:** ``(z_fold (n + 2,), converged, |t_λ| at z_fold)``.
    """
    base = t_a @ z_a
    s_b = t_a @ (z_b - z_a)
    zero = 0.0 * s_b  # batched like the inputs: the loop's batching is then fixed at once
    # (s0, f0): bracket end; (s1, f1): latest iterate. The first pass evaluates z_b (s = s_b).
    init = (zero, t_a[-1], zero, t_a[-1], z_b, zero == 0, zero.astype(jnp.int32), zero + jnp.inf)

    def cond(c):
        _, _, _, f1, _, ok, k, step = c
        going = ok & jnp.isfinite(f1) & (jnp.abs(step) > tol) & (f1 != 0) & (k < max_iter)
        return (k == 0) | going

    def body(c):
        s0, f0, s1, f1, w, _, k, _ = c
        first = k == 0
        s = jnp.where(first, s_b, s1 - f1 * (s1 - s0) / (f1 - f0))
        w_new, f, ok = _point_on_branch(problem, params, jnp.where(first, z_b, w + (s - s1) * t_a), t_a, base + s, tol)
        crossed = f * f1 < 0
        s0, f0 = jnp.where(crossed, s1, s0), jnp.where(crossed, f1, 0.5 * f0)  # Illinois
        return s0, f0, s, f, w_new, ok, k + 1, jnp.where(first, jnp.inf, s - s1)

    _, _, _, f, w, ok, _, step = jax.lax.while_loop(cond, body, init)
    converged = ok & jnp.all(jnp.isfinite(w)) & ((jnp.abs(step) <= tol) | (f == 0))
    return w, converged, jnp.abs(f)


@functools.partial(jax.jit, static_argnums=(0, 5))
def _point_on_branch(problem, params, w_guess, row, value, tol):
    """Newton on ``[G(w); row·w − value] = 0`` and the λ-component of the tangent there.

    Jitted so that every use inside the batch program shares one trace."""
    w, ok, _, _ = newton_corrector(problem.residual, w_guess, row, value, params, tol, 30)
    tangent = bordered_tangent(jax.jacfwd(problem.residual)(w, params), row)
    return w, tangent[-1], ok


def _mesh(devices: tuple) -> Mesh:
    return Mesh(np.asarray(devices, dtype=object), (_BATCH_AXIS,))


def _traced_program(config: _Config, devices: tuple):
    """The jitted batch program, the batch sharded over ``devices`` by ``shard_map``."""
    body = jax.vmap(functools.partial(_member, config))
    if len(devices) == 1:
        return jax.jit(body)
    # Each device runs its own vmapped loops on its shard: no communication inside the program
    # (with jit's automatic partitioning every loop condition became a cross-device reduction).
    spec = PartitionSpec(_BATCH_AXIS)
    return jax.jit(jax.shard_map(body, mesh=_mesh(devices), in_specs=spec, out_specs=spec, check_vma=False))


# The modules the batch program is built from: a stored program is reused only by their code.
_PROGRAM_SOURCES = (
    "_jax_setup.py", "_params_access.py", "continuation.py", "equilibria.py", "hopf.py",
    "integrators.py", "periodic.py", "shooting.py", "sweep.py", "validation.py", "wing_rock.py",
    "models/__init__.py", "models/params.py", "models/wing_rock.py",
)


@functools.lru_cache(maxsize=1)
def _source_digest() -> str:
    """Hash of JAX's version, the backend and the program's source modules."""
    digest = hashlib.sha256(f"{jax.__version__} {jax.default_backend()}".encode())
    root = Path(__file__).resolve().parent
    for name in _PROGRAM_SOURCES:
        digest.update((root / name).read_bytes())
    return digest.hexdigest()[:24]


def _store_dir() -> Path | None:
    """Folder for exported batch programs and Hopf guesses: inside JAX's compilation cache."""
    root = jax.config.jax_compilation_cache_dir
    if not root or jax.process_count() > 1:
        return None
    path = Path(root) / "wingrock-sweep"
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return path


@functools.lru_cache(maxsize=64)
def _program(config: _Config, key: str, devices: tuple, in_tree, avals: tuple):
    """The batch program on flat leaves ``(params leaves..., guess leaves...)`` -> (call, out_tree).

    Tracing the batch program takes ~20 s on this machine (vmap of nested loops around the
    integrator), far more than loading its compiled form from JAX's persistent cache. So the
    traced program is exported (``jax.export``) once and stored beside that cache, keyed by the
    configuration, batch size, devices and a hash of this package's source; a fresh process
    loads it and skips tracing. Any failure to store or load falls back to tracing.
    """
    traced = _traced_program(config, devices)
    holder = {}

    def flat(*leaves):
        out = traced(*jax.tree.unflatten(in_tree, leaves))
        leaves_out, holder["tree"] = jax.tree.flatten(out)
        return tuple(leaves_out)

    store = _store_dir()
    if store is None:
        return _LazyTree(jax.jit(flat), holder)
    file = store / f"{key}.pkl"
    try:
        exported, tree = pickle.loads(file.read_bytes())
        return _LazyTree(exported.call, {"tree": tree})
    except Exception:  # noqa: BLE001  (absent, stale or unreadable: trace instead)
        pass
    sharding = None if len(devices) == 1 else NamedSharding(_mesh(devices), PartitionSpec(_BATCH_AXIS))
    specs = [jax.ShapeDtypeStruct(shape, np.dtype(dtype), sharding=sharding) for shape, dtype in avals]
    try:
        exported = jax.export.export(jax.jit(flat))(*specs)
        file.write_bytes(pickle.dumps((dataclasses.replace(exported, _get_vjp=None), holder["tree"])))
        return _LazyTree(exported.call, holder)
    except Exception:  # noqa: BLE001  (a program JAX cannot export: run it traced)
        return _LazyTree(jax.jit(flat), holder)


class _LazyTree:
    """A flat program and the output tree it fills in when first traced."""

    def __init__(self, call, holder):
        self.call, self.holder = call, holder

    def __call__(self, leaves):
        out = self.call(*leaves)
        return jax.tree.unflatten(self.holder["tree"], list(out))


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
    large cycle at the jump α. ``model``, ``problem``, ``max_folds`` describe the run.
    """

    model: str
    problem: PeriodicOrbitProblem
    max_folds: int
    omega: np.ndarray
    delta: np.ndarray
    eps: np.ndarray
    data: dict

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

    def record(self, i: int) -> dict:
        """design.md's sweep record of member ``i`` (degrees, seconds)."""
        d = self.data
        params = {"omega": float(self.omega[i]), "delta": float(self.delta[i]), "eps": float(self.eps[i])}
        rec = {"params": params, "termination": self.termination(i)}
        if int(d["outcome"][i]) != OK:
            rec.update(folds=[], hysteresis_width_deg=None, jump=None, jump_size_deg=None, hopf=None)
            return rec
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
            return rec
        jump_alpha = float(d["jump_alpha_deg"][i])
        rec["jump_alpha_deg"] = jump_alpha
        rec["jump_at"] = "hopf" if subcritical else "fold"
        if not bool(d["upper_ok"][i]):  # no stable large cycle at that α inside the α window
            rec["hysteresis_width_deg"] = None
            rec["jump_size_deg"] = None
            return rec
        small_roll = 0.0 if subcritical else folds[0]["peak_roll_deg"]
        rec["jump_size_deg"] = math.degrees(float(d["upper_peaks"][i, 1])) - small_roll
        rec["upper_peak_roll_deg"] = math.degrees(float(d["upper_peaks"][i, 1]))
        rec["hysteresis_width_deg"] = max(jump_alpha - folds[-1]["alpha_deg"], 0.0) if folds else 0.0
        return rec

    def records(self) -> list[dict]:
        """One design.md sweep record per member, in input order."""
        return [self.record(i) for i in range(len(self))]

    def branch(self, i: int, locate_special: bool = False):
        """Member ``i``'s branch as a :class:`~wingrock_jax.branch.Branch` (special points only
        bracketed unless ``locate_special``; the located folds are in :meth:`record`)."""
        from .continuation import RawBranch

        r = self.data["raw"]
        raw = RawBranch(
            z=r["z"][i],
            tangent=r["tangent"][i],
            newton_iters=r["newton_iters"][i],
            monitor={k: v[i] for k, v in r["monitor"].items()},
            count=r["count"][i],
            status=r["status"][i],
            ds=r["ds"][i],
        )
        params = wing_rock_params(14.3, self.omega[i], self.delta[i], self.eps[i])
        return raw_to_branch(
            self.problem,
            params,
            raw,
            state_names=get_model(self.model).state_names,
            locate_special=locate_special,
            metadata={"model": self.model, "params": self.record(i)["params"]},
        )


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
    for name, values, check in (("omega", arrays[0], check_positive), ("delta", arrays[1], check_nonnegative), ("eps", arrays[2], check_nonnegative)):
        for v in values:
            check(name, v)
    return [np.ascontiguousarray(a) for a in arrays]


def _stack_params(omega, delta, eps):
    base = wing_rock_params(14.3)
    batch = jax.tree.map(lambda leaf: np.broadcast_to(np.asarray(leaf), (omega.size,) + np.shape(leaf)).copy(), base)
    return eqx.tree_at(lambda p: (p.omega, p.delta, p.eps), batch, (omega, delta, eps))


def _shared_guess(model: str) -> tuple[HopfGuess, int]:
    """The trivial state's Hopf point at the nominal parameters (stored, per model and source)
    and the amplitude index of the first cycle. Every member starts its own Hopf Newton from it:
    the point does not depend on the oscillator."""
    store = _store_dir()
    file = None if store is None else store / f"hopf-{model}-{_source_digest()}.npz"
    if file is not None and file.exists():
        try:
            with np.load(file) as d:
                return HopfGuess(d["x"], d["lam"], d["omega"], d["q"]), int(d["j"])
        except (OSError, KeyError, ValueError):
            pass
    hopf = wing_rock_hopf(model)
    guess = HopfGuess(*(np.asarray(v) for v in (hopf.x, hopf.lam, hopf.omega, hopf.q)))
    j = _amplitude_index(wing_rock_problem(model).phase_index, guess.q)
    if file is not None:
        try:
            np.savez(file, x=guess.x, lam=guess.lam, omega=guess.omega, q=guess.q, j=j)
        except OSError:
            pass
    return guess, j


def _amplitude_index(phase_index: int, q) -> int:
    q = np.asarray(q)
    theta = math.pi / 2 - np.angle(q[phase_index])
    return int(np.argmax(np.abs(2.0 * np.real(q * np.exp(1j * theta)))))


def _to_device(leaves, devices):
    """Leaves (batch axis first) split along the batch axis over ``devices``."""
    if len(devices) == 1:
        return jax.device_put(leaves, devices[0])
    batch = NamedSharding(_mesh(devices), PartitionSpec(_BATCH_AXIS))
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
      the single-branch settings, so members equal :func:`~wingrock_jax.wing_rock.wing_rock_branch`).
    - ``max_folds``: fold slots per member (folds beyond it are counted, not located).
    - ``devices``: devices to shard the batch over (default ``jax.devices()``, all hosts).
    - ``chunk_size``: members per compiled call (rounded to a bucket); longer sweeps run chunk
      by chunk, with a rich progress bar when ``progress``.

    **Returns:** a :class:`SweepResult` (``.records()`` gives design.md's sweep records).
    """
    alpha_min_deg, alpha_max_deg = check_alpha_window(alpha_min_deg, alpha_max_deg)
    info = get_model(model)
    omega, delta, eps = _validated_batch(omega, delta, eps)
    if int(max_folds) < 1:
        raise ValueError(f"max_folds must be >= 1, got {max_folds}")
    if int(chunk_size) < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
    problem = wing_rock_problem(model, "p", n_steps)
    options = options or default_options(alpha_min_deg, alpha_max_deg)
    guess, j = _shared_guess(model)
    alpha_h = math.degrees(float(guess.lam))
    if not options.lam_min < alpha_h < options.lam_max:
        raise ValueError(
            f"alpha window [{options.lam_min:g}, {options.lam_max:g}] deg must contain the Hopf point at {alpha_h:.4f} deg"
        )
    config = _Config(problem, options, j, int(max_folds))
    devices = tuple(devices or jax.devices())
    total = omega.size
    chunk = min(bucket_size(min(int(chunk_size), total), len(devices)), bucket_size(total, len(devices)))
    starts = list(range(0, total, chunk))
    pieces = []
    bar = _progress(progress and len(starts) > 1, len(starts))
    for lo in starts:
        hi = min(lo + chunk, total)
        size = bucket_size(hi - lo, len(devices)) if len(starts) == 1 else chunk
        pad = np.r_[np.arange(lo, hi), np.full(size - (hi - lo), hi - 1)]  # pad with copies
        batch_guess = jax.tree.map(lambda a: np.broadcast_to(a, (size,) + np.shape(a)).copy(), guess)
        leaves, in_tree = jax.tree.flatten((_stack_params(omega[pad], delta[pad], eps[pad]), batch_guess))
        avals = tuple((np.shape(x), np.asarray(x).dtype.str) for x in leaves)
        key = hashlib.sha256(
            repr((model, n_steps, options, j, int(max_folds), avals, [str(d) for d in devices], _source_digest())).encode()
        ).hexdigest()[:32]
        program = _program(config, key, devices, in_tree, avals)
        out = _to_host(program(_to_device(leaves, devices)))
        pieces.append(jax.tree.map(lambda a: a[: hi - lo], out))
        if bar is not None:
            bar[0].advance(bar[1])
    if bar is not None:
        bar[0].stop()
    data = jax.tree.map(lambda *xs: np.concatenate(xs), *pieces)
    return SweepResult(model=model, problem=problem, max_folds=int(max_folds), omega=omega, delta=delta, eps=eps, data=data)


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
    gives the grid back).
    """
    e, d, w = np.meshgrid(np.atleast_1d(eps), np.atleast_1d(delta), np.atleast_1d(omega), indexing="ij")
    return w.ravel(), d.ravel(), e.ravel()
