"""``wingrock sweep``: batch detuning sweep over the grid product of ω, δ, ε lists.

Each option takes a comma-separated list (``4.2,4.5,4.8``) or a range ``START:STOP:N`` (N values
from START to STOP inclusive, like ``numpy.linspace``). One record per parameter set.
"""

import csv
import math

import numpy as np
from rich.console import Console
from rich.table import Table

from ..models import NOMINAL_DELTA, NOMINAL_EPS, get_model
from ..validation import as_number, check_alpha_window, round_significant
from .common import add_json_arg, command_help, write_json

MAX_RANGE_POINTS = 100_000
CSV_FIELDS = (
    "omega", "delta", "eps", "hopf_alpha_deg", "criticality", "n_folds", "fold1_alpha_deg", "fold2_alpha_deg",
    "hysteresis_width_deg", "jump", "jump_alpha_deg", "jump_size_deg", "termination",
)


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "sweep",
        help="batch detuning sweep: folds, hysteresis and jumps over a grid of ω, δ, ε",
        **command_help(
            "Compute whole branches of the augmented model for every (ω, δ, ε) of a grid in one "
            "compiled batch: Hopf point and criticality, folds, hysteresis width and jump per parameter set. "
            "Each of --omega, --delta, --eps takes a list a,b,c or a range START:STOP:N (N values, both ends "
            "included). Prints a table; --json, --csv and --plot (the design chart) write every record.",
            "wingrock sweep --omega 4.2:5.2:16 --delta 0.1,0.2 --json s.json --plot design.png",
        ),
    )
    parser.add_argument("--omega", required=True, help="oscillator frequencies ω > 0 [rad/s]: LIST or START:STOP:N")
    parser.add_argument("--delta", default=str(NOMINAL_DELTA), help=f"dampings δ >= 0: LIST or START:STOP:N (default {NOMINAL_DELTA})")
    parser.add_argument("--eps", default=str(NOMINAL_EPS), help=f"couplings ε >= 0: LIST or START:STOP:N (default {NOMINAL_EPS})")
    parser.add_argument("--model", default="augmented", help="augmented (default) or lateral (ignores the oscillator)")
    parser.add_argument("--alpha-min", default=12.0, help="lower α bound of every branch [deg] (default 12)")
    parser.add_argument("--alpha-max", default=16.5, help="upper α bound [deg], below 20 (default 16.5)")
    add_json_arg(parser)
    parser.add_argument("--csv", metavar="FILE", help="write one row per parameter set as CSV")
    parser.add_argument("--plot", metavar="FILE", help="draw the design chart (hysteresis width, jump size, fold α)")
    parser.set_defaults(handler=run)


def parse_values(name: str, text: str, *, positive: bool) -> np.ndarray:
    """Values of option ``--name`` from ``LIST`` (a,b,c) or ``START:STOP:N``; one-line ValueError.

    A list's values are the numbers as written; a range's are rounded to 12 significant digits
    (no float noise such as 0.30000000000000004 in the records)."""
    bound = "> 0" if positive else ">= 0"
    text = str(text).strip()
    if not text:
        raise ValueError(f"--{name} must be a list a,b,c or a range START:STOP:N, got an empty value")
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise ValueError(f"--{name} range must be START:STOP:N, got {text!r}")
        start, stop = (as_number(f"--{name} START/STOP", p) for p in parts[:2])
        try:
            count = int(parts[2])
        except ValueError:
            raise ValueError(f"--{name} range count N must be an integer >= 1, got {parts[2]!r}") from None
        if not 1 <= count <= MAX_RANGE_POINTS:
            raise ValueError(f"--{name} range count N must be in [1, {MAX_RANGE_POINTS}], got {count}")
        if count > 1 and start == stop:
            raise ValueError(f"--{name} range START:STOP:N with N > 1 needs START != STOP, got {text!r}")
        values = np.array([round_significant(v) for v in np.linspace(start, stop, count)])
    else:
        values = np.array([as_number(f"--{name}", p) for p in text.split(",")])
    low = values.min()
    if (positive and low <= 0) or (not positive and low < 0):
        raise ValueError(f"--{name} values must be {bound} (valid range: {name} {bound}), got {low:g}")
    return values


def sweep_record(records, model: str) -> dict:
    """design.md's sweep JSON document."""
    return {"model": model, "records": records}


def write_csv(records, path) -> None:
    """One row per parameter set (degrees; empty cells where a value does not exist)."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_FIELDS)
        for rec in records:
            folds = rec["folds"]
            hopf = rec.get("hopf") or {}
            row = {
                **rec["params"],
                "hopf_alpha_deg": hopf.get("alpha_deg"),
                "criticality": hopf.get("criticality"),
                "n_folds": len(folds),
                "fold1_alpha_deg": folds[0]["alpha_deg"] if folds else None,
                "fold2_alpha_deg": folds[1]["alpha_deg"] if len(folds) > 1 else None,
                "hysteresis_width_deg": rec["hysteresis_width_deg"],
                "jump": rec["jump"],
                "jump_alpha_deg": rec.get("jump_alpha_deg"),
                "jump_size_deg": rec["jump_size_deg"],
                "termination": rec["termination"],
            }
            w.writerow(["" if row[k] is None else (repr(row[k]) if isinstance(row[k], float) else row[k]) for k in CSV_FIELDS])


def run(args) -> int:
    get_model(args.model)
    omega = parse_values("omega", args.omega, positive=True)
    delta = parse_values("delta", args.delta, positive=False)
    eps = parse_values("eps", args.eps, positive=False)
    lo, hi = check_alpha_window(args.alpha_min, args.alpha_max)
    from ..sweep import grid, sweep

    w, d, e = grid(omega, delta, eps)
    to_stdout = args.json == "-"
    result = sweep(w, d, e, model=args.model, alpha_min_deg=lo, alpha_max_deg=hi, progress=not to_stdout)
    records = result.records()
    write_json(sweep_record(records, args.model), args.json)
    if args.csv:
        write_csv(records, args.csv)
    if args.plot:
        from ..sweep_plots import plot_design_chart

        plot_design_chart(records, args.plot)
    if not to_stdout:
        _print_table(records)
    return 0


def _fmt(value, digits=4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value:.{digits}f}"


def _print_table(records) -> None:
    console = Console()
    table = Table(title=f"Detuning sweep: {len(records)} parameter sets")
    for col in ("ω", "δ", "ε", "Hopf", "folds α [deg]", "hysteresis [deg]", "jump", "jump size [deg]", "end"):
        table.add_column(col)
    for rec in records[:40]:
        p = rec["params"]
        hopf = rec.get("hopf") or {}
        folds = ", ".join(f"{f['alpha_deg']:.4f}" for f in rec["folds"]) or "-"
        jump = "-" if rec["jump"] is None else (f"yes ({rec.get('jump_at')})" if rec["jump"] else "no")
        table.add_row(
            f"{p['omega']:.4g}", f"{p['delta']:.4g}", f"{p['eps']:.4g}", hopf.get("criticality", "-")[:5],
            folds, _fmt(rec["hysteresis_width_deg"]), jump, _fmt(rec["jump_size_deg"], 2), rec["termination"],
        )
    console.print(table)
    if len(records) > 40:
        console.print(f"... {len(records) - 40} more rows (use --json or --csv for all)")
