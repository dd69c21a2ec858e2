"""wingrock-jax side by side with AUTO-07p (and a plain SciPy baseline), on the same work, in one run.

    python benchmarks/auto07p.py [--json FILE] [--quick]

Prints a table and writes ``--json FILE`` with ``fold_alpha_max_abs_diff_deg``,
``single_branch_ratio`` (AUTO's time / ours warm, nominal branch Hopf -> 16.5 deg with folds),
``sweep_ratio`` (AUTO's 64 branches over ω in [4.2, 5.2] one after another / ours as one batch,
warm), ``fold_curve_ratio`` ((α, ω) fold curve from its Bautin point to ω = 6.5), the cold
figures (fresh processes) and the machine. Skips cleanly, with a message, where AUTO-07p is not
installed (``apt-get install auto-07p gfortran``). AUTO runs with NTST=100, NCOL=4, tolerances
1e-10 (``auto_runner.py``): its fold α is self-converged to ~1e-9 deg there.
"""

import argparse
import json
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import auto_runner  # noqa: E402
import jax  # noqa: E402
import record  # noqa: E402
import scipy_baseline  # noqa: E402
from branch import fresh_process  # noqa: E402

from wingrock_jax.wingrock import sweep, wing_rock_branch, wing_rock_params  # noqa: E402

OMEGAS = (4.5, 4.8, 5.04, 5.2)


def median_time(fn, repeats=5):
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def compare_folds(report):
    worst = {"alpha": 0.0, "period": 0.0, "roll": 0.0}
    rows = []
    for omega in OMEGAS:
        ours = wing_rock_branch("augmented", omega).folds
        auto = auto_runner.run_auto_branch("augmented", omega)["folds"]
        if len(ours) != len(auto):
            raise SystemExit(f"fold count differs at omega={omega}: ours {len(ours)}, AUTO {len(auto)}")
        for sp, a in zip(sorted(ours, key=lambda s: s.lam), sorted(auto, key=lambda s: s["alpha_deg"])):
            d = {
                "alpha": abs(sp.lam - a["alpha_deg"]),
                "period": abs(sp.period - a["period_s"]),
                "roll": abs(math.degrees(sp.peaks[1]) - a["peak_roll_deg"]),
            }
            worst = {k: max(worst[k], d[k]) for k in worst}
            rows.append((omega, sp.lam, a["alpha_deg"], d["alpha"], sp.period, a["period_s"]))
    report["fold_alpha_max_abs_diff_deg"] = worst["alpha"]
    report["fold_period_max_abs_diff_s"] = worst["period"]
    report["fold_peak_roll_max_abs_diff_deg"] = worst["roll"]
    report["fold_rows"] = rows
    print(
        f"{'omega':>6s} {'fold alpha ours':>17s} {'AUTO-07p':>15s} {'|diff| deg':>11s} {'T ours':>12s} {'T AUTO':>12s}"
    )
    for r in rows:
        print(f"{r[0]:6.2f} {r[1]:17.10f} {r[2]:15.9f} {r[3]:11.1e} {r[4]:12.9f} {r[5]:12.9f}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", metavar="FILE")
    parser.add_argument("--quick", action="store_true", help="16 branches in the sweep instead of 64")
    args = parser.parse_args()
    if not auto_runner.auto_available():
        print(auto_runner.NOT_AVAILABLE_MESSAGE)
        print("benchmarks/auto07p.py: skipped (AUTO-07p not installed)")
        return 0
    report = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"{jax.devices()[0].platform}, jax {jax.__version__}",
        "date": time.strftime("%Y-%m-%d"),
    }
    compare_folds(report)

    # single branch: Hopf -> 16.5 deg, folds located
    ours_warm, _ = median_time(lambda: wing_rock_branch("augmented", 4.8))
    auto_times = [auto_runner.run_auto_branch("augmented", 4.8)["wall_s"] for _ in range(3)]
    auto_single = statistics.median(auto_times)
    report.update(
        single_branch_auto_s=auto_single,
        single_branch_ours_warm_s=ours_warm,
        single_branch_ratio=auto_single / ours_warm,
    )
    with tempfile.TemporaryDirectory() as cache:
        report["single_branch_ours_fresh_process_cold_s"] = fresh_process(cache)
        report["single_branch_ours_fresh_process_cache_warm_s"] = fresh_process(cache)

    # SciPy baseline: solve_ivp + finite-difference shooting
    t = time.perf_counter()
    scipy_result = scipy_baseline.run_scipy_branch(4.8)
    scipy_time = time.perf_counter() - t
    nominal = wing_rock_branch("augmented", 4.8)
    scipy_err = max(
        abs(a - b)
        for a, b in zip(sorted(f["alpha_deg"] for f in scipy_result["folds"]), sorted(sp.lam for sp in nominal.folds))
    )
    report.update(
        scipy_branch_s=scipy_time, scipy_ratio=scipy_time / ours_warm, scipy_fold_alpha_max_abs_diff_deg=scipy_err
    )

    # sweep: 64 omegas in [4.2, 5.2]
    n = 16 if args.quick else 64
    omegas = np.linspace(4.2, 5.2, n)
    ours_sweep, _ = median_time(lambda: sweep(omegas), repeats=3)
    _, auto_sweep = auto_runner.run_auto_sweep(list(omegas))
    report.update(
        sweep_size=n, sweep_auto_s=auto_sweep, sweep_ours_warm_s=ours_sweep, sweep_ratio=auto_sweep / ours_sweep
    )

    # fold curve (alpha, omega): Bautin -> 6.5
    import fold_curve as fc_bench

    params = wing_rock_params(14.3)
    fold = min(nominal.folds, key=lambda sp: sp.lam)
    ours_curve, _ = median_time(lambda: fc_bench.jax_curve(fold, params), repeats=3)
    fc = auto_runner.run_auto_fold_curve()
    label = min((c for c in fc["curves"] if "error" not in c), key=lambda c: c["start_alpha_deg"])["start_label"]
    auto_curve = sum(c["wall_s"] for c in fc["curves"] if c.get("start_label") == label and "error" not in c)
    report.update(
        fold_curve_auto_s=auto_curve, fold_curve_ours_warm_s=ours_curve, fold_curve_ratio=auto_curve / ours_curve
    )

    print()
    print(f"{'work':42s} {'AUTO-07p [s]':>13s} {'ours [s]':>10s} {'ratio':>8s}")
    print(
        f"{'nominal branch (Hopf -> 16.5 deg, folds)':42s} {auto_single:13.3f} {ours_warm:10.4f} {report['single_branch_ratio']:8.1f}"
    )
    print(
        f"{f'sweep, {n} branches, omega in [4.2, 5.2]':42s} {auto_sweep:13.3f} {ours_sweep:10.4f} {report['sweep_ratio']:8.1f}"
    )
    print(
        f"{'fold curve (alpha, omega), Bautin -> 6.5':42s} {auto_curve:13.3f} {ours_curve:10.4f} {report['fold_curve_ratio']:8.1f}"
    )
    print(
        f"{'SciPy solve_ivp + FD shooting, one branch':42s} {'':13s} {scipy_time:10.3f} {scipy_time / ours_warm:8.1f}  (SciPy / ours)"
    )
    print(
        f"fresh `wingrock branch` process: cold {report['single_branch_ours_fresh_process_cold_s']:.1f} s, "
        f"cache warm {report['single_branch_ours_fresh_process_cache_warm_s']:.1f} s"
    )
    print(
        f"max |fold alpha| difference to AUTO-07p: {report['fold_alpha_max_abs_diff_deg']:.1e} deg; SciPy baseline: {scipy_err:.1e} deg"
    )
    print(f"machine: {report['machine']}")
    record.write(
        "auto07p",
        [
            {
                "title": "Folds against AUTO-07p (NTST = 100, NCOL = 4, tolerances 1e-10)",
                "columns": [
                    "ω [rad/s]",
                    "fold α ours [deg]",
                    "AUTO-07p [deg]",
                    "|Δα| [deg]",
                    "T ours [s]",
                    "T AUTO-07p [s]",
                ],
                "rows": [
                    [r[0], f"{r[1]:.10f}", f"{r[2]:.9f}", f"{r[3]:.1e}", f"{r[4]:.9f}", f"{r[5]:.9f}"]
                    for r in report["fold_rows"]
                ],
            },
            {
                "title": "Time, side by side in one run (warm: compiled programs reused)",
                "columns": ["work", "AUTO-07p [s]", "wingrock-jax [s]", "ratio"],
                "rows": [
                    [
                        "nominal branch, Hopf → 16.5 deg, folds located",
                        auto_single,
                        ours_warm,
                        f"{auto_single / ours_warm:.1f}×",
                    ],
                    [f"sweep, {n} branches, ω ∈ [4.2, 5.2]", auto_sweep, ours_sweep, f"{auto_sweep / ours_sweep:.1f}×"],
                    [
                        "fold curve (α, ω), Bautin point → ω = 6.5",
                        auto_curve,
                        ours_curve,
                        f"{auto_curve / ours_curve:.1f}×",
                    ],
                    [
                        "SciPy solve_ivp + finite-difference shooting, one branch",
                        None,
                        f"{scipy_time:.3f} (SciPy)",
                        f"{scipy_time / ours_warm:.1f}× (SciPy / ours)",
                    ],
                ],
            },
        ],
        [
            f"Fresh `wingrock branch` process: cold {report['single_branch_ours_fresh_process_cold_s']:.1f} s, "
            f"cache warm {report['single_branch_ours_fresh_process_cache_warm_s']:.1f} s.",
            f"Largest fold α difference to AUTO-07p {report['fold_alpha_max_abs_diff_deg']:.1e} deg; "
            f"the SciPy baseline's {scipy_err:.1e} deg.",
        ],
    )
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
