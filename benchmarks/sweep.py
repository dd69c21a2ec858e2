"""Batch sweep benchmark: scaling over B, devices and processes, against AUTO-07p in the same run.

Prints, from one invocation on this machine:
- AUTO-07p's in-run time per branch (``auto_runner.run_auto_sweep`` over ``--auto`` values of ω:
  the AUTO processes' wall time, its compilation excluded);
- a warm single branch in-process (``wing_rock_branch``, median of 9);
- the scaling table: ``wingrock_jax.wingrock.sweep`` of B = ``--sizes`` values of ω in [4.2, 5.2]
  (δ = 0.2, ε = 1) on 1 and 2 CPU devices (``--devices``) and on 2 processes of 1 device each
  joined by ``jax.distributed.initialize`` on localhost (``--processes``), each configuration in
  fresh processes: first call (program loaded or compiled), warm call, per branch, CPU time over
  wall time (all threads of the process), peak RSS;
- a fresh ``wingrock sweep --omega 4.2:5.2:256`` process (cache warm after the first run): wall
  time, peak RSS, against AUTO's time for 256 branches;
- the issue's goals, met or missed.

Run it twice: the first run compiles every batch size (minutes). Usage:
``python benchmarks/sweep.py [--sizes 1,16,256,1024,4096] [--devices 1,2] [--processes 2] [--auto 8]``.
"""

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys

import record

HERE = os.path.dirname(os.path.abspath(__file__))
GOALS = {
    "cli_256_s": 1.9,
    "vs_auto": 50.0,
    "b4096_s": 20.0,
    "peak_mb_256": 1024.0,
    "single_s": 0.02,
    "cpu_per_wall": 1.8,
}

CHILD = r"""
import json, os, resource, sys, time
args = json.loads(sys.argv[1])
if args["processes"] > 1:
    import jax
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(coordinator_address=args["address"], num_processes=args["processes"],
                               process_id=args["rank"])
import numpy as np, jax
from wingrock_jax.wingrock import sweep
def timed(b):
    w = np.linspace(4.2, 5.2, b)
    t, c = time.perf_counter(), sum(os.times()[:2])
    sweep(w)
    return time.perf_counter() - t, sum(os.times()[:2]) - c
for b in args["sizes"]:
    first, _ = timed(b)
    # The large sizes run blocks whose program the smaller ones compiled: their first call is warm.
    warm, cpu = timed(b) if b <= 256 else (first, None)
    row = {"B": b, "first": first, "warm": warm, "cpu": cpu, "devices": len(jax.local_devices()),
           "processes": jax.process_count(), "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
    if jax.process_index() == 0:
        print(json.dumps(row), flush=True)
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _scaling(sizes, devices: int, processes: int) -> list[dict]:
    env = dict(os.environ, JAX_PLATFORMS="cpu", JAX_NUM_CPU_DEVICES=str(devices))
    env.pop("XLA_FLAGS", None)
    spec = {"sizes": sizes, "processes": processes, "address": f"127.0.0.1:{_free_port()}"}
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", CHILD, json.dumps(dict(spec, rank=r))],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for r in range(processes)
    ]
    rows = []
    for r, p in enumerate(procs):
        out, err = p.communicate()
        if p.returncode != 0:
            print(f"{devices} device(s), {processes} process(es) failed: {err.strip().splitlines()[-1:]}")
        if r == 0:
            rows = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    for row in rows:
        row["cpu_over_wall"] = None if row["cpu"] is None else row["cpu"] / row["warm"]
    return rows


def _fresh_cli(size: int) -> tuple[float, float]:
    """(wall [s], peak RSS [MB]) of a fresh ``wingrock sweep`` process over ``size`` values of ω."""
    code = (
        "import resource, subprocess, sys, time\n"
        "t = time.perf_counter()\n"
        f"subprocess.run([sys.executable, '-m', 'wingrock_jax.cli', 'sweep', '--omega', '4.2:5.2:{size}', "
        "'--json', '/dev/null'], check=True, capture_output=True)\n"
        "print(time.perf_counter() - t, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    wall, mb = out.stdout.split()
    return float(wall), float(mb)


def _auto_per_branch(count: int):
    sys.path.insert(0, HERE)
    import numpy as np
    from auto_runner import auto_available, run_auto_sweep

    if count < 1 or not auto_available():
        return None
    results, _ = run_auto_sweep(np.linspace(4.2, 5.2, count))
    return statistics.mean(r["wall_s"] for r in results)


def _single_branch() -> float:
    code = (
        "import statistics, time\nfrom wingrock_jax.wingrock import wing_rock_branch\nwing_rock_branch('augmented', 4.8)\nts = []\n"
        "for _ in range(9):\n    t = time.perf_counter(); wing_rock_branch('augmented', 4.8); ts.append(time.perf_counter() - t)\n"
        "print(statistics.median(ts))\n"
    )
    return float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)


def _verdict(ok: bool) -> str:
    return "met" if ok else "missed"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="1,16,256,1024,4096")
    parser.add_argument("--devices", default="1,2", help="CPU device counts of the one-process rows")
    parser.add_argument("--processes", type=int, default=2, help="processes of the distributed rows (0: none)")
    parser.add_argument("--auto", type=int, default=8, help="AUTO-07p branches timed (0: none)")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]

    auto = _auto_per_branch(args.auto)
    single = _single_branch()
    rows = []
    for d in (int(x) for x in args.devices.split(",")):
        rows += _scaling(sizes, d, 1)
    if args.processes > 1:
        rows += _scaling(sizes, 1, args.processes)
    cli_s, cli_mb = _fresh_cli(256)

    print(f"machine: {os.cpu_count()} CPU cores; load average {os.getloadavg()[0]:.2f} at the end")
    if auto is not None:
        print(f"AUTO-07p in-run time per branch: {auto:.3f} s ({args.auto} branches)")
    print(
        f"warm single branch in-process: {single * 1e3:.1f} ms"
        + (f" ({auto / single:.0f}x AUTO)" if auto else "")
        + f"; goal <= {GOALS['single_s']} s: {_verdict(single <= GOALS['single_s'])}"
    )
    print()
    print(
        "| B | devices x processes | first call [s] | warm [s] | per branch [ms] | CPU / wall | peak RSS [MB] | vs AUTO-07p |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        per = r["warm"] / r["B"]
        ratio = f"{auto / per:.0f}x" if auto else ""
        cpu = "" if r["cpu_over_wall"] is None else f"{r['cpu_over_wall']:.2f}"
        print(
            f"| {r['B']} | {r['devices']} x {r['processes']} | {r['first']:.2f} | {r['warm']:.3f} | {per * 1e3:.1f} | {cpu} "
            f"| {r['rss_mb']:.0f} | {ratio} |"
        )
    print()
    vs = auto * 256 / cli_s if auto else float("nan")
    print(
        f"fresh `wingrock sweep --omega 4.2:5.2:256` (every core): {cli_s:.2f} s, peak RSS {cli_mb:.0f} MB; "
        f"{vs:.1f}x AUTO-07p's {auto * 256 if auto else float('nan'):.1f} s"
    )
    print(
        f"  goal <= {GOALS['cli_256_s']} s: {_verdict(cli_s <= GOALS['cli_256_s'])}; goal >= {GOALS['vs_auto']:.0f}x AUTO: "
        f"{_verdict(vs >= GOALS['vs_auto'])}; goal <= {GOALS['peak_mb_256']:.0f} MB: {_verdict(cli_mb <= GOALS['peak_mb_256'])}"
    )
    big = [r for r in rows if r["B"] == 4096 and r["processes"] == 1]
    if big:
        best = min(r["warm"] for r in big)
        print(
            f"B = 4096, fastest one-process row: {best:.1f} s (goal <= {GOALS['b4096_s']} s: {_verdict(best <= GOALS['b4096_s'])})"
        )
    multi = [r for r in rows if r["B"] == 256 and r["devices"] > 1 and r["cpu_over_wall"] is not None]
    if multi:
        c = multi[0]["cpu_over_wall"]
        print(
            f"CPU time / wall, B = 256 on {multi[0]['devices']} devices: {c:.2f} (goal >= {GOALS['cpu_per_wall']}: {_verdict(c >= GOALS['cpu_per_wall'])})"
        )
    record.write(
        "sweep",
        [
            {
                "title": "Batch sweeps over ω ∈ [4.2, 5.2] (δ = 0.2, ε = 1)"
                + (f"; AUTO-07p {auto:.3f} s per branch in the same run" if auto else ""),
                "columns": [
                    "B",
                    "devices × processes",
                    "first call [s]",
                    "warm [s]",
                    "per branch [ms]",
                    "CPU / wall",
                    "peak RSS [MB]",
                    "vs AUTO-07p",
                ],
                "rows": [
                    [
                        r["B"],
                        f"{r['devices']} × {r['processes']}",
                        r["first"],
                        r["warm"],
                        r["warm"] / r["B"] * 1e3,
                        r["cpu_over_wall"],
                        r["rss_mb"],
                        f"{auto * r['B'] / r['warm']:.0f}×" if auto else None,
                    ]
                    for r in rows
                ],
            }
        ],
        [
            f"Warm single branch in-process {single * 1e3:.0f} ms"
            + (f" ({auto / single:.0f}× AUTO-07p)." if auto else "."),
            f"A fresh `wingrock sweep --omega 4.2:5.2:256` (every core): {cli_s:.1f} s, peak RSS {cli_mb:.0f} MB"
            + (f", {vs:.1f}× AUTO-07p's {auto * 256:.0f} s." if auto else "."),
        ],
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
