"""Nominal wing-rock branch (Hopf -> 16.5 deg, folds located): warm, cold, and against the same
branch computed through a ``diffrax.diffeqsolve``-based shooting residual. Ratios from one run.

    python benchmarks/branch.py [--repeats 5]

"cold (fresh process, empty cache)" and "fresh process, cache warm" time a whole
``wingrock branch`` process (and one with ``--json``, which adds the exact fold sensitivities);
"warm" times the API call in this process after a first call.
"""

import argparse
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

import diffrax
import jax

import wingrock_jax as wr
from wingrock_jax.periodic import continue_periodic, raw_to_branch, start_from_hopf
from wingrock_jax.wingrock import augmented, default_options, wing_rock_branch, wing_rock_hopf, wing_rock_params

AUTO_FOLDS = (13.890320011, 13.075179883)


def diffrax_branch():
    """The nominal branch with every flow through ``diffrax.diffeqsolve``: Dopri8 with 24
    constant steps per period, the same map as the hand-written fixed-step path (an adaptive
    controller makes the shooting map only piecewise smooth, and Newton's 1e-12 start
    tolerance then fails)."""
    integrator = wr.DiffraxIntegrator(controller=diffrax.ConstantStepSize(), dt0=1.0 / wr.wingrock.problem.N_STEPS)
    problem = wr.PeriodicOrbitProblem(augmented, 6, "alpha", 2, integrator, math.pi / 180)
    params = wing_rock_params(14.3)
    hopf = wing_rock_hopf().point
    z0, d, j = start_from_hopf(problem, params, hopf)
    raw = continue_periodic(problem, params, z0, d, default_options(), j)
    return raw_to_branch(problem, params, raw)


def timed(fn, repeats):
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), result


def fresh_process(cache_dir, *args):
    """Wall time [s] of a fresh ``wingrock branch`` process (its table output; ``--json`` would
    add the fold sensitivities) with the compilation cache in ``cache_dir``."""
    env = dict(os.environ, WINGROCK_JAX_CACHE=cache_dir)
    t = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "wingrock_jax.cli", "branch", *args], env=env, check=True, capture_output=True
    )
    return time.perf_counter() - t


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--skip-diffrax", action="store_true", help="skip the (slow to compile) diffeqsolve baseline")
    args = parser.parse_args()
    warm, br = timed(lambda: wing_rock_branch(), args.repeats)
    with tempfile.TemporaryDirectory() as cache:
        cold = fresh_process(cache)
        cached = fresh_process(cache)
        cached_json = fresh_process(cache, "--json", os.devnull)  # compiles the sensitivities
        cached_json = fresh_process(cache, "--json", os.devnull)
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, jax {jax.__version__}, {jax.devices()[0].platform}"
    )
    print(
        f"nominal branch: {len(br)} points, folds at {[round(sp.lam, 9) for sp in br.folds]} deg "
        f"(AUTO-07p {AUTO_FOLDS}; max |diff| {max(abs(a.lam - b) for a, b in zip(br.folds, AUTO_FOLDS)):.1e} deg)"
    )
    rows = [
        ("fixed-step Dopri8 (ours), warm", warm),
        ("fresh process, cache warm", cached),
        ("fresh process, cold", cold),
        ("fresh process --json (sensitivities), cache warm", cached_json),
    ]
    if not args.skip_diffrax:
        t = time.perf_counter()
        dbr = diffrax_branch()
        first = time.perf_counter() - t
        dwarm, dbr = timed(diffrax_branch, max(1, args.repeats // 2))
        rows.append(("diffeqsolve residual, warm", dwarm))
        rows.append(("diffeqsolve residual, first call", first))
        print(f"diffeqsolve branch: {len(dbr)} points, folds {[round(sp.lam, 9) for sp in dbr.folds]} deg")
    print(f"{'':50s} {'seconds':>10s} {'ratio to ours warm':>20s}")
    for name, sec in rows:
        print(f"{name:50s} {sec:10.4f} {sec / warm:20.1f}")


if __name__ == "__main__":
    main()
