"""The physical ranges of the wing-rock inputs, with one-line errors naming the parameter and range.

The physical ranges of the wing-rock oscillator's parameters (:data:`PARAMETER_RANGES`), stated
in the CLI's ``--help`` and in every error:

- ω in [0.1, 20] rad/s. The paper's oscillator sits at 4.2 to 5.2 rad/s, about twice the
  wing-rock frequency of 2.3 rad/s. At 20 rad/s the fixed-step shooting integrator (24 Dopri8
  steps per period of about 2.7 s) has ω·h ≈ 2.3; much larger ω·h leaves its stability region
  (at ω = 1000 the first cycle does not converge, tests/test_sweep.py). Below 0.1 rad/s the
  oscillator's period (over 60 s) is twenty wing-rock periods, far from any resonance, and as
  ω → 0 the Hopf system becomes singular (``hopf --omega 1e-300`` gave NaN).
- δ in [0, 10] 1/s: undamped to about critically damped at the nominal ω = 4.8 (2ω = 9.6);
  the integrator's stability bounds δ·h as it bounds ω·h.
- ε in [0, 100] 1/(rad·s): uncoupled to a hundred times the paper's coupling ε = 1, a generous
  bound; l1 grows with ε without limit (−6.9e306 at ε = 1e308).
- α in (−20, 20) deg: the validity range of the aerodynamic data of Table 2.

At all eight corners of the (ω, δ, ε) box the branch continues to the α bound
(``wingrock sweep --omega 0.1,20 --delta 0,10 --eps 0,100``, checked when the ranges were set).
"""

from ..validation import ParameterRange, as_number, as_real
from .defaults import MODEL_NAMES

ALPHA_MAX_DEG = 20.0  # the aerodynamic data of Table 2 are valid for α < 20 deg
ALPHA_MIN_DEG = -20.0


PARAMETER_RANGES = {
    "omega": ParameterRange("oscillator frequency", "ω", 0.1, 20.0, "rad/s"),
    "delta": ParameterRange("oscillator damping", "δ", 0.0, 10.0, "1/s"),
    "eps": ParameterRange("coupling", "ε", 0.0, 100.0, "1/(rad·s)"),
}


def check_parameter(parameter: str, value, name: str | None = None) -> float:
    """``value`` of the oscillator parameter ``parameter`` ("omega", "delta" or "eps") checked
    against :data:`PARAMETER_RANGES`; the message names ``name`` (default ``parameter``)."""
    return PARAMETER_RANGES[parameter].check(name or parameter, value)


def check_parameter_values(values: dict, shapes: dict | None = None, ranges: bool = True) -> None:
    """Check concrete values of named parameters given to the API (scalars or arrays, e.g. a
    batch): real numbers (:func:`~wingrock_jax.validation.as_real`; of the shape in ``shapes``
    where it names one), and (if ``ranges``) within :data:`PARAMETER_RANGES` where the name has
    a range: the wing-rock oscillator's ω, δ, ε, not the leaves of another model. Traced
    (abstract) values are skipped: they come from a transformation, not from the user."""
    for parameter, value in values.items():
        if _is_traced(value):
            continue
        array = as_real(parameter, value)
        if ranges and parameter in PARAMETER_RANGES:
            for v in array.ravel().tolist():
                check_parameter(parameter, v)
        if shapes is not None and parameter in shapes:
            as_real(parameter, array, shapes[parameter])


def _is_traced(value) -> bool:
    import jax

    return isinstance(value, jax.core.Tracer)


def check_model_name(name) -> str:
    """``name`` if it names a wing-rock model, else a one-line ``ValueError`` listing the names."""
    if name not in MODEL_NAMES:
        raise ValueError(f"model must be one of {', '.join(MODEL_NAMES)}, got {name!r}")
    return name


PERTURBATION_RANGE_DEG = (0.05, 30.0)  # |initial sideslip| [deg] of `wingrock orbit`


def check_perturbation(value, name: str = "perturbation") -> float:
    """An initial sideslip perturbation [deg] with magnitude in :data:`PERTURBATION_RANGE_DEG`:
    large enough to grow to the attractor within the settling time where the rest state is
    unstable (0 would stay at rest for ever), small enough to stay in the data's range."""
    number = as_number(name, value)
    low, high = PERTURBATION_RANGE_DEG
    if not low <= abs(number) <= high:
        raise ValueError(f"{name} must have magnitude in [{low:g}, {high:g}] deg, got {number:g}")
    return number


def check_alpha_deg(value, name: str = "alpha") -> float:
    number = as_number(name, value)
    if not ALPHA_MIN_DEG < number < ALPHA_MAX_DEG:
        raise ValueError(
            f"{name} must lie in ({ALPHA_MIN_DEG:g}, {ALPHA_MAX_DEG:g}) deg, the validity range of "
            f"the aerodynamic data, got {number:g} deg"
        )
    return number


def check_alpha_window(alpha_min_deg, alpha_max_deg) -> tuple[float, float]:
    lo = check_alpha_deg(alpha_min_deg, "alpha-min")
    hi = check_alpha_deg(alpha_max_deg, "alpha-max")
    if lo >= hi:
        raise ValueError(f"alpha-min must be < alpha-max, got {lo:g} >= {hi:g} deg")
    return lo, hi
