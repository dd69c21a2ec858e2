"""Benchmark: the (α, ω) fold-of-cycles curve of the large nominal fold, from its Bautin point
up to ω = 6.5, wingrock-jax against AUTO-07p's same two-parameter continuation, side by side.

What is timed:
- AUTO-07p: the two ISW=2 runs from the LP label at ω = 4.8 (down to its MX end next to the
  Bautin point, and up to the UZ stop at ω = 6.5), wall time of the AUTO processes
  (``run_auto_fold_curve`` per-curve ``wall_s``).
- wingrock-jax: :func:`wingrock_jax.fold_curve` from the located fold at ω = 4.8, in
  both directions, the lower end located at the Bautin point by Newton on l1(ω) = 0; compiled
  programs warm (the compile time is printed separately), median of 3.

Accuracy: at every 4th AUTO point, our fold is re-located at AUTO's ω (one-parameter fold
locator, Newton to 1e-12) and its α compared with AUTO's; also the Bautin ω against AUTO's GH.

``python benchmarks/fold_curve.py``
"""

import statistics
import sys
import time
from pathlib import Path

import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import auto_runner  # noqa: E402
import record  # noqa: E402

import wingrock_jax as wr  # noqa: E402
from wingrock_jax.bifurcations import locate_jit  # noqa: E402
from wingrock_jax.wingrock import wing_rock_branch, wing_rock_params, wing_rock_problem  # noqa: E402
from wingrock_jax.wingrock.fold_curve import wing_rock_fold_curve  # noqa: E402


def jax_curve(fold, params):
    down = wing_rock_fold_curve(fold, params, "omega", -1)
    up = wing_rock_fold_curve(fold, params, "omega", +1)
    return down, up


def relocated_alpha(problem, down, up, omega):
    """Our fold α at exactly ``omega``: guess interpolated from our curve, then Newton."""
    p2 = np.concatenate([down.p2[::-1], up.p2[1:]])
    zs = np.concatenate(
        [np.c_[down.x0, down.period_s, down.alpha_deg][::-1], np.c_[up.x0, up.period_s, up.alpha_deg][1:]]
    )
    guess = np.array([np.interp(omega, p2, zs[:, j]) for j in range(zs.shape[1])])
    sol = locate_jit("fold", problem, jnp.asarray(guess), wing_rock_params(14.3, omega, 0.2, 1.0))
    return float(sol.value[-1]) if int(sol.result) == wr.Status.CONVERGED else float("nan")


def main() -> int:
    branch = wing_rock_branch("augmented", 4.8, 0.2, 1.0)
    params = wing_rock_params(14.3, 4.8, 0.2, 1.0)
    fold = min(branch.folds, key=lambda sp: sp.lam)  # the large-amplitude fold, 13.075 deg
    t0 = time.perf_counter()
    down, up = jax_curve(fold, params)
    first = time.perf_counter() - t0
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        down, up = jax_curve(fold, params)
        times.append(time.perf_counter() - t0)
    t_jax = statistics.median(times)
    print(
        f"wingrock-jax: {len(down) + len(up) - 1} points, ω {down.end['omega']:.9f} (Bautin) .. {up.p2[-1]:.6f}; "
        f"first call (compile included) {first:.2f} s, warm median {t_jax * 1e3:.1f} ms"
    )

    if not auto_runner.auto_available():
        print(auto_runner.NOT_AVAILABLE_MESSAGE)
        return 0
    fc = auto_runner.run_auto_fold_curve()
    label = min((c for c in fc["curves"] if "error" not in c), key=lambda c: c["start_alpha_deg"])["start_label"]
    curves = [c for c in fc["curves"] if c.get("start_label") == label and "error" not in c]
    t_auto = sum(c["wall_s"] for c in curves)
    n_auto = sum(len(c["omega"]) for c in curves)
    print(f"AUTO-07p:     {n_auto} points (NTST=100, NCOL=4), LP label {label}, both directions: {t_auto:.2f} s")
    for c in curves:
        print(
            f"   direction {c['direction']:+d}: ω {c['omega'][0]:.4f} -> {c['omega'][-1]:.6f}, end {c['end_type'][:70]}"
        )
    print(f"speed-up (AUTO / wingrock-jax, warm): {t_auto / t_jax:.1f}x")

    problem = wing_rock_problem("augmented")
    diffs, worst = [], (0.0, 0.0)
    for c in curves:
        for w, a in zip(c["omega"][::4], c["alpha_deg"][::4]):
            if not down.end["omega"] < w <= 6.5:
                continue
            d = abs(relocated_alpha(problem, down, up, float(w)) - a)
            diffs.append(d)
            worst = max(worst, (d, float(w)))
    print(
        f"accuracy: max |Δα| at {len(diffs)} matching ω = {worst[0]:.2e} deg (at ω = {worst[1]:.4f}), "
        f"median {np.median(diffs):.2e} deg"
    )
    gh = min(fc["gh"], key=lambda g: abs(g["omega"] - down.end["omega"]))
    print(
        f"Bautin point: wingrock-jax ω = {down.end['omega']:.9f}, AUTO GH ω = {gh['omega']:.9f}, "
        f"|Δω| = {abs(down.end['omega'] - gh['omega']):.1e}; AUTO's fold curve itself stops at ω = "
        f"{min(c['omega'][-1] for c in curves):.6f}, ours at {down.p2[-1]:.6f} (roll {down.peak_roll_deg[-1]:.2f} deg)"
    )
    record.write(
        "fold_curve",
        [
            {
                "title": "(α, ω) fold curve of the large fold, Bautin point → ω = 6.5, both directions from ω = 4.8",
                "columns": ["", "points", "first call [s]", "warm [s]", "ratio (AUTO-07p / ours, warm)"],
                "rows": [
                    ["wingrock-jax", len(down) + len(up) - 1, first, t_jax, f"{t_auto / t_jax:.1f}×"],
                    ["AUTO-07p (NTST = 100, NCOL = 4)", n_auto, None, t_auto, ""],
                ],
            },
            {
                "title": "Accuracy",
                "columns": ["what", "value"],
                "rows": [
                    [f"our fold re-located at {len(diffs)} of AUTO-07p's ω, max |Δα|", f"{worst[0]:.1e} deg"],
                    ["the same, median", f"{np.median(diffs):.1e} deg"],
                    [
                        "Bautin ω: ours against AUTO-07p's GH",
                        f"{down.end['omega']:.9f} against {gh['omega']:.9f} ({abs(down.end['omega'] - gh['omega']):.0e})",
                    ],
                ],
            },
        ],
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
