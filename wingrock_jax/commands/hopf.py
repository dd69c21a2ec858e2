"""``wingrock hopf``: the Hopf point of the trivial state, frequency and criticality."""

import sys

from .common import (
    add_json_arg,
    add_model_args,
    add_progress_arg,
    check_output_args,
    command_help,
    oscillator_values,
    write_json,
)


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "hopf",
        help="Hopf point: α, frequency, first Lyapunov coefficient",
        **command_help(
            "Locate the Hopf point of the trivial state (wings level, no sideslip), where wing rock "
            "starts: its angle of attack [deg], frequency [rad/s] and period [s], and the first Lyapunov "
            "coefficient l1, whose sign says whether the onset is gradual (supercritical, l1 < 0) or a jump "
            "(subcritical, l1 > 0). Prints a table, or writes the record as JSON with --json.",
            "wingrock hopf --model augmented --omega 4.5 --json -",
        ),
    )
    add_model_args(parser)
    add_json_arg(parser)
    add_progress_arg(parser)
    parser.set_defaults(handler=run, compile_bound=True)  # see _jax_setup.favour_compile_time


def run(args) -> int:
    from rich.table import Table

    from ..console import FIRST_RUN, console, progress
    from ..wingrock.branch_program import wing_rock_hopf_record
    from ..wingrock.models import get_model

    get_model(args.model)
    omega, delta, eps = oscillator_values(args)
    check_output_args(args)
    with progress(f"wingrock hopf: locating the Hopf point of the {args.model} model{FIRST_RUN}", args.progress):
        record = {"model": args.model, **wing_rock_hopf_record(args.model, omega, delta, eps)}
    write_json(record, args.json)
    if record["status"] != "converged":
        print(f"wingrock hopf: {record['status']}", file=sys.stderr)
        return 1
    if args.json != "-":
        table = Table(title=f"Hopf point, {args.model} model (ω={omega:g}, δ={delta:g}, ε={eps:g})")
        for key in ("alpha_deg", "frequency_rad_s", "period_s", "lyapunov_coefficient", "criticality"):
            value = record[key]
            table.add_row(key, f"{value:.10g}" if isinstance(value, float) else value)
        console().print(table)
    return 0
