"""The ``wingrock`` command line: one sub-command per module in :mod:`wingrock_jax.commands`.

Each command module defines ``register(subparsers)``, which adds its parser and sets
``handler=run`` with ``run(args) -> int``. Failures never show a traceback (docs: "Status values and
stop reasons"): bad input is a one-line error and exit code 2; a solver that fails (an equinox or
XLA runtime error, a :class:`~wingrock_jax.errors.SolverError`) or a file that cannot be written (a full disk; the message names the file)
is a one-line error and exit code 1; Ctrl-C prints "interrupted" and exits 130, SIGTERM prints
"terminated" and exits 143. Files are written atomically and a command's outputs together
(:mod:`wingrock_jax.outputs`), so none of these leaves a half-written file, nor some of a
command's new outputs without the others.

A command computes in a worker thread while the main thread waits for it and takes the signals
(:func:`run_command`): Python runs a signal handler only in the main thread and only between
bytecodes, so a main thread blocked in an XLA compilation (which can last minutes) would answer
Ctrl-C only when XLA returns. The main thread answers within :data:`POLL_S`.
"""

import argparse
import importlib
import os
import signal
import sys
import threading

from . import _jax_setup, outputs

COMMANDS = ("hopf", "branch", "orbit", "reproduce", "sweep", "tune", "continue_")  # modules; continue_: "continue"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="wingrock",
        description="Continuation of wing-rock limit cycles (Ananthkrishnan & Sudhakar, 1996), and of the cycles of "
        "your own vector field (continue). Wing-rock angles in degrees; continue works in your field's units.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"wingrock_jax.commands.{name}").register(sub)
    from .commands.common import accept_negative_values

    for command in (parser, *sub.choices.values()):
        accept_negative_values(command)
    return parser


def _version() -> str:
    """The installed package's version (its metadata: no import of the package's modules)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("wingrock-jax")
    except PackageNotFoundError:
        return "unknown (not installed)"


EXIT_BAD_INPUT = 2
EXIT_FAILED = 1
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as shells report it
EXIT_TERMINATED = 143  # 128 + SIGTERM
SHOW_CURSOR = "\x1b[?25h"
POLL_S = 0.1  # how often the main thread looks whether the command's thread has ended [s]


class Terminated(BaseException):
    """SIGTERM, raised in the main thread as Ctrl-C raises KeyboardInterrupt."""


def _terminate(signum, frame):
    raise Terminated


def run_command(handler, args) -> int:
    """``handler(args)`` inside :func:`wingrock_jax.outputs.output_set`, in a daemon thread while
    this (main) thread waits and takes SIGINT and SIGTERM; the handler's exception, if any, is
    raised here. On a signal the command's temporaries are removed
    (:func:`wingrock_jax.outputs.abandon`), one line "interrupted" (or "terminated") is printed
    and the process exits at once with 130 (143), without waiting for the computation (an XLA
    compilation cannot be stopped). Called from another thread, the handler runs in it."""

    def work():
        with outputs.output_set():
            result["code"] = int(handler(args) or 0)

    result = {}
    if threading.current_thread() is not threading.main_thread():
        work()
        return result["code"]

    def guarded():
        try:
            work()
        except BaseException as err:
            result["error"] = err

    worker = threading.Thread(target=guarded, name=f"wingrock-{args.command}", daemon=True)
    term = signal.getsignal(signal.SIGTERM)
    if term is not signal.SIG_IGN:  # as a background job may have been started
        signal.signal(signal.SIGTERM, _terminate)
    try:
        worker.start()
        while worker.is_alive():
            worker.join(POLL_S)
    except (KeyboardInterrupt, Terminated) as sig:
        for other in (signal.SIGINT, signal.SIGTERM):  # a second Ctrl-C must not cut the clean-up short
            signal.signal(other, signal.SIG_IGN)
        outputs.abandon()
        word, code = (
            ("terminated", EXIT_TERMINATED) if isinstance(sig, Terminated) else ("interrupted", EXIT_INTERRUPTED)
        )
        print(f"wingrock {args.command}: {word}", file=sys.stderr)
        for stream in (sys.stdout, sys.stderr):
            if stream.isatty():  # a progress display hides the cursor, and cannot show it again
                stream.write(SHOW_CURSOR)
            stream.flush()
        os._exit(code)  # the worker may be inside XLA; no interpreter shutdown waits for it
    finally:
        if term is not signal.SIG_IGN:
            signal.signal(signal.SIGTERM, term)
    if "error" in result:
        raise result["error"]
    return result["code"]


def main(argv: list[str] | None = None) -> int:
    try:
        parser = build_parser()
    except KeyboardInterrupt:
        print("wingrock: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    args = parser.parse_args(argv)
    if getattr(args, "compile_bound", False):
        _jax_setup.favour_compile_time()
    prefix = f"wingrock {args.command}"
    try:
        if getattr(args, "all_cores", False):  # before JAX starts: one CPU device per core (or --devices)
            _jax_setup.use_all_cores(args.devices)
        return run_command(args.handler, args)
    except KeyboardInterrupt:
        print(f"{prefix}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except ValueError as err:
        from wingrock_jax.errors import SolverError  # valid input, but a solve did not converge

        if isinstance(err, SolverError):
            print(f"{prefix}: solver failed: {_one_line(err)}", file=sys.stderr)
            return EXIT_FAILED
        print(f"{prefix}: error: {_one_line(err)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as err:
        where = f"{err.filename}: " if err.filename else ""
        print(f"{prefix}: error: {where}{err.strerror or _one_line(err)}", file=sys.stderr)
        return EXIT_FAILED
    except Exception as err:
        if not _is_solver_error(err):
            raise
        print(f"{prefix}: solver failed: {_solver_message(err)}", file=sys.stderr)
        return EXIT_FAILED


def _one_line(err: BaseException) -> str:
    """The first non-empty line of an exception's message."""
    lines = [line.strip() for line in str(err).splitlines() if line.strip()]
    return lines[0] if lines else type(err).__name__


def _solver_message(err: BaseException) -> str:
    """The one line that says what failed: equinox wraps its message ("...EquinoxRuntimeError:
    <message>") between lines about stacks and debugging advice."""
    marker = "EquinoxRuntimeError: "
    for line in str(err).splitlines():
        if marker in line:
            return line.split(marker, 1)[1].strip()
    return _one_line(err)


def _is_solver_error(err: BaseException) -> bool:
    """Whether ``err`` is a runtime error of a JAX program: an ``equinox.EquinoxRuntimeError``
    (``eqx.error_if``, an optimistix/diffrax ``throw``, max steps) or a ``jax.errors.JaxRuntimeError``.
    Looked up in ``sys.modules``: neither can be raised unless its library is imported, and this
    module must not import JAX."""
    classes = []
    equinox = sys.modules.get("equinox")
    if equinox is not None:
        classes.append(equinox.EquinoxRuntimeError)
    jax = sys.modules.get("jax")
    if jax is not None:
        classes.append(jax.errors.JaxRuntimeError)
    return bool(classes) and isinstance(err, tuple(classes))


if __name__ == "__main__":
    sys.exit(main())
