"""Convergence study of the nominal folds: Dopri8 step count and Newton tolerance.

    python benchmarks/experiments/convergence.py

Prints fold α [deg] and period [s] per setting, and their distance to the finest setting and to
AUTO-07p (NTST=100, self-converged to ~1e-9 deg).
"""

import wingrock_jax as wr
from wingrock_jax.wingrock import wing_rock_branch

AUTO = ((13.890320011, 2.638071013), (13.075179883, 2.546532012))


def main() -> None:
    rows = []
    for n_steps in (16, 24, 32, 48, 64, 96):
        for tol in (1e-8, 1e-10):
            br = wing_rock_branch(n_steps=n_steps, options=wr.wingrock.problem.default_options(newton_tol=tol))
            rows.append((n_steps, tol, [(sp.lam, sp.period) for sp in br.folds]))
    ref = rows[-1][2]
    print(
        f"{'steps':>5s} {'newton_tol':>10s} {'fold 1 alpha':>16s} {'fold 2 alpha':>16s} {'|dalpha| vs finest':>19s} {'|dT| vs finest':>15s} {'|dalpha| vs AUTO':>17s}"
    )
    for n, tol, folds in rows:
        da = max(abs(f[0] - r[0]) for f, r in zip(folds, ref))
        dt = max(abs(f[1] - r[1]) for f, r in zip(folds, ref))
        dauto = max(abs(f[0] - a[0]) for f, a in zip(folds, AUTO))
        print(f"{n:5d} {tol:10.0e} {folds[0][0]:16.10f} {folds[1][0]:16.10f} {da:19.1e} {dt:15.1e} {dauto:17.1e}")


if __name__ == "__main__":
    main()
