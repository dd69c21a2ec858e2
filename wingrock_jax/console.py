"""The rich console that tables and messages are printed on, and the progress line of every
command (:func:`progress`).

On a terminal, rich fits tables to its width. Piped or redirected, rich would assume 80 columns
and wrap every row of a wide table over several lines; there the console is wide enough that a
row stays one line (a file or ``less -S`` shows it whole).
"""

import contextlib
import sys
import time

PIPED_WIDTH = 200  # columns assumed when standard output is not a terminal
FIRST_RUN = " (a first run also traces and compiles)"  # the end of a progress line's text


def console(stderr: bool = False):
    """A :class:`rich.console.Console` on stdout (or ``stderr``), :data:`PIPED_WIDTH` columns
    wide when that stream is not a terminal."""
    from rich.console import Console

    stream = sys.stderr if stderr else sys.stdout
    return Console(stderr=stderr, width=None if stream.isatty() else PIPED_WIDTH)


def progress_shown(forced: bool | None) -> bool:
    """Whether a progress line is shown: ``forced`` (``--progress`` True, ``--no-progress``
    False), else only where stderr is a terminal (a log or a pipe gets no spinner's redraws)."""
    return sys.stderr.isatty() if forced is None else bool(forced)


@contextlib.contextmanager
def progress(text: str, forced: bool | None = None, total: int | None = None):
    """A progress line on stderr while the block runs, never on stdout (``--json -``): ``text``,
    the time elapsed, and with ``total`` a bar; yields ``advance()``, which counts one of
    ``total`` done. Shown as :func:`progress_shown` decides. On a terminal it is redrawn in place
    and removed at the end; forced where stderr is not one (a log), it is two plain lines, at the
    start and with the time taken at the end."""
    if not progress_shown(forced):
        yield lambda: None
        return
    out = console(stderr=True)
    if not out.is_terminal:
        start = time.perf_counter()
        out.print(f"{text} ...", highlight=False)
        yield lambda: None
        out.print(f"{text}: done in {time.perf_counter() - start:.1f} s", highlight=False)
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    columns = [SpinnerColumn(), TextColumn("{task.description}")]
    if total is not None:
        columns += [BarColumn(), MofNCompleteColumn()]
    with Progress(*columns, TimeElapsedColumn(), console=out, transient=True) as bar:
        task = bar.add_task(text, total=total)
        yield lambda: bar.advance(task)
