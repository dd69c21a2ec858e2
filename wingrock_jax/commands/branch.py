"""``wingrock branch``: the periodic branch from the Hopf point, with its special points."""

import math

from ..wingrock.ranges import check_alpha_window
from .branch_restart import SAVED, fill_defaults, restart_inputs, restarted_from, saved_inputs, x0_columns
from .common import (
    WING_ROCK_STEPS,
    add_json_arg,
    add_model_args,
    add_progress_arg,
    add_step_args,
    check_output_args,
    command_help,
    max_points_note,
    oscillator_values,
    wing_rock_options,
    write_json,
)

KINDS = {"fold": "folds", "torus": "torus", "period_doubling": "period_doubling"}


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "branch",
        help="periodic branch from the Hopf point, folds located",
        **command_help(
            "Continue the branch of limit cycles born at the Hopf point across the α window, with "
            "the Floquet stability of every cycle and its folds, period doublings and torus points located. "
            "Prints the Hopf point and a table of the special points; --json writes the whole branch (each "
            "fold and the Hopf point with its exact sensitivity to ω, δ, ε), --csv one row per cycle "
            "(degrees, deg/s, seconds) and --plot the peak roll against α.",
            "wingrock branch --omega 4.8 --json b.json --csv b.csv --plot b.png",
        ),
    )
    add_model_args(parser)
    parser.add_argument("--alpha-min", help="lower α bound [deg] (default 12; with --from, the saved run's)")
    parser.add_argument(
        "--alpha-max", help="upper α bound [deg], below 20 (default 16.5; with --from, the saved run's)"
    )
    parser.add_argument("--phase", help="phase-condition state, zero at t=0 (default p; tau2 for Fig. 5)")
    add_json_arg(parser)
    parser.add_argument(
        "--csv",
        metavar="FILE",
        help="write every branch point as CSV (degrees, deg/s, seconds; the unit in each column name)",
    )
    parser.add_argument("--plot", metavar="FILE", help="draw peak roll against α (stable solid, unstable dashed)")
    parser.add_argument(
        "--no-sensitivity", action="store_true", help="skip the exact fold/Hopf sensitivities in --json"
    )
    add_step_args(parser, "the branch", WING_ROCK_STEPS)
    parser.add_argument(
        "--from",
        dest="from_",
        metavar="FILE.json:LABEL",
        help="restart from the special point LABEL of a saved --json (its 'label'), as AUTO-07p's IRS: the "
        "branch goes on from there the way it went, with the saved model, ω, δ, ε and --phase; the window "
        "and the step flags default to the saved run's",
    )
    add_progress_arg(parser)
    # None: not given (a restart refuses them, a run from the Hopf point takes their defaults)
    parser.set_defaults(handler=run, compile_bound=True, **dict.fromkeys(SAVED))  # see _jax_setup.favour_compile_time


def branch_record(branch, sensitivity: bool = True) -> dict:
    """The branch JSON record, with the small attractor's ``"first_loss"`` of stability
    (:func:`wingrock_jax.wingrock.stability_loss.branch_first_loss`); with ``sensitivity``, each fold and the Hopf record carry
    ``"sensitivity": {"omega", "delta", "eps"}`` in degrees of α per unit parameter (exact, by
    the implicit function theorem: :mod:`wingrock_jax.sensitivity`).

    The records of ``wingrock continue``'s cycle branches, in degrees and seconds
    (:mod:`wingrock_jax.records`): ``parameter`` (``"alpha_deg"``), ``special_points`` (each
    with its ``kind``), ``points`` (each with ``param``, ``period``, ``max_abs_multiplier``),
    ``max_trivial_multiplier_error``, ``termination`` and ``termination_status``; the wing-rock
    views ``folds``, ``torus``, ``period_doubling`` beside them."""
    from ..records import ending, finite, max_abs_multipliers
    from ..wingrock.records import (
        branch_sensitivities,
        loss_record,
        point_record,
        special_point_record,
        special_record,
    )

    model = branch.metadata["model"]
    record = {
        "model": model,
        "parameter": "alpha_deg",
        "params": branch.metadata["params"],
        "hopf": dict(branch.metadata["hopf"]),
    }
    for kind, key in KINDS.items():
        record[key] = [special_record(sp, model) for sp in branch.points_of(kind)]
    if sensitivity and model == "augmented":
        sens = branch_sensitivities(branch)
        record["hopf"]["sensitivity"] = sens["hopf"]
        for fold, fold_sens in zip(record["folds"], sens["folds"]):
            fold["sensitivity"] = fold_sens
    from ..wingrock.stability_loss import branch_first_loss

    record["first_loss"] = loss_record(branch_first_loss(branch))
    columns = x0_columns(model)
    record["special_points"] = [
        {
            **special_point_record(sp, model),
            "label": k + 1,
            "x0": dict(zip(columns, (math.degrees(float(v)) for v in sp.z[: len(columns)]))),
            "tangent": [float(v) for v in sp.extra["tangent"]],
        }
        for k, sp in enumerate(branch.special_points)
    ]
    amplitude, period = branch.metadata["first_cycle"]
    record["first_cycle"] = {"amplitude_deg": math.degrees(amplitude), "period_s": period}
    nontrivial = max_abs_multipliers(branch)
    record["points"] = [point_record(branch, i, nontrivial) for i in range(len(branch))]
    record["max_trivial_multiplier_error"] = finite(branch.trivial_multiplier_error.max()) if len(branch) else None
    record.update(ending(max_points_note(branch.termination, len(branch))))
    return record


def run(args) -> int:
    from rich.table import Table

    from ..console import FIRST_RUN, console, progress
    from ..wingrock.branch_program import wing_rock_branch
    from ..wingrock.models import get_model

    restart = None if args.from_ is None else restart_inputs(args)
    fill_defaults(args, None if restart is None else restart["inputs"])
    start = None if restart is None else (restart["point"], restart["first_cycle"])
    get_model(args.model)
    omega, delta, eps = oscillator_values(args)
    lo, hi = check_alpha_window(args.alpha_min, args.alpha_max)
    options = wing_rock_options(args, lo, hi, saved=None if restart is None else restart["inputs"]["steps"])
    check_output_args(args)
    what = "continuing the cycles" if restart is None else f"continuing the cycles from label {restart['label']}"
    with progress(f"wingrock branch: {what} over α in [{lo:g}, {hi:g}] deg{FIRST_RUN}", args.progress):
        branch = wing_rock_branch(args.model, omega, delta, eps, lo, hi, phase=args.phase, options=options, start=start)
        record = branch_record(branch, sensitivity=bool(args.json) and not args.no_sensitivity)
    record["inputs"] = saved_inputs(args.model, (omega, delta, eps), args.phase, (lo, hi), options)
    if restart is not None:
        record["restarted_from"] = restarted_from(restart)
    write_json(record, args.json)
    if args.csv:
        from ..wingrock.records import write_branch_csv

        write_branch_csv(branch, args.csv, args.model)
    if args.plot:
        from ..outputs import save_figure
        from ..wingrock.figures import bifurcation_figure, peak_deg

        title = f"{args.model} model, ω = {omega:g}, δ = {delta:g}, ε = {eps:g}"
        save_figure(bifurcation_figure([branch], peak_deg(1, "φ"), title=title, jumps=True, xlim=(lo, hi)), args.plot)
    if args.json != "-":
        from rich import box
        from rich.markup import escape

        out = console()
        hopf = record["hopf"]
        out.print(
            f"Hopf point: α = {hopf['alpha_deg']:.9f} deg, ω_H = {hopf['frequency_rad_s']:.9f} rad/s, "
            f"l1 = {hopf['lyapunov_coefficient']:.6g} ({hopf['criticality']})"
        )
        table = Table(
            title=f"Special points ({len(branch)} branch points; {record['termination']}){_from(record)}",
            box=box.SIMPLE_HEAD,
            padding=(0, 1),
            pad_edge=False,
        )
        for col in ("label", "type", "α [deg]", "period [s]", "peak roll [deg]", "peak β [deg]", "status"):
            table.add_column(escape(col), no_wrap=True)
        for k, sp in enumerate(branch.special_points):
            table.add_row(
                str(k + 1),
                sp.kind,
                f"{sp.lam:.9f}",
                f"{sp.period:.9f}",
                f"{math.degrees(sp.peaks[1]):.6f}",
                f"{math.degrees(sp.peaks[0]):.6f}",
                sp.status,
            )
        out.print(table)
    return 0


def _from(record: dict) -> str:
    """ ", restarted from label N (fold at α = ... deg)" for a restart's table title, else ""."""
    restart = record.get("restarted_from")
    if restart is None:
        return ""
    return f", restarted from label {restart['label']} ({restart['kind']} at α = {restart['alpha_deg']:.9f} deg)"
