"""How the way a user's field is written sets the cost of every Newton iteration, measured.

The same vector field, Rössler's (x' = −y − z, y' = x + a y, z' = b + z(x − c); b = 2, c = 4,
a = 0.3), written two ways:

- **matrix**: ``C @ m(x)``, its coefficients C (3, 20) on the monomials m(x) of degree ≤ 3
  (how a polynomial or a linear system is often written);
- **scalar**: the same sums written out as scalar products of state components.

For each form it prints the compile time and the run time of the shooting residual with its full
Jacobian (``jacfwd`` through 64 Dopri8 steps, integral phase condition: what every Newton
iteration of a cycle branch builds), for one member and for a ``vmap`` batch of 8, and the
ratios, side by side in one process. The two forms' Jacobians agree to 1e-12 (checked).

Usage: ``python benchmarks/experiments/field_form.py``.
"""

import itertools
import time

import jax
import jax.numpy as jnp
import numpy as np
from timing import warm_time

from wingrock_jax.integrators import FixedStepRK
from wingrock_jax.shooting import PeriodicOrbitProblem

BATCH = 8
MONOMIALS = tuple(t for d in range(4) for t in itertools.combinations_with_replacement(range(3), d))


def _coefficients():
    """C (3, 20) of Rössler's field at b = 2, c = 4, with a read from the parameter dict (so
    the matrix's a-entry is the one runtime value: C = C0 + a·Ca)."""
    c0, ca = np.zeros((3, len(MONOMIALS))), np.zeros((3, len(MONOMIALS)))
    col = {t: i for i, t in enumerate(MONOMIALS)}
    c0[0, col[(1,)]], c0[0, col[(2,)]] = -1.0, -1.0
    c0[1, col[(0,)]] = 1.0
    ca[1, col[(1,)]] = 1.0
    c0[2, col[()]], c0[2, col[(0, 2)]], c0[2, col[(2,)]] = 2.0, 1.0, -4.0
    return jnp.asarray(c0), jnp.asarray(ca)


C0, CA = _coefficients()


def matrix_form(x, p):
    m = jnp.stack([jnp.prod(x[jnp.asarray(t, dtype=int)]) if t else jnp.ones(()) for t in MONOMIALS])
    return (C0 + p["a"] * CA) @ m


def scalar_form(x, p):
    return jnp.stack([-x[1] - x[2], x[0] + p["a"] * x[1], 2.0 + x[2] * (x[0] - 4.0)])


def measure(field):
    """(compile s, one member s, batch of BATCH s, the batch's Jacobians (BATCH, 4, 5))."""
    problem = PeriodicOrbitProblem(field, 3, "a", 0, FixedStepRK(64), phase="integral")

    def jacobian(z, p):
        return jax.jacfwd(lambda w: problem.with_reference(z).residual(w, p))(z)

    rng = np.random.default_rng(0)
    z = jnp.asarray(
        np.concatenate([rng.uniform(-1, 1, (BATCH, 3)), np.full((BATCH, 1), 5.9), np.full((BATCH, 1), 0.3)], axis=1)
    )
    params = {"a": jnp.linspace(0.25, 0.35, BATCH)}
    start = time.perf_counter()
    batch = jax.jit(jax.vmap(jacobian)).lower(z, params).compile()
    compile_s = time.perf_counter() - start
    single = jax.jit(jacobian)
    return compile_s, warm_time(single, z[0], {"a": params["a"][0]}), warm_time(batch, z, params), batch(z, params)


def main() -> int:
    rows = {name: measure(field) for name, field in (("matrix", matrix_form), ("scalar", scalar_form))}
    np.testing.assert_allclose(rows["matrix"][3], rows["scalar"][3], rtol=1e-12, atol=1e-12)
    print("residual + Jacobian, Rössler's field, 64 Dopri8 steps (7 warm runs, median)")
    print(f"{'form':8} {'compile [s]':>12} {'1 member [ms]':>14} {f'{BATCH} members [ms]':>15}")
    for name, (compile_s, one, batch, _) in rows.items():
        print(f"{name:8} {compile_s:12.2f} {one * 1e3:14.2f} {batch * 1e3:15.2f}")
    (cm, om, bm, _), (cs, os_, bs, _) = rows["matrix"], rows["scalar"]
    print(f"matrix / scalar: compile {cm / cs:.2f}x, 1 member {om / os_:.1f}x, {BATCH} members {bm / bs:.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
