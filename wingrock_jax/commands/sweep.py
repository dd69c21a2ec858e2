"""``wingrock sweep``: batch detuning sweep over the grid product of ω, δ, ε lists.

Each option takes a comma-separated list (``4.2,4.5,4.8``) or a range ``START:STOP:N`` (N values
from START to STOP inclusive, like ``numpy.linspace``). One record per parameter set.
"""

import argparse
import csv
import math

from ..validation import parse_list_or_range
from ..wingrock.defaults import NOMINAL_DELTA, NOMINAL_EPS
from ..wingrock.ranges import PARAMETER_RANGES, check_alpha_window, check_model_name
from .common import (
    WING_ROCK_STEPS,
    add_json_arg,
    add_progress_arg,
    add_step_args,
    check_output_args,
    command_help,
    range_help,
    wing_rock_options,
    write_json,
)

MAX_RANGE_POINTS = 100_000
# Parameter sets per sweep (the product of the axes); the command keeps only their records
# (a few kB each), chunk after chunk.
MAX_GRID_POINTS = 10_000
CSV_FIELDS = (
    "omega",
    "delta",
    "eps",
    "hopf_alpha_deg",
    "criticality",
    "n_folds",
    "fold1_alpha_deg",
    "fold2_alpha_deg",
    "hysteresis_width_deg",
    "jump",
    "jump_alpha_deg",
    "jump_size_deg",
    "termination",
    "first_loss",
    "first_loss_alpha_deg",
    "jump_from",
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
    parser.add_argument("--omega", required=True, help=f"{range_help('omega')}: LIST or START:STOP:N")
    parser.add_argument(
        "--delta",
        default=str(NOMINAL_DELTA),
        help=f"{range_help('delta')}: LIST or START:STOP:N (default {NOMINAL_DELTA})",
    )
    parser.add_argument(
        "--eps",
        default=str(NOMINAL_EPS),
        help=f"{range_help('eps')}: LIST or START:STOP:N (default {NOMINAL_EPS}); "
        f"at most {MAX_GRID_POINTS} parameter sets in all",
    )
    parser.add_argument("--model", default="augmented", help="augmented (default) or lateral (ignores the oscillator)")
    parser.add_argument("--alpha-min", default=12.0, help="lower α bound of every branch [deg] (default 12)")
    parser.add_argument("--alpha-max", default=16.5, help="upper α bound [deg], below 20 (default 16.5)")
    parser.add_argument(
        "--simulate-jumps",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="where the small cycle is lost at a torus or period-doubling point before its fold, find the jump "
        "by a quasi-static simulation (α raised in steps of 0.05, then 0.005 deg; all such parameter sets in "
        "one batch, about a second); the default. --no-simulate-jumps puts the jump at the fold, an upper bound",
    )
    parser.add_argument(
        "--devices",
        default=None,
        help="CPU devices to split the batch over (default: one per core; "
        "not when XLA_FLAGS or JAX_NUM_CPU_DEVICES choose)",
    )
    add_step_args(parser, "every branch", WING_ROCK_STEPS)
    add_json_arg(parser)
    parser.add_argument("--csv", metavar="FILE", help="write one row per parameter set as CSV")
    parser.add_argument("--plot", metavar="FILE", help="draw the design chart (hysteresis width, jump size, fold α)")
    add_progress_arg(parser)
    parser.set_defaults(handler=run, all_cores=True)


def parse_values(name: str, text: str):
    """Values of option ``--name`` (omega, delta or eps) from ``LIST`` (a,b,c) or
    ``START:STOP:N`` (:func:`~wingrock_jax.validation.parse_list_or_range`), each in the
    parameter's physical range; one-line ValueError."""
    import numpy as np

    values = np.array(parse_list_or_range(f"--{name}", text, MAX_RANGE_POINTS))
    bad = values[(values < PARAMETER_RANGES[name].low) | (values > PARAMETER_RANGES[name].high)]
    if bad.size:
        PARAMETER_RANGES[name].check(f"--{name}", bad[0])
    return values


def check_grid_size(*axes) -> int:
    """The number of parameter sets of the grid product of ``axes``; one-line ValueError above
    :data:`MAX_GRID_POINTS` (checked before the grid is built)."""
    size = math.prod(len(a) for a in axes)
    if size > MAX_GRID_POINTS:
        counts = " x ".join(str(len(a)) for a in axes)
        raise ValueError(
            f"the grid of --omega, --delta, --eps has {counts} = {size} parameter sets; at most {MAX_GRID_POINTS}"
        )
    return size


def sweep_record(records, model: str) -> dict:
    """The sweep JSON document."""
    return {"model": model, "records": records}


def write_csv(records, path) -> None:
    """One row per parameter set (degrees; empty cells where a value does not exist), written
    atomically."""
    from ..outputs import atomic_file

    with atomic_file(path, "w", newline="") as fh:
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
                "first_loss": (rec.get("first_loss") or {}).get("type"),
                "first_loss_alpha_deg": (rec.get("first_loss") or {}).get("alpha_deg"),
                "jump_from": rec.get("jump_from"),
            }
            w.writerow(
                ["" if row[k] is None else (repr(row[k]) if isinstance(row[k], float) else row[k]) for k in CSV_FIELDS]
            )


def run(args) -> int:
    check_model_name(args.model)
    omega, delta, eps = (parse_values(name, getattr(args, name)) for name in ("omega", "delta", "eps"))
    check_grid_size(omega, delta, eps)
    lo, hi = check_alpha_window(args.alpha_min, args.alpha_max)
    options = wing_rock_options(args, lo, hi)
    check_output_args(args)
    from ..console import progress_shown
    from ..wingrock._sweep import grid, sweep_chunks

    w, d, e = grid(omega, delta, eps)
    to_stdout = args.json == "-"
    records = []  # only the records are kept: each chunk's branch buffers are dropped (flat memory)
    shown = progress_shown(args.progress)
    chunks = sweep_chunks(
        w, d, e, model=args.model, alpha_min_deg=lo, alpha_max_deg=hi, options=options, progress=shown
    )
    for chunk in chunks:
        records.extend(chunk.records(simulate_jumps=args.simulate_jumps))
    write_json(sweep_record(records, args.model), args.json)
    if args.csv:
        write_csv(records, args.csv)
    if args.plot:
        from ..outputs import save_figure
        from ..wingrock.sweep_plots import design_chart

        save_figure(design_chart(records), args.plot)
    if not to_stdout:
        _print_table(records)
    return 0


def _fmt(value, digits=4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value:.{digits}f}"


def _print_table(records) -> None:
    """At most 40 records as a compact table (one line per record within 80 columns); a column
    with one value for every record (ε, the termination, usually) is written in the title."""
    from rich import box
    from rich.markup import escape
    from rich.table import Table

    from ..console import console

    shown = records[:40]
    columns = {
        "ω": [f"{r['params']['omega']:.4g}" for r in shown],
        "δ": [f"{r['params']['delta']:.4g}" for r in shown],
        "ε": [f"{r['params']['eps']:.4g}" for r in shown],
        "Hopf": [(r.get("hopf") or {}).get("criticality", "-")[:5] for r in shown],
        "folds α [deg]": [" ".join(f"{f['alpha_deg']:.4f}" for f in r["folds"]) or "-" for r in shown],
        "width [deg]": [_fmt(r["hysteresis_width_deg"]) for r in shown],
        "jump at": [_jump(r) for r in shown],
        "jump [deg]": [_fmt(r["jump_size_deg"], 2) for r in shown],
        "end": [r["termination"] for r in shown],
    }
    constant = {name: values[0] for name, values in columns.items() if name in ("ε", "end") and len(set(values)) == 1}
    title = f"Detuning sweep: {len(records)} parameter sets" + (f", ε = {constant['ε']}" if "ε" in constant else "")
    caption = f"every branch ended: {constant['end']}" if "end" in constant else None
    table = Table(title=title, caption=caption, box=box.SIMPLE_HEAD, padding=(0, 1), pad_edge=False)
    kept = [name for name in columns if name not in constant]
    for name in kept:
        table.add_column(escape(name), no_wrap=True)
    for row in zip(*(columns[name] for name in kept)):
        table.add_row(*row)
    out = console()
    out.print(table)
    if len(records) > 40:
        out.print(f"... {len(records) - 40} more rows (use --json or --csv for all)")


def _jump(record) -> str:
    if record["jump"] is None:
        return "-"
    if not record["jump"]:
        return "no"
    return "sim" if record.get("jump_from") == "simulation" else record.get("jump_at", "?")
