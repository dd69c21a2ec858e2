"""Exact sensitivities of the wing-rock folds and Hopf point, in the aircraft's units.

The generic machinery (:mod:`wingrock_jax.sensitivity`: the implicit-function-theorem fold and
Hopf points and their Jacobians) with the aircraft's quantities: α [deg], period [s] and peak
roll [deg] of a fold; α [deg], frequency [rad/s] and l1 of the Hopf point; by default with
respect to the oscillator's ω [rad/s], δ [1/s] and ε [1/(rad·s)].
"""

import jax.numpy as jnp

from .._params_access import selected_values, set_params
from ..branch import Branch, SpecialPoint
from ..hopf import HopfPoint
from ..sensitivity import fold_point, fold_sensitivity, hopf_sensitivity, hopf_values, orbit_peak
from ..shooting import PeriodicOrbitProblem
from .defaults import OSCILLATOR
from .models import WingRockParams, get_model, wing_rock_params
from .problem import wing_rock_hopf, wing_rock_problem
from .ranges import check_parameter_values


def fold_quantities(problem: PeriodicOrbitProblem, params, z_guess, roll_index: int = 1) -> dict:
    """α [deg], period [s] and peak roll [deg] of the fold near ``z_guess`` (wing-rock units).

    Differentiable in ``params`` (any leaf). ``roll_index``: the roll-angle component (its
    rate must be the next component, as in the wing-rock models, for the phase-point shortcut).
    """
    z = fold_point(problem, params, z_guess)
    n = problem.n
    if problem.phase_index == roll_index + 1:
        # wing-rock state order (β, φ, p, ...): p = dφ/dt, so p(0) = 0 makes φ(0) the roll
        # extremum of the (symmetric) cycle; exact and cheaper than a refined peak search.
        peak = jnp.abs(z[roll_index])
    else:
        peak = orbit_peak(problem, z, params, roll_index)
    return {"alpha_deg": z[n + 1], "period_s": z[n], "peak_roll_deg": jnp.degrees(peak)}


def hopf_quantities(vector_field, params, guess: HopfPoint, parameter: str = "alpha") -> dict:
    """α [deg], frequency [rad/s] and first Lyapunov coefficient l1 of the Hopf point."""
    v = hopf_values(vector_field, params, guess, parameter)
    return {
        "alpha_deg": jnp.degrees(v["lam"]),
        "frequency_rad_s": v["frequency"],
        "lyapunov_coefficient": v["lyapunov_coefficient"],
    }


def with_values(params, **values):
    """A copy of ``params`` with the named leaves replaced (traceable).

    The way to make a located point a function of chosen parameters, e.g.
    ``with_values(params, omega=w)``. Traced values pass unchecked.

    **Arguments:**
    - ``params``: the parameter pytree (a :class:`WingRockParams` or any other).
    - ``values``: the new leaves by name, real numbers of the replaced leaf's shape; for
      :class:`WingRockParams`, ω [rad/s] in [0.1, 20], δ [1/s] in [0, 10], ε [1/(rad·s)] in
      [0, 100], as the CLI checks them.

    **Returns:** a pytree like ``params``.

    **Raises:** ``ValueError`` (one line, naming the parameter) for a concrete value that is not
    a real number of the leaf's shape (text such as ``"4.8"``, a complex number, an array of
    another shape) or out of its range.
    """
    leaves = selected_values(params, tuple(values))
    shapes = {k: jnp.shape(leaf) for k, leaf in leaves.items()}
    check_parameter_values(values, shapes, ranges=isinstance(params, WingRockParams))
    return set_params(params, values)


def fold_jacobian(
    fold: SpecialPoint,
    problem: PeriodicOrbitProblem,
    params,
    leaves: tuple[str, ...] = OSCILLATOR,
    roll_index: int = 1,
) -> dict:
    """Values and exact derivatives of a located fold's α, period and peak roll.

    **Arguments:**
    - ``fold``: a converged fold :class:`~wingrock_jax.branch.SpecialPoint`.
    - ``problem``: its shooting problem (:func:`~wingrock_jax.wingrock.problem.wing_rock_problem`).
    - ``params``: :class:`WingRockParams` of the branch.
    - ``leaves``: parameter names to differentiate by (default ω, δ, ε).
    - ``roll_index``: the state component of the roll angle φ.

    **Returns:** ``{"value": {"alpha_deg", "period_s", "peak_roll_deg"}, "jacobian":
    {quantity: {leaf: d quantity / d leaf}}}``, floats for scalar leaves and lists for vector
    leaves (e.g. the aircraft polynomial triples), in degrees / seconds per unit parameter.

    **Raises:** ``ValueError`` unless ``fold`` is converged.
    """
    return fold_sensitivity(fold, problem, params, leaves, roll_index, quantities=fold_quantities)


def _branch_params(branch: Branch | None, params):
    if params is not None:
        return params
    if branch is not None:
        return branch.computed_with()[1]
    raise ValueError("params must be given (a WingRockParams) when a SpecialPoint is passed")


def fold_sensitivities(
    branch_or_fold: Branch | SpecialPoint,
    model: str | None = None,
    params=None,
    leaves: tuple[str, ...] = OSCILLATOR,
    quantity: str = "alpha_deg",
):
    """d(quantity)/d(leaf) at located folds: degrees of α per unit parameter by default.

    **Arguments:**
    - ``branch_or_fold``: a :class:`Branch` (its problem and params: :meth:`Branch.computed_with`;
      a branch loaded from files carries none) or a converged fold :class:`SpecialPoint` (then
      ``params`` is required).
    - ``model``: "augmented" or "lateral" (default: the branch's model, else "augmented").
    - ``params``: :class:`WingRockParams` (default: the branch's ω, δ, ε).
    - ``leaves``: parameter names to differentiate by.
    - ``quantity``: "alpha_deg", "period_s" or "peak_roll_deg".

    **Returns:** for a fold, ``{leaf: derivative}``; for a branch, a list with one such dict per
    fold (``None`` for a fold that is only a bracket guess), in the branch's fold order.

    **Raises:** ``ValueError`` for another ``quantity``, a fold without ``params``, or a branch
    that carries no problem (one loaded from files).
    """
    if quantity not in ("alpha_deg", "period_s", "peak_roll_deg"):
        raise ValueError(f"quantity must be one of alpha_deg, period_s, peak_roll_deg, got {quantity!r}")
    if isinstance(branch_or_fold, Branch):
        model = model or branch_or_fold.metadata.get("model", "augmented")  # the roll's state index
        problem = branch_or_fold.computed_with()[0]
        params = _branch_params(branch_or_fold, params)
        roll = get_model(model).roll_index
        return [
            fold_jacobian(sp, problem, params, leaves, roll)["jacobian"][quantity] if sp.status == "converged" else None
            for sp in branch_or_fold.folds
        ]
    model = model or "augmented"
    problem = wing_rock_problem(model)
    params = _branch_params(None, params)
    return fold_jacobian(branch_or_fold, problem, params, leaves, get_model(model).roll_index)["jacobian"][quantity]


def hopf_jacobian(model: str = "augmented", params=None, leaves: tuple[str, ...] = OSCILLATOR, guess=None) -> dict:
    """Values and exact derivatives of the Hopf point's α [deg], frequency [rad/s] and l1.

    **Arguments:**
    - ``model``: ``"augmented"`` or ``"lateral"``.
    - ``params``: :class:`WingRockParams`; ``None`` for the nominal ω = 4.8, δ = 0.2, ε = 1.
    - ``leaves``: parameter names to differentiate by (default ω, δ, ε).
    - ``guess``: a located :class:`~wingrock_jax.hopf.HopfPoint` for these params; ``None`` to
      locate it (:func:`~wingrock_jax.wingrock.problem.wing_rock_hopf`).

    **Returns:** ``{"value": {"alpha_deg", "frequency_rad_s", "lyapunov_coefficient"}, "jacobian":
    {quantity: {leaf: derivative}}}``, per unit parameter.
    """
    info = get_model(model)
    params = params if params is not None else wing_rock_params()
    if guess is None:
        guess = wing_rock_hopf(model, float(params.omega), float(params.delta), float(params.eps)).point
    return hopf_sensitivity(info.vector_field, params, "alpha", guess, leaves, quantities=hopf_quantities)


def hopf_sensitivities(
    model: str = "augmented", params=None, leaves: tuple[str, ...] = OSCILLATOR, quantity="alpha_deg"
):
    """d(quantity)/d(leaf) of the Hopf point: degrees of α per unit parameter by default.

    For the wing-rock models the trivial state's Jacobian does not involve the oscillator's
    ω, δ, ε (the coupling is quadratic), so the Hopf α and frequency have zero derivative
    with respect to them; l1 (``"lyapunov_coefficient"``) does not.

    **Arguments:**
    - ``model``: ``"augmented"`` or ``"lateral"``.
    - ``params``: :class:`WingRockParams`; ``None`` for the nominal ω = 4.8, δ = 0.2, ε = 1.
    - ``leaves``: parameter names to differentiate by (default ω, δ, ε).
    - ``quantity``: ``"alpha_deg"``, ``"frequency_rad_s"`` or ``"lyapunov_coefficient"``.

    **Returns:** ``{leaf: derivative}``, per unit parameter.

    **Raises:** ``ValueError`` for another ``quantity``.
    """
    if quantity not in ("alpha_deg", "frequency_rad_s", "lyapunov_coefficient"):
        raise ValueError(f"quantity must be one of alpha_deg, frequency_rad_s, lyapunov_coefficient, got {quantity!r}")
    return hopf_jacobian(model, params, leaves)["jacobian"][quantity]


__all__ = [
    "fold_jacobian",
    "fold_quantities",
    "fold_sensitivities",
    "hopf_jacobian",
    "hopf_quantities",
    "hopf_sensitivities",
    "with_values",
]
