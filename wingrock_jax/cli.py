"""The ``wingrock`` command line: one sub-command per module in :mod:`wingrock_jax.commands`.

Each command module defines ``register(subparsers)``, which adds its parser and sets
``handler=run`` with ``run(args) -> int``. Failures never show a traceback (README, "Failure
behaviour"): bad input is a one-line error and exit code 2; a solver that fails (an equinox or
XLA runtime error, a :class:`~wingrock_jax.errors.SolverError`) or a file that cannot be written (a full disk; the message names the file)
is a one-line error and exit code 1; Ctrl-C prints "interrupted" and exits 130. Files are
written atomically (:mod:`wingrock_jax.outputs`), so none of these leaves a half-written file.
"""

import argparse
import importlib
import sys

from . import _jax_setup

COMMANDS = ("hopf", "branch", "orbit", "reproduce", "sweep", "tune", "continue_")  # modules; continue_: "continue"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="wingrock",
        description="Continuation of wing-rock limit cycles (Ananthkrishnan & Sudhakar, 1996). Angles in degrees.",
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
        return int(args.handler(args) or 0)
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
