"""Multiple shooting's Newton step: block elimination against dense LU, side by side.

On the field of ``tests/test_unstable_cycles.py`` (on w = 0: cycle r² = λ, period 2π, transverse
multiplier exp(2π(a0 + kλ)), here a0 = 0.5, k = 3), as it is ("plain") and in coordinates turned
by a fixed random rotation ("rotated": the unstable direction mixes into every component), at λ
where that multiplier is 1e8, 1e10 and 1e12, with m = 8, 16, 32 equal segments:

- time of one Newton step (the Jacobian by forward-mode autodiff and the bordered solve; jitted,
  best of 20) and of the solve alone, block / dense;
- accuracy: from the exact orbit with every segment start moved by 1e-6, Newton with λ pinned
  (row e_λ) to convergence; the residual's max-norm, the distance of the segment starts from the
  exact orbit, and the relative error of the transverse multiplier (from the product of the
  segment Jacobians at the converged point) against the closed form; and the solve's backward
  error ‖A x − b‖∞ / (‖A‖∞ ‖x‖∞) for a random b at the converged point.

    python benchmarks/experiments/ms_newton_solve.py
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
from timing import warm_time

from wingrock_jax._continuation import dense_bordered_solve
from wingrock_jax.integrators import FixedStepRK
from wingrock_jax.multiple_shooting import block_bordered_solve, multiple_shooting_problem
from wingrock_jax.shooting import PeriodicOrbitProblem, floquet_multipliers

A0, K = 0.5, 3.0


def oscillator(s, p):
    x, y, w = s
    rho = x * x + y * y
    g = p["lam"] - rho - p["c"] * w * w
    return jnp.stack([x * g - y, y * g + x, (p["a0"] + p["k"] * rho) * w + w**3 - w**5])


ROTATION = np.linalg.qr(np.random.default_rng(0).normal(size=(3, 3)))[0]


def rotated(s, p):
    q = jnp.asarray(ROTATION)
    return q.T @ oscillator(q @ s, p)


FIELDS = {"plain": (oscillator, np.eye(3)), "rotated": (rotated, ROTATION)}
PARAMS = {"lam": jnp.asarray(0.1), "c": jnp.asarray(0.5), "a0": jnp.asarray(A0), "k": jnp.asarray(K)}


def exact(problem, lam, rotation):
    """The cycle at λ in the field's coordinates (s = Qᵀu): segment starts at θ_0 + 2πi/m, θ_0
    putting s_0 on the phase condition s_0[0] = 0."""
    m = problem.segments
    theta = math.atan2(rotation[1, 0], rotation[0, 0]) + 2 * math.pi * np.arange(m) / m
    starts = math.sqrt(lam) * np.stack([-np.sin(theta), np.cos(theta), np.zeros(m)], axis=1) @ rotation
    return problem.pack(jnp.asarray(starts), 2 * math.pi, lam)


def ROW_LAM(problem):  # noqa: N802  (the pinned-λ row)
    return jnp.zeros(problem.n * problem.segments + 2).at[-1].set(1.0)


def make_step(problem, name):
    solve = dense_bordered_solve if name == "dense" else (lambda j, r, b: block_bordered_solve(problem, j, r, b))
    row = ROW_LAM(problem)

    @jax.jit
    def step(z, lam):
        jac = jax.jacfwd(problem.residual)(z, PARAMS)
        f = jnp.concatenate([problem.residual(z, PARAMS), (z[-1] - lam)[None]])
        return z - solve(jac, row, f), jac

    @jax.jit
    def solve_only(jac, f):
        return solve(jac, row, f)

    return step, solve_only


def main():
    print(
        f"{'field':>7} {'m':>3} {'mult':>6} | {'step block/dense':>16} {'solve block/dense':>17} | "
        f"{'residual dense':>14} {'block':>9} | {'start err dense':>15} {'block':>9} | {'mult err dense':>14} {'block':>9} | "
        f"{'backward dense':>14} {'block':>9}"
    )
    for (field, (vector_field, rotation)), m in ((f, m) for f in FIELDS.items() for m in (8, 16, 32)):
        single = PeriodicOrbitProblem(vector_field, 3, "lam", phase_index=0, integrator=FixedStepRK(96))
        problem = multiple_shooting_problem(single, np.full(m, 1 / m))
        steps = {name: make_step(problem, name) for name in ("dense", "block")}
        for target in (1e8, 1e10, 1e12):
            lam = (math.log(target) / (2 * math.pi) - A0) / K
            z_exact = exact(problem, lam, rotation)
            z0 = z_exact + 1e-6 * jnp.sin(jnp.arange(z_exact.shape[0]) + 1.0).at[-1].set(0.0)
            out = {}
            for name, (step, solve_only) in steps.items():
                z = z0
                for _ in range(8):
                    z, jac = step(z, lam)
                _, jac = step(z, lam)
                residual = float(jnp.max(jnp.abs(problem.residual(z, PARAMS))))
                start_err = float(jnp.max(jnp.abs(problem.starts(z) - problem.starts(z_exact))))
                mu = np.max(np.abs(np.asarray(floquet_multipliers(problem.monodromy_from_jacobian(jac)))))
                mu_exact = math.exp(2 * math.pi * (A0 + K * float(z[-1])))
                f = jnp.concatenate([problem.residual(z0, PARAMS), jnp.zeros(1)])
                b = jnp.asarray(np.random.default_rng(1).normal(size=f.shape[0]))
                a = np.vstack([np.asarray(jac), np.asarray(ROW_LAM(problem))])
                x = np.asarray(solve_only(jac, b))
                backward = np.max(np.abs(a @ x - np.asarray(b))) / (np.max(np.abs(a).sum(1)) * np.max(np.abs(x)))
                out[name] = (
                    warm_time(step, z0, lam, repeat=20, reduce=min),
                    warm_time(solve_only, jac, f, repeat=20, reduce=min),
                    residual,
                    start_err,
                    abs(mu / mu_exact - 1),
                    backward,
                )
            d, b = out["dense"], out["block"]
            print(
                f"{field:>7} {m:>3} {target:>6.0e} | {b[0] / d[0]:>16.2f} {b[1] / d[1]:>17.2f} | {d[2]:>14.1e} {b[2]:>9.1e} | "
                f"{d[3]:>15.1e} {b[3]:>9.1e} | {d[4]:>14.1e} {b[4]:>9.1e} | {d[5]:>14.1e} {b[5]:>9.1e}   "
                f"(step {d[0] * 1e3:.2f}/{b[0] * 1e3:.2f} ms, solve {d[1] * 1e6:.0f}/{b[1] * 1e6:.0f} us)"
            )


if __name__ == "__main__":
    main()
