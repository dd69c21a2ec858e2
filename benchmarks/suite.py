"""The test suite's time as CI sees it: the README's test command, from a fresh clone of HEAD with
an empty compilation cache, the whole suite and the ``not slow`` subset, each in a clone of its own.

    python benchmarks/suite.py [--only whole|quick]

The pytest command is read from the README's set-up line (the one ``.ci/run`` runs verbatim), so
the figure is of the command CI runs; the install and lint steps before it are not timed. Each
run's wall seconds, its pytest summary line and the goal (the whole suite in 240 s, the subset in
90 s) are recorded in ``results/suite.{json,md}``, beside the load average before and after.
"""

import argparse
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


def readme_pytest() -> list[str]:
    """The pytest part of the README's test command, as argv."""
    text = (ROOT / "README.md").read_text()
    match = re.search(r"python -m pytest [^`\n&]*", text)
    if match is None:
        raise SystemExit("README.md has no `python -m pytest ...` command")
    return match.group(0).split()


def timed_run(argv: list[str]) -> dict:
    """Wall seconds and pytest's summary line of ``argv`` run in a fresh clone of HEAD, with an
    empty compilation cache of its own."""
    with tempfile.TemporaryDirectory(prefix="wingrock-suite-") as tmp:
        clone = Path(tmp) / "clone"
        subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
        env = dict(os.environ, PYTHONPATH=str(clone))
        env.pop("WINGROCK_JAX_CACHE", None)  # the suite's own cache: .jax_cache/ in the clone, empty
        load = os.getloadavg()[0]
        start = time.perf_counter()
        proc = subprocess.run(argv, cwd=clone, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - start
    lines = [line for line in proc.stdout.splitlines() if re.search(r"\d+ (passed|failed|error)", line)]
    return {
        "wall_s": wall,
        "summary": lines[-1].strip("= ") if lines else "",
        "rc": proc.returncode,
        "load_before": load,
        "load_after": os.getloadavg()[0],
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", choices=sorted(GOALS_S), help="one of the two runs")
    args = parser.parse_args(argv)
    command = readme_pytest()
    runs = {"whole": command, "quick": [*command, "-m", "not slow"]}
    rows = []
    for name, run_argv in runs.items():
        if args.only and name != args.only:
            continue
        result = timed_run([sys.executable, *run_argv[1:]])  # run_argv[0] is "python"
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
            }
        ],
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
