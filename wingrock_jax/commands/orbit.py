"""``wingrock orbit``: the attracting cycle at one α (simulate until settled, then Newton)."""

import math

from ..validation import as_number, check_alpha_deg
from .common import add_json_arg, add_model_args, command_help, oscillator_values, write_json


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
    parser.add_argument(
        "--perturbation", default=0.5, help="initial sideslip perturbation β(0) [deg] (default 0.5)"
    )
    add_json_arg(parser)
    parser.set_defaults(handler=run)


def orbit_record(model: str, alpha_deg: float, omega: float, delta: float, eps: float,
                 perturbation_deg: float = 0.5) -> dict:
    """The orbit record, from rest with β(0) = ``perturbation_deg`` [deg]; period and
    peaks are None when the motion settles at rest."""
    import jax.numpy as jnp
    import numpy as np

    from ..models import get_model, wing_rock_params
    from ..orbit import attracting_orbit, orbit_properties
    from ..periodic import STABILITY_TOL
    from ..wing_rock import wing_rock_problem

    info = get_model(model)
    params = wing_rock_params(alpha_deg, omega, delta, eps)
    problem = wing_rock_problem(model)
    x_init = jnp.zeros(info.dim).at[info.beta_index].set(math.radians(perturbation_deg))
    z = attracting_orbit(problem, params, alpha_deg, x_init)
    record = {"model": model, "alpha_deg": alpha_deg, "perturbation_deg": perturbation_deg,
              "params": {"omega": omega, "delta": delta, "eps": eps}}
    if z is None:
        return record | {"attractor": "equilibrium", "period_s": None, "peak_roll_deg": 0.0,
                         "peak_beta_deg": 0.0, "stable": True, "floquet_abs": []}
    mu, peaks = orbit_properties(problem, z, params)
    return record | {
        "attractor": "cycle",
        "period_s": float(z[info.dim]),
        "peak_roll_deg": math.degrees(float(peaks[info.roll_index])),
        "peak_beta_deg": math.degrees(float(peaks[info.beta_index])),
        "stable": bool(np.all(np.abs(mu[1:]) < 1.0 + STABILITY_TOL)),
        "floquet_abs": [float(v) for v in np.abs(mu)],
        "trivial_multiplier_error": float(abs(mu[0] - 1.0)),
    }


def run(args) -> int:
    from rich.table import Table

    from ..console import console

    from ..models import get_model

    get_model(args.model)
    omega, delta, eps = oscillator_values(args)
    alpha = check_alpha_deg(args.alpha)
    perturbation = as_number("perturbation", args.perturbation)
    record = orbit_record(args.model, alpha, omega, delta, eps, perturbation)
    write_json(record, args.json)
    if args.json != "-":
        table = Table(title=f"Attracting motion at α = {alpha:g} deg, {args.model} model")
        for key in ("attractor", "period_s", "peak_roll_deg", "peak_beta_deg", "stable", "floquet_abs"):
            value = record[key]
            if isinstance(value, float):
                value = f"{value:.10g}"
            elif isinstance(value, list):
                value = ", ".join(f"{v:.6f}" for v in value)
            table.add_row(key, str(value))
        console().print(table)
    return 0
