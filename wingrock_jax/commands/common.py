"""Argument helpers shared by the sub-commands: model and oscillator options, output files."""

import argparse
import sys
import textwrap

from ..outputs import STDOUT, check_distinct, check_output, json_text, write_text
from ..wingrock.defaults import MODEL_NAMES, NOMINAL_DELTA, NOMINAL_EPS, NOMINAL_OMEGA
from ..wingrock.ranges import PARAMETER_RANGES, check_parameter


def command_help(description: str, example: str) -> dict:
    """``add_parser`` keywords for a sub-command's ``--help``: the one-paragraph ``description``
    wrapped to 78 columns, then ``example``, a command line shown as written."""
    return {
        "description": textwrap.fill(description, 78),
        "epilog": f"example:\n  {example}",
        "formatter_class": argparse.RawDescriptionHelpFormatter,
    }


def add_model_args(parser: argparse.ArgumentParser, default_model: str = "augmented") -> None:
    parser.add_argument(
        "--model", default=default_model, help=f"one of {', '.join(MODEL_NAMES)} (default {default_model})"
    )
    for name, default in (("omega", NOMINAL_OMEGA), ("delta", NOMINAL_DELTA), ("eps", NOMINAL_EPS)):
        parser.add_argument(f"--{name}", default=default, help=f"{range_help(name)} (default {default})")


def range_help(name: str) -> str:
    """``"oscillator frequency ω in [0.1, 20] rad/s"``: a parameter's meaning and valid range."""
    return PARAMETER_RANGES[name].describe()


def oscillator_values(args) -> tuple[float, float, float]:
    """(ω, δ, ε) from parsed arguments, validated (one-line ValueError on bad input)."""
    return tuple(check_parameter(name, getattr(args, name)) for name in ("omega", "delta", "eps"))


OUTPUT_KINDS = {"json": "json", "csv": "csv", "plot": "figure"}


def check_output_args(args) -> None:
    """Check every output option of ``args`` (``--json``, ``--csv``, ``--plot``) before computing
    (:func:`wingrock_jax.outputs.check_output`): one-line ``ValueError`` (exit code 2)."""
    given = {f"--{name}": getattr(args, name) for name in OUTPUT_KINDS if getattr(args, name, None) is not None}
    for option, path in given.items():
        check_output(option, path, OUTPUT_KINDS[option[2:]], allow_stdout=option == "--json")
    check_distinct(**given)


def add_json_arg(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", metavar="FILE", help="write the result as JSON to FILE ('-' for standard output)")


def write_json(record: dict, target: str | None) -> None:
    """Write ``record`` as strict JSON (a non-finite value becomes null, listed under
    ``"non_finite"``) to ``target`` atomically ('-' is standard output); nothing if None."""
    if target is None:
        return
    text = json_text(record)
    if target == STDOUT:
        sys.stdout.write(text)
    else:
        write_text(target, text)
