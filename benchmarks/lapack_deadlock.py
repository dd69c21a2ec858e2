"""Minimal reproducer of the 32-members-per-device stall: a JAX 0.10 (jaxlib) CPU deadlock.

On several host CPU devices (``--xla_force_host_platform_device_count``) each device runs its
program on XLA:CPU's intra-op thread pool, which has one thread per core. jaxlib's batched LAPACK
kernels (``lapack_dgetrf_ffi`` behind ``jnp.linalg.solve``, and the other batched
factorisations) split a large enough batch into chunks with ``jax::ParallelBatchMap``, schedule
them on that same pool and block until they finish. When every pool thread is such a kernel
(two devices, two cores, both inside a batched LU at once), nobody is left to run the chunks:
the process sleeps forever at 0 % CPU (gdb: both ``tf_XLAEigen`` threads in
``BlockingCounter::Wait`` under ``ParallelBatchMap`` / ``LuDecomposition``). Small batches run
inline and never block, which is why 8 members per device worked.

Usage: ``python benchmarks/lapack_deadlock.py [PER_DEVICE] [--jnp]`` (default 32). Prints the
time, or is stopped after 60 s and says it hung. ``--jnp`` runs the workaround the branch
program uses: :func:`wingrock_jax.linalg.solve`, Gaussian elimination written in ``jax.numpy``
(no LAPACK call, so nothing blocks; also faster for 8x8 systems under ``vmap``).
"""

import os
import subprocess
import sys
import time

CHILD = """
import os, sys, time
os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=2"
import jax, jax.numpy as jnp, numpy as np
jax.config.update("jax_enable_x64", True)
from jax.sharding import Mesh, PartitionSpec as P
per, use_jnp = int(sys.argv[1]), sys.argv[2] == "1"
if use_jnp:
    from wingrock_jax.linalg import solve
else:
    solve = jnp.linalg.solve
def body(a, b):
    # Two independent loops: XLA's thunk executor runs one of them on an intra-op pool thread.
    def loop(m, x0):
        return jax.lax.fori_loop(0, 5000, lambda _, x: solve(m, x + x0), x0)
    return loop(a, b) + loop(a.T, -b) + loop(2.0 * a, b) + loop(a @ a, 2.0 * b)
mesh = Mesh(np.array(jax.devices()), ("batch",))
f = jax.jit(jax.shard_map(jax.vmap(body), mesh=mesh, in_specs=P("batch"), out_specs=P("batch")))
rng = np.random.default_rng(0)
a = rng.normal(size=(2 * per, 9, 9)) + 9 * np.eye(9)
b = rng.normal(size=(2 * per, 9))
f(a, b).block_until_ready()
t = time.perf_counter(); f(a, b).block_until_ready()
print(f"{per} per device: {time.perf_counter() - t:.3f} s")
"""


def main() -> int:
    per = int(next((a for a in sys.argv[1:] if a.isdigit()), 32))
    use_jnp = "--jnp" in sys.argv
    cmd = [sys.executable, "-c", CHILD, str(per), "1" if use_jnp else "0"]
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    except subprocess.TimeoutExpired:
        print(f"{per} per device ({'jnp' if use_jnp else 'LAPACK'} solve): hung (stopped after 60 s)")
        return 1
    print(out.stdout.strip() or out.stderr.strip()[-2000:])
    return out.returncode


if __name__ == "__main__":
    sys.exit(main())
