"""The ``wingrock`` command line: one sub-command per module in :mod:`wingrock_jax.commands`.

Each command module defines ``register(subparsers)``, which adds its parser and sets
``handler=run`` with ``run(args) -> int``. Bad input surfaces as a one-line error and exit code 2,
never a traceback.
"""

import argparse
import importlib
import sys

COMMANDS = ("hopf", "branch", "orbit", "reproduce", "sweep", "tune")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="wingrock",
        description="Continuation of wing-rock limit cycles (Ananthkrishnan & Sudhakar, 1996). "
        "Angles in degrees.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"wingrock_jax.commands.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except ValueError as err:
        print(f"wingrock {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
