"""The README's Python blocks marked ``<!-- tested -->`` run, and print what their comments say.

A comment ``# -> TEXT`` on a line is the output of the statement it belongs to; a statement
printing several lines (a loop) lists them as ``# -> LINE 1 / LINE 2``. Statements run one by
one in one namespace, in a temporary working directory (the snippets write files). The module
runs after the unit tests (conftest.py), so the snippets reuse the programs those compiled.
"""

import ast
import contextlib
import io
import os
import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parent.parent / "README.md"
TESTED = re.compile(r"<!-- tested -->\n```python\n(.*?)```", re.S)
EXPECTED = re.compile(r"#\s*->\s*(.*?)\s*$", re.M)


def marked_blocks() -> list[str]:
    return TESTED.findall(README.read_text())


def expected_output(lines: list[str], first: int, last: int) -> list[str]:
    """The ``# -> ...`` comments on source lines first..last (1-based), as output lines."""
    found = []
    for line in lines[first - 1 : last]:
        match = EXPECTED.search(line)
        if match:
            found += [part.strip() for part in match.group(1).split(" / ")]
    return found


def run_block(source: str, namespace: dict) -> list[tuple[str, list[str], list[str]]]:
    """Run ``source`` statement by statement; (statement, printed lines, expected lines) for
    every statement with a ``# ->`` comment."""
    lines = source.splitlines()
    checks = []
    for node in ast.parse(source).body:
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            exec(compile(ast.Module([node], []), str(README), "exec"), namespace)
        expected = expected_output(lines, node.lineno, node.end_lineno)
        if expected:
            checks.append((ast.get_source_segment(source, node), out.getvalue().splitlines(), expected))
    return checks


def test_readme_has_marked_blocks_with_expected_output():
    blocks = marked_blocks()
    assert len(blocks) >= 2
    assert all(EXPECTED.search(block) for block in blocks)


@pytest.mark.parametrize("index", range(len(marked_blocks())))
def test_readme_block_prints_what_its_comments_say(index, nominal_branch, tmp_path):
    namespace: dict = {}
    previous = os.getcwd()
    os.chdir(tmp_path)
    try:
        checks = run_block(marked_blocks()[index], namespace)
    finally:
        os.chdir(previous)
    assert checks
    for statement, printed, expected in checks:
        assert printed == expected, statement
