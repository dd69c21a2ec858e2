"""The rich console that tables and messages are printed on.

On a terminal, rich fits tables to its width. Piped or redirected, rich would assume 80 columns
and wrap every row of a wide table over several lines; there the console is wide enough that a
row stays one line (a file or ``less -S`` shows it whole).
"""

import sys

PIPED_WIDTH = 200  # columns assumed when standard output is not a terminal


def console(stderr: bool = False):
    """A :class:`rich.console.Console` on stdout (or ``stderr``), :data:`PIPED_WIDTH` columns
    wide when that stream is not a terminal."""
    from rich.console import Console

    stream = sys.stderr if stderr else sys.stdout
    return Console(stderr=stderr, width=None if stream.isatty() else PIPED_WIDTH)
