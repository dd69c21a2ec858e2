"""Reproducer of the "32 members per device never finished" stall: a jaxlib 0.10 CPU deadlock.

What happens (gdb on the stalled process, 2 host devices on 2 cores): the main thread waits for
the result; both threads of XLA:CPU's intra-op pool (``tf_XLAEigen``, one per core) sit in
``absl::BlockingCounter::Wait`` under ``jax::ParallelBatchMap`` under
``jax::LuDecomposition<F64>::Kernel`` (``lapack_dgetrf_ffi``, a custom-call thunk); every other
thread is idle; CPU 0 %. jaxlib's batched LAPACK kernels split a large enough batch into pieces,
schedule them on that same pool and block until they finish. A device's program runs its
independent thunks on pool threads too, so when both pool threads are inside such a kernel at
once nothing is left to run the pieces. Small batches (8 members per device) run inline and
never block; 32 per device did, in every run. It is jaxlib's bug (JAX 0.11 runs the pieces
inline in open-source builds); a plain loop of batched solves did not hit it here (the window is
narrow), the branch program did.

Workaround, in the package: no batched LAPACK call inside the branch program
(:mod:`wingrock_jax.linalg`: batched solves and determinants by Gaussian elimination in
``jax.numpy``, eigenvalues and the once-per-member solves member by member).

This script runs the configuration that stalled, the branch program of 64 members under
``shard_map`` over 2 host devices (32 per device, one program spanning both), with the package's
workaround (default) or with ``jnp.linalg`` put back (``--lapack``), in a fresh process; it
reports "hung" when the process has used no CPU for 30 s. (The package no longer uses
``shard_map``: it feeds each device its own blocks from one thread per device; with
``jnp.linalg`` put back that layout finished here, 32 members per device, once.)
Measured 2026-12-15 on 2 cores: ``--lapack`` hung (no CPU for 30 s after 42 s of CPU); the
default finished in 27.7 s with its compilation. Usage: ``python benchmarks/experiments/lapack_deadlock.py [--lapack]``.
"""

import os
import subprocess
import sys
import time

CHILD = """
import functools, sys, time
import equinox as eqx, jax, jax.numpy as jnp, numpy as np
from jax.sharding import Mesh, PartitionSpec as P
from wingrock_jax import linalg
from wingrock_jax.wingrock import branch_program as bp
from wingrock_jax.wingrock.models import wing_rock_params
if sys.argv[1] == "lapack":
    linalg.solve, linalg.det, linalg.eigvals = jnp.linalg.solve, jnp.linalg.det, jnp.linalg.eigvals
    linalg.one_by_one = lambda f: f
assert len(jax.devices()) == 2
# The configuration that stalled: one program over both devices (shard_map), 32 members each.
config, guess = bp.configure("augmented", "p", bp.N_STEPS, bp.default_options(), 2)
w = np.linspace(4.2, 5.2, 64)
batch = jax.tree.map(lambda leaf: np.broadcast_to(np.asarray(leaf), (64,) + np.shape(leaf)).copy(), wing_rock_params(14.3))
params = eqx.tree_at(lambda p: p.omega, batch, w)
guesses = jax.tree.map(lambda a: np.broadcast_to(a, (64,) + np.shape(a)).copy(), guess)
mesh = Mesh(np.array(jax.devices()), ("batch",))
f = jax.jit(jax.shard_map(jax.vmap(functools.partial(bp.member, config)), mesh=mesh, in_specs=P("batch"),
                          out_specs=P("batch"), check_vma=False))
t = time.perf_counter()
out = jax.block_until_ready(f(params, guesses))
print(f"finished in {time.perf_counter() - t:.1f} s (compilation included); {int(np.sum(out['outcome'] == 0))} of 64 branches")
"""


def _cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as fh:
        fields = fh.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main() -> int:
    mode = "lapack" if "--lapack" in sys.argv else "workaround"
    env = dict(os.environ, JAX_NUM_CPU_DEVICES="2", JAX_PLATFORMS="cpu", WINGROCK_JAX_CACHE="off")
    env.pop("XLA_FLAGS", None)
    proc = subprocess.Popen([sys.executable, "-c", CHILD, mode], env=env, stdout=subprocess.PIPE, text=True)
    last, idle_since = -1.0, time.monotonic()
    while proc.poll() is None:
        time.sleep(5)
        try:
            cpu = _cpu_seconds(proc.pid)
        except OSError:
            break
        if cpu > last + 0.05:
            last, idle_since = cpu, time.monotonic()
        elif time.monotonic() - idle_since > 30:
            proc.kill()
            print(f"{mode}: hung (no CPU used for 30 s after {last:.0f} s of CPU): the deadlock")
            return 1
    print(f"{mode}: {proc.stdout.read().strip()}")
    return proc.returncode


if __name__ == "__main__":
    sys.exit(main())
