"""Run a notebook's code cells top to bottom inside the test process.

The cells run in IPython's ``InteractiveShell`` (the interpreter ipykernel wraps), with their
standard output and rich displays captured. In-process, a notebook reuses every program the
suite has already traced and compiled; a fresh kernel (nbclient) traces them all again, which
cost 3-4 minutes of the 10-minute CI budget on 2 cores. ``notebooks/make_*.py`` still execute
the committed notebooks in a real kernel with nbclient when they are regenerated.
"""

import contextlib
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import nbformat
from IPython.core.displayhook import DisplayHook
from IPython.core.interactiveshell import InteractiveShell
from IPython.utils.capture import capture_output


class _ResultHook(DisplayHook):
    """Keeps the MIME bundle of each cell's result (as a kernel sends it) instead of printing it."""

    def write_output_prompt(self):
        return None

    def write_format_data(self, format_dict, md_dict=None):
        self.shell.results.append(format_dict)


class _Shell(InteractiveShell):
    """IPython's shell without an event loop: ``%matplotlib inline`` only selects the backend
    and registers the PNG formatter for figures."""

    displayhook_class = _ResultHook
    results: list = []

    def enable_gui(self, gui=None):
        return None


@dataclass
class NotebookRun:
    """What the cells printed (``text``; ``cell_texts`` per code cell), and the MIME bundles
    they displayed or returned as results (``displays``; a figure has an ``image/png`` entry)."""

    text: str = ""
    cell_texts: list[str] = field(default_factory=list)
    displays: list[dict] = field(default_factory=list)


def run_notebook(path: Path, cwd: Path) -> NotebookRun:
    """Execute every code cell of ``path`` in order in a fresh namespace, working directory
    ``cwd``; the first cell that raises fails the run with the cell's source in the message."""
    nb = nbformat.read(path, as_version=4)
    shell = _Shell.instance()
    shell.reset(new_session=True)
    shell.results = []
    run = NotebookRun()
    previous = os.getcwd()
    os.chdir(cwd)
    try:
        for number, cell in enumerate(c for c in nb.cells if c.cell_type == "code"):
            with capture_output() as captured:
                result = shell.run_cell(cell.source, store_history=True)
            run.text += captured.stdout
            run.cell_texts.append(captured.stdout)
            run.displays.extend(output.data for output in captured.outputs)
            run.displays.extend(shell.results)
            shell.results = []
            if not result.success:
                raise AssertionError(
                    f"{path.name}: code cell {number + 1} raised {result.error_in_exec or result.error_before_exec!r}\n"
                    f"{cell.source}\n{captured.stderr[-2000:]}"
                )
    finally:
        os.chdir(previous)
        with contextlib.suppress(Exception):
            shell.reset(new_session=True)
    return run


def committed_cell_texts(path: Path) -> list[str]:
    """What each code cell of the committed notebook ``path`` printed (its stdout streams)."""
    nb = nbformat.read(path, as_version=4)
    return [
        "".join(o.text for o in cell.outputs if o.output_type == "stream" and o.name == "stdout")
        for cell in nb.cells
        if cell.cell_type == "code"
    ]


NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def same_output(fresh: str, committed: str, rel: float = 1e-6, abs_: float = 1e-7) -> bool:
    """Whether two printed texts are the same: equal outside their numbers, and every number
    equal to within ``rel`` relative or ``abs_`` absolute. Float64 results differ in their last
    digits between CPUs and library versions, and a central difference or a relative error of
    1e-8 in its leading digits; a different result (a fold curve ending at another ω, 5e-5
    apart) is caught."""
    if NUMBER.split(fresh) != NUMBER.split(committed):
        return False
    numbers = zip(NUMBER.findall(fresh), NUMBER.findall(committed), strict=True)
    return all(math.isclose(float(a), float(b), rel_tol=rel, abs_tol=abs_) for a, b in numbers)
