"""Argument helpers shared by the sub-commands: model and oscillator options, continuation steps,
negative values, output files."""

import argparse
import math
import re
import sys
import textwrap

from ..outputs import STDOUT, check_distinct, check_output, json_text, write_text
from ..results import Status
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


# A value that starts with "-" but is a number, range or list ("-1:0.5", "-1,0", "-1e-3", "-inf"):
# argparse reads any other such word as an unknown option ("expected one argument").
NEGATIVE_VALUE = re.compile(r"^-(\d|\.\d|inf|nan)", re.IGNORECASE)


def accept_negative_values(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Let every option of ``parser`` take a value written with a leading minus sign
    (``--range -1:0.5``, ``--x0 -1,0``, ``--alpha-min -1e-3``), as it takes ``--omega -1``.

    argparse classifies a word as an option unless it matches its negative-number pattern, which
    covers only plain decimals; no option of this CLI starts with a digit after one dash, so the
    broader pattern cannot hide an option."""
    parser._negative_number_matcher = NEGATIVE_VALUE
    return parser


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
    return tuple(check_parameter(name, getattr(args, name), f"--{name}") for name in ("omega", "delta", "eps"))


# The continuation-step flags, each a field of ContinuationOptions (ds, ds_min, ds_max in the
# norm of the continued unknowns, newton_tol on the max-norm of a Newton update).
MAX_POINTS_RANGE = (2, 100_000)  # a buffer of this many points per branch is allocated up front
# float64 resolves 1e-14 on unknowns of size 1; a looser tolerance than 1e-6 locates no special point worth the name
NEWTON_TOL_RANGE = (1e-14, 1e-6)


def add_step_args(parser: argparse.ArgumentParser, what: str, defaults: str) -> None:
    """``--max-points``, ``--ds``, ``--ds-min``, ``--ds-max`` and ``--newton-tol`` for the
    continuation of ``what``; ``defaults`` says what they are when not given."""
    low, high = MAX_POINTS_RANGE
    parser.add_argument("--max-points", metavar="N", help=f"most points of {what}, an integer in [{low}, {high}]")
    parser.add_argument("--ds", metavar="DS", help=f"first step of {what}, in [--ds-min, --ds-max]")
    parser.add_argument("--ds-min", metavar="DS", help="smallest step (> 0): a step halved below it ends the branch")
    parser.add_argument("--ds-max", metavar="DS", help=f"largest step (> 0, at least --ds-min); {defaults}")
    low, high = NEWTON_TOL_RANGE
    parser.add_argument(
        "--newton-tol",
        metavar="TOL",
        help=f"Newton tolerance on the max-norm of an update and of the residual, in [{low:g}, {high:g}] "
        "(default 1e-10)",
    )


def _float_or_nan(value) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def step_settings(args, defaults: dict) -> dict:
    """The :class:`~wingrock_jax.ContinuationOptions` settings ``max_points``,
    ``ds``, ``ds_min``, ``ds_max``, ``newton_tol`` from the step flags of ``args`` over
    ``defaults`` (a dict holding ``ds``, ``ds_min`` and ``ds_max`` at least), checked with
    one-line ``ValueError`` naming the flag and its range.

    A step limit that is not given follows those that are: ``--ds 0.2`` alone raises the default
    ``ds_max`` to 0.2, ``--ds-max 1e-3`` alone lowers the default ``ds`` to it; limits given
    together must be ordered."""
    given = {}
    if getattr(args, "max_points", None) is not None:
        low, high = MAX_POINTS_RANGE
        text = str(args.max_points).strip()
        if not (text.isdigit() and low <= int(text) <= high):
            raise ValueError(f"--max-points must be an integer in [{low}, {high}], got {args.max_points!r}")
        given["max_points"] = int(text)
    for key in ("ds", "ds_min", "ds_max"):
        value = getattr(args, key, None)
        if value is not None:
            given[key] = _float_or_nan(value)
            if not (math.isfinite(given[key]) and given[key] > 0):
                raise ValueError(f"--{key.replace('_', '-')} must be a finite number > 0, got {value!r}")
    if getattr(args, "newton_tol", None) is not None:
        low, high = NEWTON_TOL_RANGE
        given["newton_tol"] = _float_or_nan(args.newton_tol)
        if not low <= given["newton_tol"] <= high:
            raise ValueError(f"--newton-tol must be a number in [{low:g}, {high:g}], got {args.newton_tol!r}")
    settings = {**defaults, **given}
    if "ds_min" in given and "ds_max" in given and settings["ds_min"] > settings["ds_max"]:
        raise ValueError(f"--ds-min must be <= --ds-max, got {settings['ds_min']:g} > {settings['ds_max']:g}")
    # the limits not given make room for the values given
    pinned = [settings[k] for k in ("ds", "ds_min", "ds_max") if k in given]
    if "ds_min" not in given:
        settings["ds_min"] = min([settings["ds_min"], *pinned])
    if "ds_max" not in given:
        settings["ds_max"] = max([settings["ds_max"], *pinned])
    if "ds" not in given:
        settings["ds"] = min(max(settings["ds"], settings["ds_min"]), settings["ds_max"])
    elif not settings["ds_min"] <= settings["ds"] <= settings["ds_max"]:
        raise ValueError(
            f"--ds must lie in [--ds-min, --ds-max] = [{settings['ds_min']:g}, {settings['ds_max']:g}], "
            f"got {settings['ds']:g}"
        )
    return settings


WING_ROCK_STEPS = "defaults: 400 points, ds = 0.01, ds_min = 1e-7, ds_max = 0.1 (α in deg, in the norm of z)"


def wing_rock_options(args, lo: float, hi: float, saved: dict | None = None):
    """A wing-rock branch's continuation settings over the α window [lo, hi] deg:
    :func:`~wingrock_jax.wingrock.problem.default_options`, then ``saved`` (a restart's saved
    steps), then the step flags (:func:`step_settings`). Their floats are inputs of the stored
    branch program, so new ones reuse it; a new ``--max-points`` builds another."""
    from ..wingrock.problem import default_options

    defaults = default_options(lo, hi)
    base = {k: float(getattr(defaults, k)) for k in ("ds", "ds_min", "ds_max")}
    settings = step_settings(args, {**base, **(saved or {})})
    return default_options(lo, hi, **settings)


def max_points_note(termination: str, count: int) -> str:
    """``termination``, and when it is the point limit, how many points were used and the flag
    that raises it ("maximum number of points reached (400 points used; raise --max-points)")."""
    if termination.startswith(Status.MAX_POINTS.message):
        return Status.MAX_POINTS.ended(count, "--max-points")
    return termination


OUTPUT_KINDS = {"json": "json", "csv": "csv", "plot": "figure"}


def check_output_args(args) -> None:
    """Check every output option of ``args`` (``--json``, ``--csv``, ``--plot``) before computing
    (:func:`wingrock_jax.outputs.check_output`): one-line ``ValueError`` (exit code 2)."""
    given = {f"--{name}": getattr(args, name) for name in OUTPUT_KINDS if getattr(args, name, None) is not None}
    for option, path in given.items():
        check_output(option, path, OUTPUT_KINDS[option[2:]], allow_stdout=option == "--json")
    check_distinct(**given)


def add_progress_arg(parser: argparse.ArgumentParser) -> None:
    """``--progress`` / ``--no-progress``: the progress line on stderr
    (:func:`wingrock_jax.console.progress`), by default shown only where stderr is a terminal."""
    parser.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="show a progress line on stderr (with the time elapsed, tracing and compiling included) also where "
        "stderr is not a terminal, as plain lines; --no-progress hides it (default: shown on a terminal only)",
    )


def add_json_arg(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", metavar="FILE", help="write the result as JSON to FILE ('-' for standard output)")


STEP_KEYS = ("max_points", "ds", "ds_min", "ds_max", "newton_tol")  # the step settings a JSON's inputs keep


def saved_steps(options) -> dict:
    """The :data:`STEP_KEYS` values of ``options`` (a :class:`~wingrock_jax.ContinuationOptions`),
    as a document's ``inputs`` keep them for a restart."""
    return {k: int(getattr(options, k)) if k == "max_points" else float(getattr(options, k)) for k in STEP_KEYS}


def parse_from(text: str) -> tuple[str, int]:
    """``(path, label)`` of a ``--from FILE.json:LABEL`` value (one-line ``ValueError``)."""
    path, sep, label = str(text).rpartition(":")
    if not sep or not path or not label.strip().isdigit():
        raise ValueError(f"--from must be FILE.json:LABEL, LABEL a special point's 'label' (an integer), got {text!r}")
    return path, int(label)


def read_saved(path: str, command: str) -> dict:
    """The document of ``wingrock COMMAND --json`` saved at ``path``, for ``--from`` (one-line
    ``ValueError`` where it cannot be read, is not JSON, or holds no ``inputs``)."""
    import json
    from pathlib import Path

    try:
        doc = json.loads(Path(path).read_text())
    except OSError as err:
        raise ValueError(f"--from: cannot read {path!r}: {err.strerror or err}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ValueError(f"--from: {path!r} is not a JSON file: {err}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("inputs"), dict):
        raise ValueError(f"--from: {path!r} holds no 'inputs': give a document written by wingrock {command} --json")
    return doc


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
