"""Small dense linear algebra for the branch program: no batched LAPACK call inside a batch.

Why not ``jnp.linalg``: under ``vmap`` its solves and eigenvalue calls become jaxlib's batched
LAPACK kernels, which on JAX 0.10 split a large batch over XLA:CPU's intra-op thread pool and
block until the pieces finish. With several host devices every pool thread can be such a
kernel at once, and then nothing runs the pieces: the sweep deadlocked at 32 members per device
(``benchmarks/lapack_deadlock.py``; README, "Batch detuning sweeps"). So

- :func:`solve` and :func:`det` call LAPACK for one system (the fastest there: measured, the
  single branch ran 15 % slower with the elimination below), and under ``vmap`` become Gaussian
  elimination with partial pivoting written in ``jax.numpy``, unrolled over the (static, small:
  6 to 14) columns: every step one vectorised operation over the batch, no custom call at all;
- :func:`eigvals` keeps LAPACK (there is no ``jax.numpy`` eigenvalue solver) but runs it member by
  member under ``vmap`` (:func:`one_by_one`, a ``custom_vmap`` whose rule is ``lax.map``): a call
  with no batch never splits, so never waits on the pool.

Both forms agree to rounding (partial pivoting picks the same pivots).
"""

import jax
import jax.numpy as jnp


def _eliminate(a, b):
    """Row echelon form of [a | b] by partial pivoting: ``(u (m, m), c (m, k), sign)`` with
    u upper triangular, u x = c equivalent to a x = b, and sign the permutation's parity (±1)."""
    m = a.shape[0]
    aug = jnp.concatenate([a, b], axis=1)
    rows = jnp.arange(m)
    sign = jnp.ones((), a.dtype)
    for k in range(m - 1):
        col = jnp.where(rows >= k, jnp.abs(aug[:, k]), -1.0)
        p = jnp.argmax(col)
        # Swap rows k and p with masks (elementwise under vmap, no gather / scatter).
        is_p, is_k = (rows == p)[:, None], (rows == k)[:, None]
        row_p = jnp.sum(jnp.where(is_p, aug, 0.0), axis=0)
        row_k = aug[k]
        aug = jnp.where(is_k, row_p, jnp.where(is_p, row_k, aug))
        sign = jnp.where(p != k, -sign, sign)
        factors = jnp.where(rows > k, aug[:, k] / aug[k, k], 0.0)
        aug = aug - factors[:, None] * aug[k][None, :]
    return aug[:, :m], aug[:, m:], sign


def _solve_eliminated(a, b):
    vector = b.ndim == 1
    u, c, _ = _eliminate(a, b[:, None] if vector else b)
    m = a.shape[0]
    x = [None] * m
    for k in reversed(range(m)):
        s = c[k]
        for j in range(k + 1, m):
            s = s - u[k, j] * x[j]
        x[k] = s / u[k, k]
    x = jnp.stack(x)
    return x[:, 0] if vector else x


def _det_eliminated(a):
    u, _, sign = _eliminate(a, jnp.zeros((a.shape[0], 0), a.dtype))
    return sign * jnp.prod(jnp.diagonal(u))


SMALL_BATCH = 8  # below: one LAPACK call per member (lax.map); the unrolled elimination costs compile time


def _batched_by(unbatched, eliminated):
    """``unbatched`` (LAPACK, fastest for one system) outside ``vmap``; under it, for a batch of
    at least :data:`SMALL_BATCH`, ``eliminated`` (vectorised over the batch, no custom call), for
    a smaller one (the 4 fold slots of a single branch) one LAPACK call per member: measured, the
    elimination there made the single-branch program compile in 35 s instead of 25 s CPU."""
    f = jax.custom_batching.custom_vmap(unbatched)

    @f.def_vmap
    def rule(axis_size, in_batched, *args):
        if not any(in_batched):  # e.g. jacfwd: only the tangents carry the batch
            return unbatched(*args), False
        full = [x if b else jnp.broadcast_to(x, (axis_size,) + jnp.shape(x)) for x, b in zip(args, in_batched)]
        if axis_size < SMALL_BATCH:  # f again: an outer vmap (a sweep's members) comes back here
            return jax.lax.map(lambda a: f(*a), full), True
        return jax.vmap(eliminated)(*full), True

    return f


solve = _batched_by(jnp.linalg.solve, _solve_eliminated)
solve.__doc__ = """x with ``a x = b``; a (m, m), b (m,) or (m, k). A singular a gives inf / NaN, as LAPACK."""
det = _batched_by(jnp.linalg.det, _det_eliminated)
det.__doc__ = """Determinant of a (m, m)."""


def one_by_one(f):
    """``f`` (a function of pytrees of arrays) run member by member under ``vmap``: its batched
    calls become a ``lax.map`` over the batch, nested vmaps included. For the few LAPACK calls
    made once per member (the Hopf point's Lyapunov coefficient, the parameter derivatives)."""
    g = jax.custom_batching.custom_vmap(f)

    @g.def_vmap
    def rule(axis_size, in_batched, *args):
        if not any(jax.tree.leaves(in_batched)):  # e.g. jacfwd: only the tangents carry the batch
            out = f(*args)
            return out, jax.tree.map(lambda _: False, out)
        full = jax.tree.map(lambda x, b: x if b else jnp.broadcast_to(x, (axis_size,) + jnp.shape(x)), list(args), list(in_batched))
        out = jax.lax.map(lambda a: g(*a), full)  # g again: nested vmaps loop too
        return out, jax.tree.map(lambda _: True, out)

    return g


_eigvals_one_by_one = one_by_one(jnp.linalg.eigvals)


@jax.custom_jvp
def eigvals(a):
    """Eigenvalues of a (m, m) (``jnp.linalg.eigvals``), member by member under ``vmap``."""
    return _eigvals_one_by_one(a)


@eigvals.defjvp
def _eigvals_jvp(primals, tangents):
    # LAPACK's own derivative: linearisable (optimistix's Newton), which custom_vmap is not.
    return jax.jvp(jnp.linalg.eigvals, primals, tangents)
