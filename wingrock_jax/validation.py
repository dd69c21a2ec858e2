"""Generic checks of user input: one-line errors naming the parameter and its valid range.

:class:`ParameterRange` states a closed interval with its meaning and unit; :func:`as_number`,
:func:`parse_list_or_range` and :func:`round_significant` read numbers and command-line lists
(text is read as a number there: it comes from a command line). The Python API checks types as
the CLI checks values: :func:`as_real` refuses text, complex numbers, booleans and arrays of the
wrong shape, :func:`positive_number` a bound that must be a positive finite number, and
:func:`point_and_tangent`, :func:`point_start` and :func:`first_cycle_values` a restart's point,
tangent and first cycle.
The physical ranges of a model's parameters belong with that model.
"""

import dataclasses
import math

import numpy as np


@dataclasses.dataclass(frozen=True)
class ParameterRange:
    """A closed interval [low, high] of valid values, with the meaning and unit for messages."""

    meaning: str
    symbol: str
    low: float
    high: float
    unit: str = ""

    def describe(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        return f"{self.meaning} {self.symbol} in [{self.low:g}, {self.high:g}]{unit}"

    def check(self, name: str, value) -> float:
        """``value`` as a float in range, or a one-line ``ValueError`` naming ``name`` and the range."""
        number = as_number(name, value)
        if not self.low <= number <= self.high:
            unit = f" {self.unit}" if self.unit else ""
            raise ValueError(f"{name} must lie in [{self.low:g}, {self.high:g}]{unit} ({self.meaning}), got {number:g}")
        return number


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


def as_real(name: str, value, shape: tuple | None = None) -> np.ndarray:
    """A concrete value given to the Python API as a float64 array of real numbers, or a one-line
    ``ValueError`` naming ``name``: text (``"4.8"``), bytes, a boolean, a complex number, anything
    not numeric, or (where ``shape`` is given) an array of another shape."""
    if isinstance(value, (str, bytes)):
        raise ValueError(f"{name} must be a real number, got the text {value!r}")
    try:
        array = np.asarray(value)
    except (TypeError, ValueError):
        array = None
    if array is None or array.dtype.kind not in "iuf":
        kind = "a complex number" if array is not None and array.dtype.kind == "c" else type(value).__name__
        raise ValueError(f"{name} must be a real number, got {kind} ({value!r})")
    if shape is not None and array.shape != tuple(shape):
        raise ValueError(f"{name} must have shape {tuple(shape)}, got an array of shape {array.shape}")
    return array.astype(float)


def positive_number(name: str, value) -> float:
    """``value`` as a positive finite float (a real number: :func:`as_real`), or a one-line
    ``ValueError`` naming ``name``."""
    number = float(as_real(name, value, ()))
    if not (math.isfinite(number) and number > 0):
        raise ValueError(f"{name} must be a positive finite number, got {number!r}")
    return number


def parse_list_or_range(option: str, text: str, max_count: int) -> list[float]:
    """The values of a command-line ``LIST`` (a,b,c: the numbers as written) or ``START:STOP:N``
    (N values, both ends included, rounded to 12 significant digits so that no float noise such
    as 0.30000000000000004 reaches a record); one-line ``ValueError`` naming ``option``."""
    text = str(text).strip()
    if not text:
        raise ValueError(f"{option} must be a list a,b,c or a range START:STOP:N, got an empty value")
    if ":" not in text:
        return [as_number(option, p) for p in text.split(",")]
    parts = text.split(":")
    if len(parts) != 3:
        raise ValueError(f"{option} range must be START:STOP:N, got {text!r}")
    start, stop = (as_number(f"{option} START/STOP", p) for p in parts[:2])
    try:
        count = int(parts[2])
    except ValueError:
        raise ValueError(f"{option} range count N must be an integer >= 1, got {parts[2]!r}") from None
    if not 1 <= count <= max_count:
        raise ValueError(f"{option} range count N must be in [1, {max_count}], got {count}")
    if count > 1 and start == stop:
        raise ValueError(f"{option} range START:STOP:N with N > 1 needs START != STOP, got {text!r}")
    step = (stop - start) / (count - 1) if count > 1 else 0.0
    return [round_significant(start + k * step) for k in range(count)]


def point_and_tangent(z, tangent, size: int, prefix: str = "", what: str = ""):
    """A restart's point and the branch's tangent there: ``z`` and ``tangent`` as float arrays of
    shape (size,), checked: finite, the tangent not zero (one-line ``ValueError`` s naming
    ``prefix + "z"`` or ``prefix + "tangent"``; ``what`` says what z holds)."""
    z, tangent = np.asarray(z, dtype=float), np.asarray(tangent, dtype=float)
    for name, value in ((f"{prefix}z", z), (f"{prefix}tangent", tangent)):
        if value.shape != (size,) or not np.all(np.isfinite(value)):
            raise ValueError(f"{name} must be {size} finite numbers{what}, got {value.tolist()}")
    if not np.any(tangent):
        raise ValueError(f"{prefix}tangent must not be zero")
    return z, tangent


def point_start(point, prefix: str = "") -> tuple:
    """``(z, tangent)`` of a special point a restart goes on from (its ``z`` and
    ``extra["tangent"]``, unchecked: :func:`point_and_tangent` checks them); a one-line
    ``ValueError`` for a point without them (not a located one)."""
    tangent = point.extra.get("tangent")
    if point.z is None or tangent is None:
        raise ValueError(f"{prefix}point ({point.kind} at {point.lam:g}) holds no z and tangent to go on from")
    return point.z, tangent


def first_cycle_values(value, name: str = "first_cycle") -> np.ndarray:
    """A branch's first cycle from its Hopf point, (amplitude, period), as a float array (2,),
    checked: both finite and positive (one-line ``ValueError`` naming ``name``)."""
    value = np.asarray(value, dtype=float)
    if value.shape != (2,) or not np.all(np.isfinite(value)) or not np.all(value > 0):
        raise ValueError(f"{name} must be 2 finite positive numbers (amplitude, period), got {value.tolist()}")
    return value


def round_significant(value, digits: int = 12) -> float:
    """``value`` rounded to ``digits`` significant digits: grid values such as
    ``numpy.linspace(0.1, 0.4, 4)[2]`` (0.30000000000000004) become the number a user would
    write (0.3), so that JSON records carry no float noise."""
    return float(f"{float(value):.{digits}g}")
