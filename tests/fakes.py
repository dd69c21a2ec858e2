"""Test doubles for the failure tests: a full disk, and computations replaced by stubs.

:func:`fill_disk`: files opened by :mod:`wingrock_jax.outputs` accept ``room`` bytes (or
characters) and then fail with ``OSError(ENOSPC)``, as a real full disk does part-way through.
:func:`replace_everywhere`: a function replaced in its defining module and in every command
module that imported it by name (commands import lazily or at module level, both work).
:func:`child_env`, :data:`FROM_A_TERMINAL` and :func:`wingrock_child`: a fresh ``wingrock`` process for the tests
that send it signals or give it another cache folder.
"""

import errno
import importlib
import os
import sys
from pathlib import Path

from wingrock_jax import outputs


class _FullFile:
    def __init__(self, fh, room: int):
        self._fh, self._room = fh, room

    def write(self, data):
        n = min(len(data), self._room)
        self._fh.write(data[:n])
        self._room -= n
        if n < len(data):
            raise OSError(errno.ENOSPC, "No space left on device")
        return n

    def __getattr__(self, name):
        return getattr(self._fh, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return self._fh.__exit__(*exc)


def fill_disk(monkeypatch, room: int = 100) -> None:
    """From now on (until ``monkeypatch`` undoes it) every file written by ``outputs`` fills up."""

    def full_open(path, mode="r", **kw):
        return _FullFile(open(path, mode, **kw), room)

    monkeypatch.setattr(outputs, "open", full_open, raising=False)


COMMAND_MODULES = ("branch", "hopf", "orbit", "reproduce", "sweep", "tune")


def replace_everywhere(monkeypatch, module: str, name: str, stub) -> None:
    """Replace ``module.name`` by ``stub``, also where a command module holds it by name."""
    monkeypatch.setattr(importlib.import_module(module), name, stub)
    for command in COMMAND_MODULES:
        mod = importlib.import_module(f"wingrock_jax.commands.{command}")
        if hasattr(mod, name):
            monkeypatch.setattr(mod, name, stub)


def forbid(monkeypatch, module: str, name: str) -> None:
    """Make ``module.name`` fail the test if it is called (the computing must not start)."""

    def called(*args, **kwargs):
        raise AssertionError(f"{module}.{name} was called: the computation started")

    replace_everywhere(monkeypatch, module, name, called)


ROOT = Path(__file__).resolve().parent.parent


def child_env(**overrides) -> dict:
    """The environment of a child process that imports this checkout, with the cache folder
    chosen by ``WINGROCK_JAX_CACHE`` in ``overrides`` (or the suite's): the JAX settings the
    parent's import of the package wrote to the environment are dropped, or the child would
    take them for the user's own."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_COMPILATION_CACHE", "JAX_PERSISTENT_CACHE"))}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    return env | overrides


# The first lines of a child that must take SIGINT and SIGTERM as one started from a terminal:
# a suite started in the background (``pytest ... &``) hands its children SIGINT ignored, as
# POSIX shells do for background jobs, and then Ctrl-C could not be tested. (Not a
# ``preexec_fn``: that forks the multithreaded test process.)
FROM_A_TERMINAL = (
    "import signal; signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM}); "
    "signal.signal(signal.SIGINT, signal.default_int_handler); signal.signal(signal.SIGTERM, signal.SIG_DFL)\n"
)


def wingrock_child(*argv) -> list[str]:
    """The command line of a fresh ``wingrock *argv`` process, signals as from a terminal."""
    return [
        sys.executable,
        "-c",
        FROM_A_TERMINAL + "import sys; from wingrock_jax.cli import main; sys.exit(main(sys.argv[1:]))",
        *argv,
    ]
