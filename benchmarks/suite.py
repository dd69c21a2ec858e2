"""The test suite's time as CI sees it: the README's test command, from a fresh clone of HEAD with
an empty compilation cache, the whole suite and the ``not slow`` subset, each in a clone of its own.

    python benchmarks/suite.py [--only whole|quick]

The pytest command is read from the README's set-up line (the one ``.ci/run`` runs verbatim), so
the figure is of the command CI runs; the install and lint steps before it are not timed. Each
run's wall seconds, its pytest summary line and the goal (the whole suite in 240 s, the subset in
90 s) are recorded in ``results/suite.{json,md}``, beside the load average before and after.

The whole suite runs with ``-p suite_profile`` (``suite_profile.py``, a listener on JAX's
monitoring events that adds no measurable time) and its record says where the time went: the
seconds spent tracing, lowering and XLA-compiling in the test processes against the workers'
wall seconds, the tests that took longest with their compile share, and the programs that took
longest to compile, summed over the tests that compiled them.
"""

import argparse
import collections
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

import record  # noqa: E402

GOALS_S = {"whole": 240.0, "quick": 90.0}
TOP = 15  # rows of the profile tables


def readme_pytest() -> list[str]:
    """The pytest part of the README's test command, as argv."""
    text = (ROOT / "README.md").read_text()
    match = re.search(r"python -m pytest [^`\n&]*", text)
    if match is None:
        raise SystemExit("README.md has no `python -m pytest ...` command")
    return match.group(0).split()


def timed_run(argv: list[str], profile: bool = False) -> dict:
    """Wall seconds and pytest's summary line of ``argv`` run in a fresh clone of HEAD, with an
    empty compilation cache of its own; with ``profile``, under ``suite_profile`` and with its
    per-test records (``"profile"``)."""
    with tempfile.TemporaryDirectory(prefix="wingrock-suite-") as tmp:
        clone = Path(tmp) / "clone"
        subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
        env = dict(os.environ, PYTHONPATH=str(clone))
        if profile:
            env.update(PYTHONPATH=f"{clone}{os.pathsep}{HERE}", SUITE_PROFILE_DIR=tmp)
            argv = [*argv, "-p", "suite_profile"]
        env.pop("WINGROCK_JAX_CACHE", None)  # the suite's own cache: .jax_cache/ in the clone, empty
        load = os.getloadavg()[0]
        start = time.perf_counter()
        proc = subprocess.run(argv, cwd=clone, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - start
        tests = {}
        for file in Path(tmp).glob("worker-*.json"):
            tests.update(json.loads(file.read_text()))
    lines = [line for line in proc.stdout.splitlines() if re.search(r"\d+ (passed|failed|error)", line)]
    return {
        "wall_s": wall,
        "summary": lines[-1].strip("= ") if lines else "",
        "failed": [line for line in proc.stdout.splitlines() if line.startswith(("FAILED ", "ERROR "))],
        "rc": proc.returncode,
        "load_before": load,
        "load_after": os.getloadavg()[0],
        "profile": tests,
    }


def profile_tables(tests: dict) -> tuple[list[dict], list[str]]:
    """The tables and notes of a profiled run's per-test records (:mod:`suite_profile`)."""
    totals = {kind: sum(sum(t[kind].values()) for t in tests.values()) for kind in ("trace", "lower", "compile")}
    wall = sum(t["wall"] for t in tests.values())
    share = [
        [
            "all tests",
            wall,
            totals["trace"],
            totals["lower"],
            totals["compile"],
            (totals["trace"] + totals["lower"] + totals["compile"]) / wall if wall else None,
        ]
    ]
    rows = []
    for nodeid, t in sorted(tests.items(), key=lambda item: -item[1]["wall"])[:TOP]:
        jit = sum(sum(t[k].values()) for k in ("trace", "lower", "compile"))
        rows.append([nodeid, t["wall"], sum(t["compile"].values()), jit / t["wall"] if t["wall"] else None])
    programs = collections.Counter()
    users = collections.Counter()
    for t in tests.values():
        for name, seconds in t["compile"].items():
            programs[name] += seconds
            users[name] += 1
    program_rows = [[name, users[name], seconds] for name, seconds in programs.most_common(TOP)]
    tables = [
        {
            "title": "Where the whole suite's time went: the workers' seconds in tests, and in JAX's tracing, lowering and XLA compiling (in the test processes)",
            "columns": ["", "wall [s]", "trace [s]", "lower [s]", "XLA compile [s]", "share of wall"],
            "rows": share,
        },
        {
            "title": f"The {TOP} longest tests (setup, call and teardown), with the seconds they spent compiling",
            "columns": ["test", "wall [s]", "XLA compile [s]", "trace + lower + compile / wall"],
            "rows": rows,
        },
        {
            "title": f"The {TOP} programs that took longest to compile, over the tests that compiled them",
            "columns": ["program", "tests", "XLA compile [s]"],
            "rows": program_rows,
        },
    ]
    notes = [
        "The profile is of the whole suite's run: two workers, so their wall seconds add up to about twice the run's.",
        "jit(call_exported) is a stored program (the program store) compiled after it is loaded; subprocesses (fresh wingrock processes) are not profiled: their time is in the wall seconds of the test that starts them.",
    ]
    return tables, notes


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", choices=sorted(GOALS_S), help="one of the two runs")
    args = parser.parse_args(argv)
    command = readme_pytest()
    runs = {"whole": command, "quick": [*command, "-m", "not slow"]}
    rows, tables, notes = [], [], []
    for name, run_argv in runs.items():
        if args.only and name != args.only:
            continue
        # run_argv[0] is "python"
        result = timed_run([sys.executable, *run_argv[1:]], profile=name == "whole")
        for line in result["failed"]:  # pytest's short summary (-ra): which tests, and why
            print(f"  {line}", flush=True)
        notes += [f"{name}: {line}" for line in result["failed"]]
        if result["profile"]:
            tables, profile_notes = profile_tables(result["profile"])
            notes += profile_notes
        goal = GOALS_S[name]
        met = result["rc"] == 0 and result["wall_s"] <= goal
        print(
            f"{' '.join(run_argv)}: {result['wall_s']:.0f} s, {result['summary']} (goal {goal:.0f} s: "
            f"{'met' if met else 'missed'})",
            flush=True,
        )
        rows.append(
            [
                " ".join(run_argv),
                result["wall_s"],
                result["summary"],
                f"<= {goal:.0f} s ({'met' if met else 'missed'})",
                f"{result['load_before']:.1f} / {result['load_after']:.1f}",
            ]
        )
    record.write(
        "suite",
        [
            {
                "title": "The README's test command from a fresh clone of HEAD, empty compilation cache",
                "columns": ["command", "wall [s]", "pytest", "goal", "load before / after"],
                "rows": rows,
            },
            *tables,
        ],
        notes=notes,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
