"""``wingrock hopf``: the Hopf point of the trivial state, frequency and criticality."""

import sys

from .common import add_json_arg, add_model_args, check_output_args, oscillator_values, write_json


def register(subparsers) -> None:
    parser = subparsers.add_parser("hopf", help="Hopf point: α, frequency, first Lyapunov coefficient")
    add_model_args(parser)
    add_json_arg(parser)
    parser.set_defaults(handler=run)


def run(args) -> int:
    from rich.console import Console
    from rich.table import Table

    from ..models import get_model
    from ..wing_rock import hopf_record, wing_rock_hopf

    get_model(args.model)
    omega, delta, eps = oscillator_values(args)
    check_output_args(args)
    record = {"model": args.model, **hopf_record(wing_rock_hopf(args.model, omega, delta, eps))}
    write_json(record, args.json)
    if record["status"] != "converged":
        print(f"wingrock hopf: {record['status']}", file=sys.stderr)
        return 1
    if args.json != "-":
        table = Table(title=f"Hopf point, {args.model} model (ω={omega:g}, δ={delta:g}, ε={eps:g})")
        for key in ("alpha_deg", "frequency_rad_s", "period_s", "lyapunov_coefficient", "criticality"):
            value = record[key]
            table.add_row(key, f"{value:.10g}" if isinstance(value, float) else value)
        Console().print(table)
    return 0
