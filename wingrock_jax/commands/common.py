"""Argument helpers shared by the sub-commands: model and oscillator options, JSON output."""

import argparse
import json
import sys
import textwrap

from ..defaults import MODEL_NAMES, NOMINAL_DELTA, NOMINAL_EPS, NOMINAL_OMEGA
from ..validation import check_nonnegative, check_positive


def command_help(description: str, example: str) -> dict:
    """``add_parser`` keywords for a sub-command's ``--help``: the one-paragraph ``description``
    wrapped to 78 columns, then ``example``, a command line shown as written."""
    return {
        "description": textwrap.fill(description, 78),
        "epilog": f"example:\n  {example}",
        "formatter_class": argparse.RawDescriptionHelpFormatter,
    }


def add_model_args(parser: argparse.ArgumentParser, default_model: str = "augmented") -> None:
    parser.add_argument("--model", default=default_model, help=f"one of {', '.join(MODEL_NAMES)} (default {default_model})")
    parser.add_argument("--omega", default=NOMINAL_OMEGA, help=f"oscillator frequency ω > 0 [rad/s] (default {NOMINAL_OMEGA})")
    parser.add_argument("--delta", default=NOMINAL_DELTA, help=f"oscillator damping δ >= 0 (default {NOMINAL_DELTA})")
    parser.add_argument("--eps", default=NOMINAL_EPS, help=f"coupling ε >= 0 (default {NOMINAL_EPS})")


def oscillator_values(args) -> tuple[float, float, float]:
    """(ω, δ, ε) from parsed arguments, validated (one-line ValueError on bad input)."""
    return (
        check_positive("omega", args.omega),
        check_nonnegative("delta", args.delta),
        check_nonnegative("eps", args.eps),
    )


def add_json_arg(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", metavar="FILE", help="write the result as JSON to FILE ('-' for standard output)")


def write_json(record: dict, target: str | None) -> None:
    """Write ``record`` to ``target`` ('-' is standard output); nothing if target is None."""
    if target is None:
        return
    text = json.dumps(record, indent=2)
    if target == "-":
        sys.stdout.write(text + "\n")
    else:
        with open(target, "w") as fh:
            fh.write(text + "\n")
