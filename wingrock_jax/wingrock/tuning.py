"""Gradient-based tuning of the oscillator to suppress the wing-rock jump.

The jump (a hysteretic jump to large-amplitude wing rock) needs a fold of cycles. Along ω a fold
curve can only be born or die at a Bautin point on the Hopf line (l1 = 0; the fold cycle has
zero amplitude there) or at a cusp. :func:`tune` therefore works on the smooth condition
l1(ω) = 0: it brackets the sign changes of l1 on a coarse ω grid (each l1 from the located Hopf
point), polishes each root by Newton with the exact derivative dl1/dω (autodiff through the
implicit-function-theorem Hopf point, :func:`~wingrock_jax.wingrock.locate_bautin`), keeps the
Bautin points beyond which the Hopf point is supercritical (l1 < 0 on the far side), and verifies
the nearest one by recomputing the periodic branch just beyond it (no fold, supercritical) and
just before it (a fold).

:func:`minimize` is the general API: minimise a user's differentiable objective of the
parameters over (ω, δ, ε) (or any leaves) with box bounds, by projected optax steps driven by
``jax.value_and_grad``.
"""

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from .._fold_curve import l1_value_and_slope
from .._params_access import selected_values, set_params
from ..validation import as_number
from .branch_program import wing_rock_branch
from .fold_curve import locate_bautin
from .models import get_model, wing_rock_params
from .problem import wing_rock_hopf
from .ranges import PARAMETER_RANGES, check_parameter

VERIFY_OFFSET = 0.02  # rad/s either side of the critical ω for the verification branches


def l1_scan(model: str, params, omegas, guess=None):
    """l1 and dl1/dω at each ω of ``omegas`` (the Hopf point re-located at each one).

    Returns ``(l1 (k,), slope (k,), hopf_guess)``; one compiled function serves every ω.
    """
    info = get_model(model)
    if guess is None:
        guess = wing_rock_hopf(model, float(omegas[0]), float(params.delta), float(params.eps)).point
    l1s, slopes = [], []
    for w in omegas:
        l1, slope, guess = l1_value_and_slope(info.vector_field, params, guess, "omega", jnp.asarray(float(w)), "alpha")
        l1s.append(float(l1))
        slopes.append(float(slope))
    return np.asarray(l1s), np.asarray(slopes), guess


def bautin_points(model: str, params, omega_min: float, omega_max: float, n_scan: int = 41) -> list[dict]:
    """Every Bautin point (l1 = 0 on the Hopf line) with ω in [omega_min, omega_max].

    **Returns:** a list of :func:`locate_bautin` records sorted by ω, each with ``"omega"``,
    ``"alpha_deg"``, ``"dl1_dp2"`` (dl1/dω) and ``"iterations"`` (Newton steps).
    """
    omegas = np.linspace(omega_min, omega_max, n_scan)
    l1, slope, guess = l1_scan(model, params, omegas)
    found = []
    for k in np.nonzero(np.sign(l1[:-1]) * np.sign(l1[1:]) < 0)[0]:
        start = omegas[k] - l1[k] * (omegas[k + 1] - omegas[k]) / (l1[k + 1] - l1[k])
        b = locate_bautin(model, params, "omega", float(start))
        if omegas[k] - 1e-9 <= b["omega"] <= omegas[k + 1] + 1e-9:
            found.append(b)
    return found


def _branch_summary(model, omega, delta, eps) -> dict:
    br = wing_rock_branch(model, omega, delta, eps)
    return {
        "omega": float(omega),
        "folds_alpha_deg": [float(sp.lam) for sp in br.folds],
        "criticality": br.metadata["hopf"]["criticality"],
        "lyapunov_coefficient": br.metadata["hopf"]["lyapunov_coefficient"],
        "branch": br,
    }


def tune(
    omega_start: float,
    delta: float = 0.2,
    eps: float = 1.0,
    *,
    model: str = "augmented",
    omega_min: float | None = None,
    omega_max: float | None = None,
    n_scan: int = 41,
    verify_offset: float = VERIFY_OFFSET,
) -> dict:
    """The detuning nearest to ``omega_start`` that suppresses the jump.

    **Arguments:**
    - ``omega_start`` [rad/s], ``delta`` [1/s], ``eps`` [1/(rad·s)]: the oscillator; the jump
      must be present at the start.
    - ``model``: ``"augmented"`` or ``"lateral"``.
    - ``omega_min``, ``omega_max``: the ω range searched [rad/s] (default start ± 1.5 rad/s,
      within [0.5, 20]); every ω, δ, ε must lie in its physical range
      (:data:`~wingrock_jax.wingrock.ranges.PARAMETER_RANGES`).
    - ``n_scan``: grid points bracketing the roots of l1 before Newton.
    - ``verify_offset``: ω distance of the verification branches from the answer.

    **Returns:** ``{"omega_critical", "alpha_deg", "direction" ("down" | "up"),
    "bautin_points": [{"omega", "alpha_deg", "dl1_domega"}, ...], "verified", "iterations"
    (Newton steps on l1 = 0), "verification": {"before": {...}, "beyond": {...}}}``; the
    verification records give ω, the fold α values [deg] and the Hopf criticality.

    **Raises:** ``ValueError`` (one line) for a parameter out of its range, an ``omega_start``
    outside (``omega_min``, ``omega_max``), or a start without a jump.
    """
    omega_start = check_parameter("omega", omega_start, "omega-start")
    delta = check_parameter("delta", delta)
    eps = check_parameter("eps", eps)
    top = PARAMETER_RANGES["omega"].high
    lo = max(0.5, omega_start - 1.5) if omega_min is None else check_parameter("omega", omega_min, "omega-min")
    hi = min(top, omega_start + 1.5) if omega_max is None else check_parameter("omega", omega_max, "omega-max")
    if not lo < omega_start < hi:
        raise ValueError(f"omega-start must lie in (omega-min, omega-max) = ({lo:g}, {hi:g}), got {omega_start:g}")
    start = _branch_summary(model, omega_start, delta, eps)
    if not start["folds_alpha_deg"] and start["criticality"] == "supercritical":
        raise ValueError(
            f"omega-start {omega_start:g} has no jump already (no fold of cycles, supercritical Hopf point)"
        )
    params = wing_rock_params(14.3, omega_start, delta, eps)
    points = bautin_points(model, params, lo, hi, n_scan)
    iterations = sum(p["iterations"] for p in points)
    # A Bautin point suppresses the jump beyond it when l1 < 0 on its far side from the start.
    candidates = [p for p in points if (p["omega"] - omega_start) * p["dl1_dp2"] < 0]
    candidates.sort(key=lambda p: abs(p["omega"] - omega_start))
    record = {
        "omega_start": omega_start,
        "delta": delta,
        "eps": eps,
        "bautin_points": [
            {"omega": p["omega"], "alpha_deg": p["alpha_deg"], "dl1_domega": p["dl1_dp2"]} for p in points
        ],
        "iterations": iterations,
    }
    for p in candidates:
        sign = 1.0 if p["omega"] > omega_start else -1.0
        beyond = _branch_summary(model, p["omega"] + sign * verify_offset, delta, eps)
        before = _branch_summary(model, p["omega"] - sign * verify_offset, delta, eps)
        verified = (
            not beyond["folds_alpha_deg"]
            and beyond["criticality"] == "supercritical"
            and bool(before["folds_alpha_deg"])
        )
        if verified:
            record.update(
                omega_critical=p["omega"],
                alpha_deg=p["alpha_deg"],
                direction="up" if sign > 0 else "down",
                verified=True,
                verification={
                    k: {kk: v for kk, v in s.items() if kk != "branch"}
                    for k, s in (("before", before), ("beyond", beyond))
                },
                branches={"before": before["branch"], "beyond": beyond["branch"]},
            )
            return record
    raise ValueError(
        f"no jump-suppressing detuning found for omega in [{lo:g}, {hi:g}] "
        f"({len(points)} Bautin point(s), none verified)"
    )


def minimize(
    objective: Callable,
    params,
    leaves: tuple[str, ...] = ("omega", "delta", "eps"),
    bounds: dict | None = None,
    *,
    optimizer: optax.GradientTransformation | None = None,
    steps: int = 200,
    tol: float = 1e-10,
) -> dict:
    """Minimise ``objective(params) -> scalar`` over the named leaves, within box bounds.

    **Arguments:**
    - ``objective``: differentiable function of the parameter pytree (e.g. built on
      :func:`~wingrock_jax.wingrock.sensitivity.fold_quantities` or the Hopf point's l1).
    - ``params``: starting parameters (e.g. :func:`wing_rock_params`).
    - ``leaves``: the scalar leaves optimised.
    - ``bounds``: ``{leaf: (low, high)}``; every leaf must be bounded (default: ω in [0.5, 10],
      δ in [0, 2], ε in [0, 3]).
    - ``optimizer``: an optax transformation (default ``optax.adam(1e-2)``); the iterate is
      projected onto the box after every update.
    - ``steps``: iteration cap; stops earlier when the projected step is below ``tol``.

    **Returns:** ``{"values": {leaf: value}, "objective", "gradient": {leaf: ...},
    "iterations", "history": [objective per step], "params"}``.

    **Raises:** ``ValueError`` for a leaf without bounds, or bounds that are not numbers with
    low < high.
    """
    default = {"omega": (0.5, 10.0), "delta": (0.0, 2.0), "eps": (0.0, 3.0)}
    bounds = {k: v for k, v in {**default, **(bounds or {})}.items() if k in leaves}
    for k in leaves:
        if k not in bounds:
            raise ValueError(f"bounds must give (low, high) for every leaf, missing {k!r}")
        low, high = (as_number(f"bounds[{k}]", v) for v in bounds[k])
        if not low < high:
            raise ValueError(f"bounds[{k!r}] must have low < high, got ({low:g}, {high:g})")
    lower = {k: jnp.asarray(float(bounds[k][0])) for k in leaves}
    upper = {k: jnp.asarray(float(bounds[k][1])) for k in leaves}
    optimizer = optimizer or optax.adam(1e-2)
    x = optax.projections.projection_box(selected_values(params, leaves), lower, upper)
    state = optimizer.init(x)
    value_and_grad = _value_and_grad(objective)
    history = []
    for _ in range(steps):
        value, grad = value_and_grad(params, x)
        history.append(float(value))
        updates, state = optimizer.update(grad, state, x)
        x_new = optax.projections.projection_box(optax.apply_updates(x, updates), lower, upper)
        step = max(float(jnp.max(jnp.abs(x_new[key] - x[key]))) for key in leaves)
        x = x_new
        if step < tol:
            break
    value, grad = value_and_grad(params, x)
    return {
        "values": {key: float(v) for key, v in x.items()},
        "objective": float(value),
        "gradient": {key: float(v) for key, v in grad.items()},
        "iterations": len(history),
        "history": history,
        "params": set_params(params, x),
    }


def _value_and_grad(objective):
    @eqx.filter_jit
    def run(params, x):
        return jax.value_and_grad(lambda v: objective(set_params(params, v)))(x)

    return run


def jump_objective(omega_target: float, weight: float, fold_guesses, problem) -> Callable:
    """An example objective for :func:`minimize`: the hysteresis width plus a detuning penalty.

    The objective is |α_fold,1 − α_fold,2| [deg] (the α interval over which the jump can
    happen) plus ``weight``·(ω − ``omega_target``)²; each fold is located again at the
    objective's parameters by :func:`~wingrock_jax.sensitivity.fold_point`, so it is
    differentiable in every leaf.

    **Arguments:**
    - ``omega_target``: the ω the penalty pulls towards [rad/s].
    - ``weight``: the penalty's weight [deg/(rad/s)²].
    - ``fold_guesses``: the two folds' ``z`` (n + 2,) from a branch, e.g.
      ``[sp.z for sp in branch.folds]`` (held constant: no derivative flows into them).
    - ``problem``: the branch's shooting problem
      (:func:`~wingrock_jax.wingrock.problem.wing_rock_problem`).

    **Returns:** ``objective(params) -> scalar``, params a
    :class:`~wingrock_jax.wingrock.models.WingRockParams`.
    """
    from ..sensitivity import fold_point

    z1, z2 = (jnp.asarray(z) for z in fold_guesses)
    n = problem.n

    def objective(params):
        a1 = fold_point(problem, params, z1)[n + 1]
        a2 = fold_point(problem, params, z2)[n + 1]
        return jnp.abs(a1 - a2) + weight * (params.omega - omega_target) ** 2

    return objective


__all__ = ["VERIFY_OFFSET", "bautin_points", "jump_objective", "l1_scan", "minimize", "tune"]
