"""``wingrock orbit``: the attracting cycle at one α (simulate until settled, then Newton)."""

import math

from ..results import Status
from ..wingrock.ranges import PERTURBATION_RANGE_DEG, check_alpha_deg, check_perturbation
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
        "orbit",
        help="the attracting cycle at one angle of attack",
        **command_help(
            "Simulate the aircraft from rest with a small sideslip perturbation at one angle of "
            "attack until the motion settles, then converge the cycle it settles on by Newton: its period [s], "
            "peak roll and sideslip [deg] and Floquet multipliers, or 'equilibrium' when the motion dies out.",
            "wingrock orbit --model lateral --alpha 14.3",
        ),
    )
    add_model_args(parser)
    parser.add_argument("--alpha", required=True, help="angle of attack [deg], below 20")
    low, high = PERTURBATION_RANGE_DEG
    parser.add_argument(
        "--perturbation",
        default=0.5,
        help=f"initial sideslip perturbation β(0) [deg], |value| in [{low:g}, {high:g}] (default 0.5)",
    )
    add_json_arg(parser)
    add_progress_arg(parser)
    parser.set_defaults(handler=run, compile_bound=True)  # see _jax_setup.favour_compile_time


def orbit_record(
    model: str, alpha_deg: float, omega: float, delta: float, eps: float, perturbation_deg: float = 0.5
) -> dict:
    """The orbit record, from rest with β(0) = ``perturbation_deg`` [deg]; period and peaks are
    None when the motion settles at rest.

    ``perturbation_deg`` must satisfy :data:`~wingrock_jax.validation.PERTURBATION_RANGE_DEG` in
    magnitude (``ValueError``): from rest exactly, or from a perturbation too small to grow in the
    settling time, the simulation would stay at an unstable rest state. Should the simulation still
    end at rest, the rest state's eigenvalues decide: stable, ``"attractor": "equilibrium"``;
    unstable, ``"attractor": null`` and a ``"status"`` saying why (never "stable rest" by default).
    """
    import jax.numpy as jnp
    import numpy as np

    from ..periodic import is_stable
    from ..wingrock.models import get_model, wing_rock_params
    from ..wingrock.orbit import stored_orbit
    from ..wingrock.problem import wing_rock_problem

    perturbation_deg = check_perturbation(perturbation_deg)
    info = get_model(model)
    params = wing_rock_params(alpha_deg, omega, delta, eps)
    problem = wing_rock_problem(model)
    x_init = jnp.zeros(info.dim).at[info.beta_index].set(math.radians(perturbation_deg))
    cycle = stored_orbit(problem, params, alpha_deg, x_init)
    record = {
        "model": model,
        "alpha_deg": alpha_deg,
        "perturbation_deg": perturbation_deg,
        "params": {"omega": omega, "delta": delta, "eps": eps},
    }
    if cycle is None:
        growth = rest_growth_rate(model, params)
        rest = {
            "period_s": None,
            "peak_roll_deg": 0.0,
            "peak_beta_deg": 0.0,
            "floquet_abs": [],
            "rest_growth_rate_1_s": growth,
        }
        if growth < 0:
            return record | rest | {"attractor": "equilibrium", "stable": True, "status": Status.AT_REST.message}
        why = f"{Status.NO_ATTRACTOR.message} (growth rate {growth:.3g} 1/s)"
        return record | rest | {"attractor": None, "stable": False, "status": why}
    z, mu, peaks = cycle
    return record | {
        "attractor": "cycle",
        "period_s": float(z[info.dim]),
        "peak_roll_deg": math.degrees(float(peaks[info.roll_index])),
        "peak_beta_deg": math.degrees(float(peaks[info.beta_index])),
        "stable": bool(is_stable(mu)),
        "floquet_abs": [float(v) for v in np.abs(mu)],
        "trivial_multiplier_error": float(abs(mu[0] - 1.0)),
        "status": Status.CONVERGED.message,
    }


def rest_growth_rate(model: str, params) -> float:
    """Largest real part of the rest state's eigenvalues [1/s] (negative: the rest state attracts)."""
    import jax.numpy as jnp
    import numpy as np

    from ..equilibria import jacobian
    from ..wingrock.models import get_model

    info = get_model(model)
    return float(np.max(np.linalg.eigvals(np.asarray(jacobian(info.vector_field, jnp.zeros(info.dim), params))).real))


def run(args) -> int:
    from rich.table import Table

    from ..console import FIRST_RUN, console, progress
    from ..wingrock.models import get_model

    get_model(args.model)
    omega, delta, eps = oscillator_values(args)
    alpha = check_alpha_deg(args.alpha)
    perturbation = check_perturbation(args.perturbation)
    check_output_args(args)
    with progress(
        f"wingrock orbit: simulating and converging the cycle at α = {alpha:g} deg{FIRST_RUN}", args.progress
    ):
        record = orbit_record(args.model, alpha, omega, delta, eps, perturbation)
    write_json(record, args.json)
    if args.json != "-":
        table = Table(title=f"Attracting motion at α = {alpha:g} deg, {args.model} model")
        for key in ("attractor", "period_s", "peak_roll_deg", "peak_beta_deg", "stable", "floquet_abs"):
            value = record[key]
            if value is None:
                value = "-"
            elif isinstance(value, float):
                value = f"{value:.10g}"
            elif isinstance(value, list):
                value = ", ".join(f"{v:.6f}" for v in value)
            table.add_row(key, str(value))
        console().print(table)
    return 0
