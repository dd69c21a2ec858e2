"""Fold curves and Bautin points of the wing-rock models, in the aircraft's units.

The generic :func:`wingrock_jax.fold_curve` with the aircraft's choices: the problem
with phase p(0) = 0, the roll amplitude in degrees, the α window of the aerodynamic data, the
p2 windows :data:`DEFAULT_BOUNDS` of the oscillator's leaves and one compiled program for all
three (:data:`CANDIDATES`); its records carry ``alpha_deg``, ``period_s``, ``peak_roll_deg``
and ``frequency_rad_s``, and a curve that reaches the α window ends as ``"alpha_bound"``.
"""

import dataclasses
import math

from .._continuation import ContinuationOptions
from .._fold_curve import FoldCurve, bautin_point, fold_curve
from .._params_access import check_param_name, set_param
from ..branch import SpecialPoint
from ..hopf import HopfPoint
from .defaults import OSCILLATOR
from .models import get_model
from .problem import wing_rock_hopf, wing_rock_problem
from .ranges import ALPHA_MAX_DEG

# The p2 windows of the oscillator's leaves, and the leaves one compiled fold-curve program
# serves (p2 is chosen among them by a traced index).
DEFAULT_BOUNDS = {"omega": (1.0, 6.5), "delta": (0.0, 2.0), "eps": (0.0, 3.0)}
CANDIDATES = OSCILLATOR
ALPHA_WINDOW_DEG = (5.0, ALPHA_MAX_DEG)

_KEYS = {"lam": "alpha_deg", "period": "period_s", "amplitude": "peak_roll_deg", "frequency": "frequency_rad_s"}
_KINDS = {"lam_bound": "alpha_bound"}


def _in_aircraft_units(record: dict) -> dict:
    out = {}
    for key, value in record.items():
        if isinstance(value, dict):
            value = _in_aircraft_units(value)
        elif key == "kind":
            value = _KINDS.get(value, value)
        out[_KEYS.get(key, key)] = value
    return out


@dataclasses.dataclass
class WingRockFoldCurve(FoldCurve):
    """A :class:`~wingrock_jax.FoldCurve` in the aircraft's units.

    ``alpha_deg`` (λ), ``period_s`` and ``peak_roll_deg`` (the amplitude) read its arrays under
    the aircraft's names; its ``end`` and ``cusps`` records carry those keys, and an end on the
    α window is ``"alpha_bound"``.

    **Attributes:** those of :class:`~wingrock_jax.FoldCurve`: ``second``, ``lam``
    (α [deg]), ``p2``, ``period`` [s], ``amplitude`` (peak roll [deg]), ``x0``, ``tangent_p2``,
    ``end``, ``cusps``, ``termination``, ``segments``.
    """

    @property
    def alpha_deg(self):
        """(N,) α of the fold [deg]."""
        return self.lam

    @property
    def period_s(self):
        """(N,) the fold cycle's period [s]."""
        return self.period

    @property
    def peak_roll_deg(self):
        """(N,) the fold cycle's peak roll [deg]."""
        return self.amplitude


def _hopf_at(model: str, params, second: str):
    """p2 -> the Hopf point of ``model`` with the leaf ``second`` set to p2 (a Bautin guess)."""

    def at(value):
        p = set_param(params, second, float(value))
        return wing_rock_hopf(model, float(p.omega), float(p.delta), float(p.eps)).point

    return at


def wing_rock_fold_curve(
    fold: SpecialPoint,
    params,
    second: str = "omega",
    direction: int = -1,
    *,
    model: str = "augmented",
    options: ContinuationOptions | None = None,
    bounds: tuple[float, float] | None = None,
    alpha_window_deg: tuple[float, float] = ALPHA_WINDOW_DEG,
    amplitude_stop_deg: float = 1.0,
    max_points: int = 600,
) -> WingRockFoldCurve:
    """Continue a located fold of a wing-rock branch in (α, ``second``) (:func:`~wingrock_jax.fold_curve`).

    ω, δ and ε share one compiled program (:data:`CANDIDATES`). A Bautin end is located on the
    Hopf line, with the Hopf point found again at each p2.

    **Arguments:**
    - ``fold``: a converged fold :class:`~wingrock_jax.branch.SpecialPoint` of the branch.
    - ``params``: :class:`~wingrock_jax.wingrock.models.WingRockParams` of the branch.
    - ``second``: any scalar leaf of ``params`` (``"omega"`` [rad/s], ``"delta"`` [1/s],
      ``"eps"`` [1/(rad·s)], ...).
    - ``direction``: +1 to start with ``second`` increasing, −1 decreasing.
    - ``model``: ``"augmented"`` or ``"lateral"``.
    - ``options``: :func:`~wingrock_jax.curve_options` (its ``max_points`` is the
      segment length); ``None`` for the defaults.
    - ``bounds``: the window of ``second``; ``None`` for :data:`DEFAULT_BOUNDS` (unbounded for
      other leaves).
    - ``alpha_window_deg``: the α window [deg] (default (5, 20), the data's range).
    - ``amplitude_stop_deg``: the peak roll [deg] below which the curve is taken to reach a
      Bautin point.
    - ``max_points``: cap on the curve's points.

    **Returns:** a :class:`WingRockFoldCurve`.

    **Raises:** ``ValueError`` for an unknown model, a ``second`` that is not a leaf of
    ``params``, a ``direction`` other than ±1 or a fold that is not converged.
    """
    info = get_model(model)
    check_param_name(params, second)
    curve = fold_curve(
        fold,
        params,
        second,
        direction,
        problem=wing_rock_problem(model),
        options=options,
        bounds=bounds if bounds is not None else DEFAULT_BOUNDS.get(second),
        lam_window=alpha_window_deg,
        amplitude_stop=amplitude_stop_deg,
        amplitude_scale=180.0 / math.pi,
        amplitude_index=info.roll_index,
        max_points=max_points,
        hopf_guess=_hopf_at(model, params, second),
        candidates=CANDIDATES,
    )
    fields = {f.name: getattr(curve, f.name) for f in dataclasses.fields(curve)}
    fields["end"] = _in_aircraft_units(curve.end)
    fields["cusps"] = [_in_aircraft_units(c) for c in curve.cusps]
    return WingRockFoldCurve(**fields)


def locate_bautin(
    model: str,
    params,
    second: str = "omega",
    p2_guess: float = 4.5,
    *,
    guess: HopfPoint | None = None,
    tol: float = 1e-12,
    max_iter: int = 30,
) -> dict:
    """The Bautin point of a wing-rock model: l1 = 0 on its Hopf line, in the aircraft's units.

    :func:`~wingrock_jax.bautin_point` with the Hopf point in α.

    **Arguments:**
    - ``model``: ``"augmented"`` or ``"lateral"``.
    - ``params``: :class:`~wingrock_jax.wingrock.models.WingRockParams`.
    - ``second``: the leaf p2 along the Hopf line (``"omega"``, ``"delta"``, ``"eps"``, ...).
    - ``p2_guess``: the first value of p2, in its units (ω [rad/s] by default).
    - ``guess``: a located :class:`~wingrock_jax.hopf.HopfPoint` near the Bautin point;
      ``None`` to locate it at ``p2_guess``.
    - ``tol``: Newton stops when its step is at most ``tol · max(1, |p2|)``.
    - ``max_iter``: the most Newton iterations.

    **Returns:** ``{second: p2, "alpha_deg", "frequency_rad_s", "dl1_dp2", "iterations",
    "converged"}``.

    **Raises:** ``SolverError`` if Newton does not converge; ``ValueError`` for an unknown
    model or a ``second`` that is not a leaf of ``params``.
    """
    info = get_model(model)
    check_param_name(params, second)
    if guess is None:
        guess = _hopf_at(model, params, second)(p2_guess)
    b = bautin_point(info.vector_field, params, "alpha", second, p2_guess, guess, tol=tol, max_iter=max_iter)
    return {
        second: b[second],
        "alpha_deg": math.degrees(b["lam"]),
        "frequency_rad_s": b["frequency"],
        "dl1_dp2": b["dl1_dp2"],
        "iterations": b["iterations"],
        "converged": True,
    }


__all__ = [
    "ALPHA_WINDOW_DEG",
    "CANDIDATES",
    "DEFAULT_BOUNDS",
    "WingRockFoldCurve",
    "locate_bautin",
    "wing_rock_fold_curve",
]
