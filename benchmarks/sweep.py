"""Batch sweep benchmark: vmapped branches against a Python loop of single-branch calls.

Runs, in one invocation, side by side on this machine:
- ``wingrock_jax.sweep.sweep`` for B = 1, 4, 16, 64, 256 values of ω in [4.2, 5.2] (δ = 0.2,
  ε = 1; folds located, jumps and hysteresis found), warm (median of repeats);
- a Python loop of ``wing_rock_branch`` (warm) over 8 of those ω, per branch;
- peak resident memory of a fresh process running B = 256 (``resource.getrusage``);
- a fresh ``wingrock sweep --omega 4.2:5.2:256`` process, with the compilation cache warm;
- optionally (``--devices 2``) B = 64 on 2 host devices, in a subprocess.

Prints one table of times and ratios. The first run of each batch size compiles (minutes); run
it twice to see warm numbers for the fresh-process rows. Usage: ``python benchmarks/sweep.py
[--sizes 1,4,16,64,256] [--devices 2]``.
"""

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time

import numpy as np

GOALS = {"b64_warm_s": 0.3, "cli_256_s": 2.0, "peak_mb_256": 2048.0}


def _median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def _peak_rss_child(size: int, extra_env=None) -> tuple[float, float]:
    """(peak RSS [MB], sweep wall time [s]) of a fresh process running one sweep of ``size``."""
    code = (
        "import resource, time, numpy as np\n"
        "from wingrock_jax import sweep as sw\n"
        f"w = np.linspace(4.2, 5.2, {size})\n"
        "t = time.perf_counter(); sw.sweep(w); dt = time.perf_counter() - t\n"
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, dt)\n"
    )
    env = dict(os.environ, **(extra_env or {}))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    mb, dt = out.stdout.split()[-2:]
    return float(mb), float(dt)


def _sharded_child(size: int, n_devices: int) -> float:
    code = (
        "import time, numpy as np, jax\n"
        "from wingrock_jax import sweep as sw\n"
        f"w = np.linspace(4.2, 5.2, {size})\n"
        "sw.sweep(w)\n"
        "ts = []\n"
        "for _ in range(3):\n"
        "    t = time.perf_counter(); sw.sweep(w); ts.append(time.perf_counter() - t)\n"
        "print(len(jax.devices()), sorted(ts)[1])\n"
    )
    env = dict(os.environ, XLA_FLAGS=f"--xla_force_host_platform_device_count={n_devices}")
    try:
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True,
                             timeout=600)
    except (subprocess.TimeoutExpired, subprocess.CalledProcessError) as err:
        print(f"sharded run on {n_devices} host devices failed: {type(err).__name__}")
        return None
    return float(out.stdout.split()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="1,4,16,64,256")
    parser.add_argument("--loop", type=int, default=8, help="single-branch calls in the Python loop")
    parser.add_argument("--devices", type=int, default=0, help="also time B=64 on this many host devices")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]

    import wingrock_jax as wr
    from wingrock_jax import sweep as sw

    # Python loop of single-branch calls (warm: a first pass compiles and is not timed).
    omegas = np.linspace(4.2, 5.2, args.loop)
    for w in omegas:  # warm-up: compiles, and traces the torus locator some members need
        wr.wing_rock_branch("augmented", float(w))
    t = time.perf_counter()
    for w in omegas:
        wr.wing_rock_branch("augmented", float(w))
    loop_per_branch = (time.perf_counter() - t) / len(omegas)

    rows = []
    for b in sizes:
        w = np.linspace(4.2, 5.2, b)
        t = time.perf_counter()
        sw.sweep(w)  # compile or load
        first = time.perf_counter() - t
        warm = _median_time(lambda: sw.sweep(w), 3 if b <= 64 else 2)
        rows.append((b, first, warm, warm / b))

    peak_mb, _ = _peak_rss_child(256)
    t = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "wingrock_jax.cli", "sweep", "--omega", "4.2:5.2:256", "--json", os.devnull],
        check=True, capture_output=True,
    )
    cli_s = time.perf_counter() - t
    sharded = _sharded_child(64, args.devices) if args.devices > 1 else None

    print(f"machine: {os.cpu_count()} CPU cores; ru_maxrss of this process {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")
    print(f"Python loop of wing_rock_branch (warm): {loop_per_branch * 1e3:8.1f} ms per branch ({args.loop} calls)")
    print()
    print(f"{'B':>5} {'first call [s]':>15} {'warm [s]':>10} {'per branch [ms]':>16} {'loop / batch':>13}")
    for b, first, warm, per in rows:
        print(f"{b:>5} {first:>15.2f} {warm:>10.3f} {per * 1e3:>16.2f} {loop_per_branch / per:>12.1f}x")
    print()
    b64 = next((r[2] for r in rows if r[0] == 64), None)
    if b64 is not None:
        print(f"B = 64 warm: {b64:.3f} s (goal <= {GOALS['b64_warm_s']} s: {'met' if b64 <= GOALS['b64_warm_s'] else 'missed'})")
    if sharded is not None and b64 is not None:
        print(f"B = 64 warm on {args.devices} host devices: {sharded:.3f} s ({b64 / sharded:.2f}x the 1-device time)")
    print(f"fresh `wingrock sweep --omega 4.2:5.2:256` process: {cli_s:.2f} s (goal <= {GOALS['cli_256_s']} s: {'met' if cli_s <= GOALS['cli_256_s'] else 'missed'})")
    print(f"peak RSS of a fresh process running B = 256: {peak_mb:.0f} MB (goal < {GOALS['peak_mb_256']:.0f} MB: {'met' if peak_mb < GOALS['peak_mb_256'] else 'missed'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
