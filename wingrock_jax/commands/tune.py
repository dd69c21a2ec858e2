"""``wingrock tune``: the detuning of ω nearest to the start that suppresses the wing-rock jump."""

from ..wingrock.defaults import NOMINAL_DELTA, NOMINAL_EPS
from ..wingrock.ranges import check_parameter
from .common import add_json_arg, add_progress_arg, check_output_args, command_help, range_help, write_json


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "tune",
        help="gradient-based detuning of ω that suppresses the jump (Bautin point, verified)",
        **command_help(
            "Find the oscillator frequency ω nearest to --omega-start beyond which the jump to "
            "large-amplitude wing rock disappears: the Bautin point on the Hopf line (l1 = 0), by Newton with "
            "the exact dl1/dω, then verified by recomputing the branch 0.02 rad/s on either side (a fold "
            "before, none and a supercritical Hopf point beyond).",
            "wingrock tune --omega-start 4.8 --json -",
        ),
    )
    parser.add_argument("--omega-start", required=True, help=f"starting {range_help('omega')}")
    parser.add_argument("--delta", default=NOMINAL_DELTA, help=f"{range_help('delta')} (default {NOMINAL_DELTA})")
    parser.add_argument("--eps", default=NOMINAL_EPS, help=f"{range_help('eps')} (default {NOMINAL_EPS})")
    parser.add_argument("--omega-min", default=None, help="lowest ω searched (default start − 1.5, at least 0.5)")
    parser.add_argument("--omega-max", default=None, help="highest ω searched (default start + 1.5, at most 20)")
    add_json_arg(parser)
    add_progress_arg(parser)
    parser.set_defaults(handler=run, compile_bound=True)  # see _jax_setup.favour_compile_time


def run(args) -> int:
    omega_start = check_parameter("omega", args.omega_start, "omega-start")
    delta = check_parameter("delta", args.delta)
    eps = check_parameter("eps", args.eps)
    lo = None if args.omega_min is None else check_parameter("omega", args.omega_min, "omega-min")
    hi = None if args.omega_max is None else check_parameter("omega", args.omega_max, "omega-max")
    check_output_args(args)
    from rich.table import Table

    from ..console import FIRST_RUN, console, progress
    from ..wingrock.tuning import tune

    with progress(f"wingrock tune: Bautin points and verification branches{FIRST_RUN}", args.progress):
        result = tune(omega_start, delta, eps, omega_min=lo, omega_max=hi)
    record = {
        "omega_critical": result["omega_critical"],
        "direction": result["direction"],
        "bautin_points": [{"omega": p["omega"], "alpha_deg": p["alpha_deg"]} for p in result["bautin_points"]],
        "verified": result["verified"],
        "iterations": result["iterations"],
        "omega_start": omega_start,
        "delta": delta,
        "eps": eps,
        "alpha_deg": result["alpha_deg"],
        "verification": result["verification"],
    }
    write_json(record, args.json)
    if args.json != "-":
        out = console()
        table = Table(title=f"Bautin points on the Hopf line (δ = {delta:g}, ε = {eps:g})")
        for col in ("ω (rad/s)", "α (deg)", "dl1/dω", "suppresses jump"):
            table.add_column(col)
        for p in result["bautin_points"]:
            mark = "yes" if p["omega"] == result["omega_critical"] else ""
            table.add_row(f"{p['omega']:.9f}", f"{p['alpha_deg']:.9f}", f"{p['dl1_domega']:.6g}", mark)
        out.print(table)
        ver = result["verification"]
        out.print(
            f"From ω = {omega_start:g}: detune {result['direction']} to ω_critical = "
            f"{result['omega_critical']:.9f} rad/s ({result['iterations']} Newton steps on l1 = 0)."
        )
        for side in ("before", "beyond"):
            v = ver[side]
            folds = ", ".join(f"{a:.6f}" for a in v["folds_alpha_deg"]) or "none"
            out.print(f"  {side:6s} ω = {v['omega']:.6f}: folds at α (deg) {folds}; Hopf {v['criticality']}")
        out.print(f"verified: {result['verified']}")
    return 0
