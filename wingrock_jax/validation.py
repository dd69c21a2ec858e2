"""Checks of user input at the public surface: one-line errors naming the parameter and range."""

import math

from .defaults import MODEL_NAMES

ALPHA_MAX_DEG = 20.0  # the aerodynamic data of Table 2 are valid for α < 20 deg
ALPHA_MIN_DEG = -20.0


def as_number(name: str, value) -> float:
    """``value`` as a finite Python float, or ``ValueError`` naming ``name``."""
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a number, got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return number


def check_model_name(name) -> str:
    """``name`` if it names a wing-rock model, else a one-line ``ValueError`` listing the names."""
    if name not in MODEL_NAMES:
        raise ValueError(f"model must be one of {', '.join(MODEL_NAMES)}, got {name!r}")
    return name


def check_positive(name: str, value) -> float:
    number = as_number(name, value)
    if number <= 0.0:
        raise ValueError(f"{name} must be > 0 (valid range: 0 < {name} < inf), got {number:g}")
    return number


def check_nonnegative(name: str, value) -> float:
    number = as_number(name, value)
    if number < 0.0:
        raise ValueError(f"{name} must be >= 0 (valid range: 0 <= {name} < inf), got {number:g}")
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


def round_significant(value, digits: int = 12) -> float:
    """``value`` rounded to ``digits`` significant digits: grid values such as
    ``numpy.linspace(0.1, 0.4, 4)[2]`` (0.30000000000000004) become the number a user would
    write (0.3), so that JSON records carry no float noise."""
    return float(f"{float(value):.{digits}g}")
