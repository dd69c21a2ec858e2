"""``wingrock branch --from FILE.json:LABEL``: a saved wing-rock branch continued again from one
of its labelled special points, the way it went there, as AUTO-07p restarts from a labelled
solution (IRS).

The saved document's ``inputs`` name the model, ω, δ, ε, the phase condition, the α window and
the steps; its ``special_points[]`` hold each point's ``label``, its cycle's point at t = 0
(``x0``, in degrees and deg/s) and the branch's ``tangent`` there, and ``first_cycle`` the
branch's first cycle from the Hopf point. The window and the step flags may be given anew. The
same stored program runs as for a branch from the Hopf point
(:func:`~wingrock_jax.wingrock.wing_rock_branch`'s ``start``).
"""

import math

from ..branch import SpecialPoint
from ..wingrock.defaults import NOMINAL_DELTA, NOMINAL_EPS, NOMINAL_OMEGA
from .common import parse_from, read_saved, saved_steps

# the flags a restart takes from the saved run (it refuses them given), with their defaults
SAVED = {"model": "augmented", "omega": NOMINAL_OMEGA, "delta": NOMINAL_DELTA, "eps": NOMINAL_EPS, "phase": "p"}
WINDOW = {"alpha_min": ("alpha_min_deg", 12.0), "alpha_max": ("alpha_max_deg", 16.5)}  # flag: (saved key, default)


def x0_columns(model: str) -> list[str]:
    """The keys of a special point's ``x0`` record: the CSV's phase-point columns, each state
    with its unit (``beta0_deg``, ``roll0_deg``, ``p0_deg_s``, ...)."""
    from ..wingrock.models import get_model
    from ..wingrock.records import csv_columns

    info = get_model(model)
    return csv_columns(info.state_names, info.state_units)[2 : 2 + info.dim]


def saved_inputs(model: str, oscillator: tuple, phase: str, window: tuple, options) -> dict:
    """The ``inputs`` record of a ``wingrock branch`` document: what a restart reads."""
    omega, delta, eps = oscillator
    return {
        "model": model,
        "omega": float(omega),
        "delta": float(delta),
        "eps": float(eps),
        "phase": phase,
        "alpha_min_deg": float(window[0]),
        "alpha_max_deg": float(window[1]),
        "steps": saved_steps(options),
    }


def fill_defaults(args, saved: dict | None) -> None:
    """Every flag of :data:`SAVED` and :data:`WINDOW` not given: the saved run's (``saved``, its
    ``inputs``), else its default. In place."""
    for name, default in SAVED.items():
        if getattr(args, name) is None:
            setattr(args, name, default if saved is None else saved[name])
    for name, (key, default) in WINDOW.items():
        if getattr(args, name) is None:
            setattr(args, name, default if saved is None else saved[key])


def restart_inputs(args) -> dict:
    """The saved run's inputs and the labelled point, checked before anything is computed
    (one-line ``ValueError`` s naming the flag): ``{"file", "label", "inputs", "point",
    "first_cycle"}``, ``point`` the :class:`~wingrock_jax.SpecialPoint` to start from (its ``z``
    in the program's unknowns) and ``first_cycle`` (amplitude [rad, rad/s], period [s])."""
    given = [f"--{name}" for name in SAVED if getattr(args, name) is not None]
    if given:
        raise ValueError(f"--from restarts the saved run's model and parameters: drop {', '.join(given)}")
    path, label = parse_from(args.from_)
    doc = read_saved(path, "branch")
    points = doc.get("special_points", [])
    found = next((sp for sp in points if sp.get("label") == label), None)
    if found is None:
        labels = f"its labels are 1 to {len(points)}" if points else "it has no labelled special point"
        raise ValueError(f"--from: {path!r} has no special point labelled {label}: {labels}")
    inputs = doc["inputs"]
    if found.get("tangent") is None or doc.get("first_cycle") is None:
        raise ValueError(f"--from: the point labelled {label} holds no tangent to go on along: compute it again")
    columns = x0_columns(inputs["model"])
    if not isinstance(found.get("x0"), dict) or set(found["x0"]) != set(columns):
        raise ValueError(f"--from: the point labelled {label} holds no x0 of the model's states ({', '.join(columns)})")
    x0 = [math.radians(float(found["x0"][key])) for key in columns]
    z = [*x0, float(found["period_s"]), float(found["alpha_deg"])]
    point = SpecialPoint(
        found["kind"], 0, z[-1], z[-2], x0, x0, found["status"], z=z, extra={"tangent": found["tangent"]}
    )
    first = doc["first_cycle"]
    return {
        "file": path,
        "label": label,
        "inputs": inputs,
        "point": point,
        "first_cycle": [math.radians(float(first["amplitude_deg"])), float(first["period_s"])],
    }


def restarted_from(restart: dict) -> dict:
    """The ``restarted_from`` record of a restart: the saved file, the label, the point's kind,
    α [deg] and period [s]."""
    point = restart["point"]
    return {
        "file": restart["file"],
        "label": restart["label"],
        "kind": point.kind,
        "alpha_deg": float(point.lam),
        "period_s": float(point.period),
    }
