"""The progress line (:func:`wingrock_jax.console.progress`): on stderr only, shown by default on
a terminal alone, plain lines where forced into a log, a bar that counts with ``total``."""

import io
import re

from rich.console import Console

from wingrock_jax import console as console_module
from wingrock_jax.console import progress, progress_shown


def test_hidden_by_default_where_stderr_is_no_terminal(capsys):
    assert progress_shown(None) is False  # capsys's stderr is no terminal
    with progress("wingrock test: working", None) as advance:
        advance()
        print("result")
    captured = capsys.readouterr()
    assert captured.out == "result\n" and captured.err == ""
    assert progress_shown(False) is False and progress_shown(True) is True


def test_forced_into_a_log_it_is_two_plain_lines_on_stderr(capsys):
    with progress("wingrock test: working", True):
        print("result")
    captured = capsys.readouterr()
    assert captured.out == "result\n"
    lines = captured.err.splitlines()
    assert lines[0] == "wingrock test: working ..." and len(lines) == 2
    assert re.fullmatch(r"wingrock test: working: done in \d+\.\d s", lines[1])
    assert "\x1b" not in captured.err  # no control sequences in a log


def test_on_a_terminal_a_bar_counts_and_is_removed(monkeypatch):
    screen = io.StringIO()
    terminal = Console(file=screen, force_terminal=True, width=100)
    monkeypatch.setattr(console_module, "console", lambda stderr=False: terminal)
    with progress("wingrock test: chunks", True, total=3) as advance:
        for _ in range(3):
            advance()
    text = screen.getvalue()
    assert "wingrock test: chunks" in text and "3/3" in text
    assert "\x1b[2K" in text  # the line is erased at the end (transient)
