"""Time to first answer: fresh ``wingrock`` processes against one AUTO-07p process, in one run.

    python benchmarks/startup.py [--quick] [--reproduce] [--notebook] [--json FILE] [--check]

Every wingrock-jax process is started fresh (``python -m wingrock_jax.cli ...``) with its own
compilation-cache folder (``WINGROCK_JAX_CACHE``): "cold" is an empty folder, "warm" the same
folder on the second run. Wall time and peak resident memory (``os.wait4``) are measured per
process. The peer is one AUTO-07p process computing the same nominal branch (Hopf point, then
the periodic branch to 16.5 deg with its folds), with its Fortran model already compiled
(``auto_runner.py``; the compile time is printed beside it). Ratios are ours / AUTO's, and each
row says whether the goal of the time-to-first-answer issue is met.

``--reproduce`` adds ``wingrock reproduce`` (cold and warm; minutes), ``--notebook`` executes
notebook 03 in a fresh Jupyter kernel (cold cache); the test suite's time is
``benchmarks/suite.py``'s. ``--quick`` measures only the ``--help`` rows and ``branch``.

The compile budget: every command of ``ANSWERS`` and ``wingrock continue`` of
``examples/bautin.py`` runs once more, fresh with an empty cache, under
``compile_profile.py``, which lists each program it compiles with its trace seconds, XLA compile
CPU seconds and executable MB (programs under ``SMALL_S`` of trace and compile are summed in one
row). ``--check`` measures only these and compares them against the last recorded
``results/startup.json`` (``startup_quick.json`` with ``--quick``: a quick run is recorded
apart), prints every program (and every command's total) that grew by more than ``GROWTH``
(and by more than the noise floor ``FLOOR``), exits 1 if one did, and records nothing.
"""

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

import auto_runner  # noqa: E402
import record  # noqa: E402

PROFILE_TITLE = "Compile cost per program"
GROWTH = 0.20  # --check flags a program whose cost grew by more than this fraction
FLOOR = {"trace [s]": 1.0, "XLA compile CPU [s]": 1.0, "executable [MB]": 0.1}  # and by more than this (load noise)
PROFILE_COLUMNS = ("command", "program", "count", "trace [s]", "XLA compile CPU [s]", "executable [MB]")
SMALL_S = 0.1  # programs with less trace + compile CPU are summed in one row per command

COMMANDS = ("continue", "hopf", "branch", "orbit", "reproduce", "sweep", "tune")
# The commands timed cold and warm, with the arguments a user would give.
ANSWERS = {
    "branch": ["branch", "--json", os.devnull],
    "hopf": ["hopf", "--json", os.devnull],
    "orbit": ["orbit", "--alpha", "14.3", "--json", os.devnull],
    "tune": ["tune", "--omega-start", "4.8", "--json", os.devnull],
}


# The commands profiled program by program: ANSWERS and a user's field.
PROFILED = {
    **ANSWERS,
    "continue": [
        "continue",
        f"{ROOT / 'examples' / 'bautin.py'}:bautin",
        "--parameter",
        "mu",
        "--range=-1:0.5",
        "--param",
        "a=1",
        "--json",
        os.devnull,
    ],
}


def measure(cmd: list[str], env: dict | None = None, cwd: Path | None = None) -> tuple[float, float]:
    """(wall seconds, peak resident MB) of one fresh process; exits on a failed command."""
    t = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t
    stderr = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"command failed: {' '.join(cmd)}\n{stderr[-2000:]}")
    return wall, usage.ru_maxrss / 1024.0


def wingrock(args: list[str], cache: Path) -> tuple[float, float]:
    env = dict(os.environ, WINGROCK_JAX_CACHE=str(cache))
    return measure([sys.executable, "-m", "wingrock_jax.cli", *args], env)


def profile(args: list[str], work: Path) -> list[dict]:
    """The programs one fresh ``wingrock`` process compiles, empty cache (compile_profile.py)."""
    out = work / "profile.json"
    env = dict(os.environ, WINGROCK_JAX_CACHE=str(work / "cache"))
    measure([sys.executable, str(HERE / "compile_profile.py"), "--out", str(out), "--", *args], env)
    return json.loads(out.read_text())


def profile_rows(command: str, programs: list[dict]) -> list[list]:
    """Table rows [command, program, count, trace s, compile CPU s, MB]: the programs above
    SMALL_S one by one, the rest in one row, and the command's total."""
    rows, small = [], []
    for p in programs:
        if p["trace_s"] + p["compile_cpu_s"] >= SMALL_S:
            rows.append([command, p["name"], p["count"], p["trace_s"], p["compile_cpu_s"], p["mb"]])
        else:
            small.append(p)
    if small:
        rows.append(
            [
                command,
                f"{len(small)} small programs",
                sum(p["count"] for p in small),
                sum(p["trace_s"] for p in small),
                sum(p["compile_cpu_s"] for p in small),
                sum(p["mb"] for p in small),
            ]
        )
    totals = [sum(p[k] for p in programs) for k in ("count", "trace_s", "compile_cpu_s", "mb")]
    return rows + [[command, "total", *totals]]


def grown(old_rows: list[list], new_rows: list[list], columns: list[str]) -> list[str]:
    """One line for each (command, program) of ``new_rows`` whose trace, compile or MB grew by
    more than GROWTH against ``old_rows`` (and by more than FLOOR); rows of a program missing
    from the other table are not compared (a new program shows in its command's total)."""
    old = {(r[0], r[1]): r for r in old_rows}
    lines = []
    for row in new_rows:
        before = old.get((row[0], row[1]))
        if before is None or "small programs" in str(row[1]):
            continue
        for col, floor in FLOOR.items():
            i = columns.index(col)
            a, b = before[i], row[i]
            if a is not None and b is not None and b > (1 + GROWTH) * a and b - a > floor:
                lines.append(
                    f"{row[0]} {row[1]}: {col} {a:.3g} -> {b:.3g} (+{100 * (b / a - 1) if a else float('inf'):.0f} %)"
                )
    return lines


def compile_budget(quick: bool) -> list[list]:
    """The profile table (PROFILE_COLUMNS) of every PROFILED command (``branch`` if ``quick``),
    each in a fresh process with an empty cache; printed as it goes."""
    table = []
    print(f"{'command':9s} {'program':44s} {'n':>4s} {'trace':>8s} {'compile':>8s} {'MB':>7s}")
    with tempfile.TemporaryDirectory() as tmp:
        for name, cmd in PROFILED.items():
            if quick and name != "branch":
                continue
            (Path(tmp) / name).mkdir()
            for r in profile_rows(name, profile(cmd, Path(tmp) / name)):
                table.append(r)
                print(f"{r[0]:9s} {r[1]:44s} {r[2]:4d} {r[3]:8.2f} {r[4]:8.2f} {r[5]:7.2f}", flush=True)
    return table


def recorded_profile(name: str) -> tuple[list[str], list[list]] | None:
    """(columns, rows) of the compile profile last recorded as ``results/NAME.json``, or None."""
    path = record.RESULTS / f"{name}.json"
    if not path.exists():
        return None
    for table in json.loads(path.read_text()).get("tables", []):
        if table.get("title", "").startswith(PROFILE_TITLE):
            return table["columns"], table["rows"]
    return None


def auto_process() -> dict:
    """One AUTO-07p computation of the nominal branch (its executable compiled first)."""
    _, compile_s = auto_runner.build_executable()
    walls = [auto_runner.run_auto_branch("augmented")["wall_s"] for _ in range(3)]
    return {"wall_s": sorted(walls)[1], "compile_s": compile_s}


def notebook_fresh(cache: Path) -> float:
    """Wall seconds to execute notebook 03 in a fresh kernel with an empty cache."""
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(ROOT / "notebooks" / "03_gradient_tuning.ipynb", as_version=4)
    os.environ["WINGROCK_JAX_CACHE"] = str(cache)
    t = time.perf_counter()
    NotebookClient(
        nb, timeout=1800, kernel_name="python3", resources={"metadata": {"path": str(ROOT / "notebooks")}}
    ).execute()
    return time.perf_counter() - t


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="only the --help rows and branch")
    parser.add_argument("--reproduce", action="store_true", help="also `wingrock reproduce`, cold and warm")
    parser.add_argument("--notebook", action="store_true", help="also notebook 03 in a fresh kernel")
    parser.add_argument("--json", metavar="FILE", help="write the rows as JSON")
    parser.add_argument(
        "--check",
        action="store_true",
        help=f"compare the compile profile with the last record; exit 1 if a program grew by > {GROWTH:.0%}%",
    )
    args = parser.parse_args(argv)
    record_name = "startup_quick" if args.quick else "startup"  # a quick run keeps the full record
    baseline = recorded_profile(record_name) if args.check else None
    if args.check and baseline is None:
        raise SystemExit(f"--check needs a recorded compile profile in {record.RESULTS / record_name}.json")
    if args.check:
        lines = grown(baseline[1], compile_budget(args.quick), baseline[0])
        print("\n".join(lines) or f"no program grew by more than {GROWTH:.0%} against the record")
        return 1 if lines else 0

    auto = auto_process() if auto_runner.auto_available() else None
    if auto is None:
        print(auto_runner.NOT_AVAILABLE_MESSAGE)
    base = auto["wall_s"] if auto else None
    rows = []

    def row(what, cache, wall, mb, goal_ratio=None, goal_s=None, goal_mb=None):
        ratio = wall / base if base else None
        limits = [g for g in (goal_ratio and base and goal_ratio * base, goal_s) if g]
        met = all(wall <= g for g in limits) and (goal_mb is None or mb <= goal_mb)
        goal = " ".join(
            filter(
                None,
                [
                    goal_ratio and f"<={goal_ratio:g}x AUTO",
                    goal_s and f"<={goal_s:g} s",
                    goal_mb and f"<={goal_mb:g} MB",
                ],
            )
        )
        rows.append(
            {
                "what": what,
                "cache": cache,
                "wall_s": wall,
                "peak_mb": mb,
                "ratio_to_auto": ratio,
                "goal": goal,
                "met": met if goal else None,
            }
        )
        print(
            f"{what:34s} {cache:5s} {wall:8.2f} s {mb:7.0f} MB  {'' if ratio is None else f'{ratio:7.2f}x'}"
            f"  {goal:28s} {'' if not goal else ('met' if met else 'MISSED')}",
            flush=True,
        )

    print(f"=== startup.py {time.strftime('%Y-%m-%d %H:%M:%S')}; machine {platform.machine()}, {os.cpu_count()} cores")
    if auto:
        print(
            f"AUTO-07p process, nominal branch: {auto['wall_s']:.3f} s (its Fortran model compiled in "
            f"{auto['compile_s']:.2f} s{' earlier' if auto['compile_s'] == 0 else ''})"
        )
    print(f"{'what':34s} {'cache':5s} {'wall':>10s} {'peak':>10s}  {'/AUTO':>8s}  goal")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name in ("",) + COMMANDS:
            wall, mb = wingrock([name, "--help"] if name else ["--help"], tmp / "help-cache")
            row(f"wingrock {name} --help".replace("  ", " "), "-", wall, mb, goal_ratio=0.5)
        for name, cmd in ANSWERS.items():
            if args.quick and name != "branch":
                continue
            cache = tmp / f"{name}-cache"
            for state in ("cold", "warm"):
                wall, mb = wingrock(cmd, cache)
                row(
                    f"wingrock {' '.join(c for c in cmd if c != os.devnull)}",
                    state,
                    wall,
                    mb,
                    goal_ratio=15 if state == "cold" else 2,
                    goal_mb=500 if name == "branch" else None,
                )
        if args.reproduce:
            cache = tmp / "reproduce-cache"
            for state, goal in (("cold", 45), ("warm", 8)):
                wall, mb = wingrock(["reproduce", "--out", str(tmp / f"out-{state}")], cache)
                row("wingrock reproduce", state, wall, mb, goal_s=goal, goal_mb=1200)
        if args.notebook:
            row("notebook 03, fresh kernel", "cold", notebook_fresh(tmp / "nb-cache"), float("nan"), goal_s=60)
        shutil.rmtree(tmp, ignore_errors=True)
    profile_table = compile_budget(args.quick)
    if args.json:
        Path(args.json).write_text(
            json.dumps({"auto": auto, "rows": rows, "profile": [PROFILE_COLUMNS, *profile_table]}, indent=2) + "\n"
        )
    record.write(
        record_name,
        [
            {
                "title": "Time to first answer: every command as a fresh process; cold = empty compilation cache, "
                "warm = its second run" + (f"; AUTO-07p computes the nominal branch in {base:.2f} s" if base else ""),
                "columns": ["command", "cache", "wall [s]", "peak memory [MB]", "/ AUTO-07p", "goal"],
                "rows": [
                    [
                        r["what"],
                        r["cache"],
                        r["wall_s"],
                        None if r["peak_mb"] != r["peak_mb"] else r["peak_mb"],  # NaN: not measured
                        None if r["ratio_to_auto"] is None else f"{r['ratio_to_auto']:.2f}×",
                        r["goal"] and f"{r['goal']} ({'met' if r['met'] else 'missed'})",
                    ]
                    for r in rows
                ],
            },
            {
                "title": f"{PROFILE_TITLE}: each command fresh with an empty cache; trace = its jaxpr traces, "
                "compile = XLA's CPU seconds (all threads), executable = the serialized CPU executable; "
                f"programs under {SMALL_S:g} s summed in one row",
                "columns": list(PROFILE_COLUMNS),
                "rows": profile_table,
            },
        ],
        [f"Load average at the end: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores."],
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
