"""Every code block of README.md and the docs pages runs, and prints what the page shows.

A fenced ``python``, ``bash``, ``console``, ``sh`` or ``shell`` block follows an HTML comment that
says what is done with it: ``<!-- tested -->`` (run here and compared), ``<!-- tested in a fresh
process -->`` (run and compared in a Python process of its own: a block that must come before JAX
starts), or ``<!-- not run: WHY -->``
for a block that is not meant to run here, with the reason (it installs, it is run verbatim by
``.ci/run``, another test runs the same code, or it needs a cluster). Other fences (``text``,
``bibtex``) are displays: equations, file layouts, output.

In a tested Python block a comment ``# -> TEXT`` on a line of a statement, or on a comment line
after it, is the output of that statement; a statement printing several lines (a loop) lists them as ``# -> LINE 1 / LINE 2``.
Statements run one by one in one namespace per block, in a temporary working directory (the
snippets write files). In a tested shell block a line ``$ COMMAND`` runs in that directory (with
a copy of ``examples/``), and the lines up to the next ``$`` are its standard output and error.
The module runs after the unit tests (conftest.py), so the blocks reuse the programs those compiled.
"""

import ast
import contextlib
import io
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
RUNNABLE = {"python", "bash", "console", "sh", "shell"}
FENCE = re.compile(
    r"(?:<!--\s*(tested(?: in a fresh process)?|not run:(?:(?!-->).)*?)\s*-->\n)?^```(\w*)\n(.*?)^```", re.S | re.M
)
FRESH = "tested in a fresh process"
EXPECTED = re.compile(r"#\s*->\s*(.*?)\s*$", re.M)


def blocks() -> list[tuple[str, str | None, str, str]]:
    """(page and index, marker, language, source) of every runnable block of every page."""
    found = []
    for page in PAGES:
        runnable = [m for m in FENCE.finditer(page.read_text()) if m.group(2) in RUNNABLE]
        for index, match in enumerate(runnable):
            found.append((f"{page.relative_to(ROOT)}:{index}", match.group(1), match.group(2), match.group(3)))
    return found


def runnable_blocks(language: str) -> list[tuple[str, str]]:
    return [
        (name, source)
        for name, marker, lang, source in blocks()
        if marker and marker.startswith("tested") and (lang == "python") == (language == "python")
    ]


def fresh_blocks() -> set[str]:
    """The names of the blocks marked to run in a fresh process."""
    return {name for name, marker, _, _ in blocks() if marker == FRESH}


def expected_output(lines: list[str], first: int, last: int) -> list[str]:
    """The ``# -> ...`` comments on source lines first..last (1-based), as output lines."""
    found = []
    for line in lines[first - 1 : last]:
        match = EXPECTED.search(line)
        if match:
            found += [part.strip() for part in match.group(1).split(" / ")]
    return found


def run_block(source: str, namespace: dict, name: str) -> list[tuple[str, list[str], list[str]]]:
    """Run ``source`` statement by statement; (statement, printed lines, expected lines) for
    every statement with a ``# ->`` comment."""
    lines = source.splitlines()
    checks = []
    body = ast.parse(source).body
    for node, after in zip(body, [*(n.lineno - 1 for n in body[1:]), len(lines)]):
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            exec(compile(ast.Module([node], []), name, "exec"), namespace)
        expected = expected_output(lines, node.lineno, after)  # its lines and the comments after it
        if expected:
            checks.append((ast.get_source_segment(source, node), out.getvalue().splitlines(), expected))
    return checks


def run_fresh(source: str, name: str, cwd: Path) -> list[tuple[str, list[str], list[str]]]:
    """``run_block`` in a new Python process without a device count chosen (the test process's
    JAX backend started long before)."""
    driver = (
        "import json, sys; sys.path.insert(0, sys.argv[1]); from test_readme import run_block; "
        "print(json.dumps(run_block(sys.stdin.read(), {}, sys.argv[2])))"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "JAX_NUM_CPU_DEVICES")}
    run = subprocess.run(
        [sys.executable, "-c", driver, str(ROOT / "tests"), name],
        input=source,
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    return [tuple(check) for check in json.loads(run.stdout.splitlines()[-1])]


def shell_session(source: str) -> list[tuple[str, list[str]]]:
    """(command, expected output lines) for each ``$ COMMAND`` line of a shell block."""
    session = []
    for line in source.splitlines():
        if line.startswith("$ "):
            session.append((line[2:], []))
        elif session:
            session[-1][1].append(line.rstrip())
    return session


def test_every_runnable_block_says_whether_it_runs():
    assert len(runnable_blocks("python")) >= 5
    for name, marker, _, source in blocks():
        assert marker, f"{name}: mark it <!-- tested --> or <!-- not run: WHY -->"
        if marker.startswith("tested"):
            assert EXPECTED.search(source) or "$ " in source, f"{name}: a tested block shows its output"
        else:
            assert len(marker.removeprefix("not run:").strip()) >= 20, f"{name}: say why it is not run"


def test_readme_states_the_recorded_suite_times():
    """The README's suite figures are those ``benchmarks/suite.py`` recorded, for the command the
    README gives."""
    readme = (ROOT / "README.md").read_text()
    rows = json.loads((ROOT / "benchmarks" / "results" / "suite.json").read_text())["tables"][0]["rows"]
    recorded = {"not slow" in command: wall for command, wall, *_ in rows}
    whole = re.search(r"the whole suite took (\d+) s", readme)
    quick = re.search(r"the `not slow` subset (\d+) s", readme)
    assert whole and quick, "README.md states both suite figures"
    assert int(whole.group(1)) == round(recorded[False]) and int(quick.group(1)) == round(recorded[True])
    assert all(command.startswith("python -m pytest -q -n 2 --dist loadgroup") for command, *_ in rows)


def test_readme_is_one_screenful_and_its_test_command_is_what_ci_runs():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 200
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()[-1]
    assert f"```bash\n{ci}\n```" in readme
    for target in re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", readme):  # its links to the docs and files
        assert (ROOT / target).exists(), target


@pytest.mark.slow
@pytest.mark.parametrize("name,source", runnable_blocks("python"), ids=[n for n, _ in runnable_blocks("python")])
def test_python_block_prints_what_its_comments_say(name, source, nominal_branch, tmp_path):
    if name in fresh_blocks():
        checks = run_fresh(source, name, tmp_path)
    else:
        previous = os.getcwd()
        os.chdir(tmp_path)
        try:
            checks = run_block(source, {}, name)
        finally:
            os.chdir(previous)
    assert checks
    for statement, printed, expected in checks:
        assert printed == expected, statement


@pytest.mark.slow
@pytest.mark.parametrize("name,source", runnable_blocks("shell"), ids=[n for n, _ in runnable_blocks("shell")])
def test_shell_block_prints_what_the_page_shows(name, source, tmp_path):
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    env = dict(os.environ, COLUMNS="100", PYTHONPATH=os.environ.get("PYTHONPATH", str(ROOT)))
    session = shell_session(source)
    assert session
    for command, expected in session:
        run = subprocess.run(
            ["bash", "-c", command],
            cwd=tmp_path,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            timeout=300,
        )
        printed = [line.rstrip() for line in run.stdout.splitlines()]
        assert printed == expected, command
