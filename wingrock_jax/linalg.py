"""Small dense linear algebra for the branch program: no batched LAPACK call inside a batch.

Why not ``jnp.linalg`` as it is: under ``vmap`` its solves and eigenvalue calls become jaxlib's
batched LAPACK kernels, which on JAX 0.10 split a large batch over XLA:CPU's intra-op thread
pool and block until the pieces finish. With several host devices every pool thread can be such
a kernel at once, and then nothing runs the pieces: the sweep deadlocked at 32 members per
device (``benchmarks/experiments/lapack_deadlock.py``). So here every call runs member
by member under ``vmap`` (:func:`one_by_one`, a ``custom_vmap`` whose rule is ``lax.map``): a
LAPACK call without a batch never splits, so never waits on the pool.

A Gaussian elimination written in ``jax.numpy`` and unrolled over the columns (vectorised over
the batch, no custom call) runs a block as fast but compiles more slowly. Outside ``vmap`` these are ``jnp.linalg``'s.
"""

import jax
import jax.numpy as jnp


def one_by_one(f):
    """``f`` (a function of pytrees of arrays) run member by member under ``vmap``: its batched
    calls become a ``lax.map`` over the batch, nested vmaps included."""
    g = jax.custom_batching.custom_vmap(f)

    @g.def_vmap
    def rule(axis_size, in_batched, *args):
        if not any(jax.tree.leaves(in_batched)):  # e.g. jacfwd: only the tangents carry the batch
            out = f(*args)
            return out, jax.tree.map(lambda _: False, out)
        full = jax.tree.map(
            lambda x, b: x if b else jnp.broadcast_to(x, (axis_size,) + jnp.shape(x)), list(args), list(in_batched)
        )
        out = jax.lax.map(lambda a: g(*a), full)  # g again: an outer vmap comes back here
        return out, jax.tree.map(lambda _: True, out)

    return g


solve = one_by_one(jnp.linalg.solve)
solve.__doc__ = """x with ``a x = b``; a (m, m), b (m,) or (m, k) (``jnp.linalg.solve``, one by one under ``vmap``)."""
det = one_by_one(jnp.linalg.det)
det.__doc__ = """Determinant of a (m, m) (``jnp.linalg.det``, one by one under ``vmap``)."""
slogdet = one_by_one(jnp.linalg.slogdet)
slogdet.__doc__ = """(sign, log|det|) of a (m, m) (``jnp.linalg.slogdet``, one by one under ``vmap``)."""


def scaled_det(a):
    """det(a) / Π s_i of a square a (m, m), s_i = sqrt(‖a_i‖² + mean_j ‖a_j‖²), a_i its rows:
    in [−1, 1] by Hadamard's inequality (s_i ≥ ‖a_i‖), so no overflow however large m (many
    shooting segments); the sign and zeros of det(a). The mean term keeps the scale smooth
    where a row itself vanishes (a decoupled direction whose multiplier passes 1): dividing by
    that row's norm alone would turn the zero of det(a) into a jump of its sign."""
    sign, logdet = slogdet(a)
    squares = jnp.sum(a * a, axis=1)
    scales = 0.5 * jnp.log(squares + jnp.mean(squares))
    return sign * jnp.exp(logdet - jnp.sum(scales))


qr_complete = one_by_one(lambda a: jnp.linalg.qr(a, mode="complete"))
qr_complete.__doc__ = (
    """(q (k, k), r (k, l)) of a (k, l), the complete QR (``jnp.linalg.qr``), one by one under ``vmap``."""
)
_eigvals_one_by_one = one_by_one(jnp.linalg.eigvals)


@jax.custom_jvp
def eigvals(a):
    """Eigenvalues of a (m, m) (``jnp.linalg.eigvals``), member by member under ``vmap``."""
    return _eigvals_one_by_one(a)


@eigvals.defjvp
def _eigvals_jvp(primals, tangents):
    # LAPACK's own derivative: linearisable (the torus system's Newton), which custom_vmap is not.
    return jax.jvp(jnp.linalg.eigvals, primals, tangents)
