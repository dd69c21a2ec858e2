"""Vector fields ``f(x, params) -> dx/dt`` of the wing-rock models and their metadata."""

import dataclasses
from collections.abc import Callable

from ..ranges import check_model_name
from .equations import augmented, lateral
from .params import (
    NOMINAL_DELTA,
    NOMINAL_EPS,
    NOMINAL_OMEGA,
    WingRockParams,
    wing_rock_params,
)


@dataclasses.dataclass(frozen=True)
class ModelInfo:
    """A named model: its vector field, state names/units and default phase conditions."""

    name: str
    vector_field: Callable
    state_names: tuple[str, ...]
    state_units: tuple[str, ...]
    roll_index: int = 1  # φ
    beta_index: int = 0  # β
    phase_index: int = 2  # p(0) = 0, as in the paper

    @property
    def dim(self) -> int:
        return len(self.state_names)

    def index(self, state: str) -> int:
        try:
            return self.state_names.index(state)
        except ValueError:
            raise ValueError(f"state must be one of {', '.join(self.state_names)}, got {state!r}") from None


# The two models by name: each a ModelInfo (vector field, state names and units, indices).
MODELS = {
    "lateral": ModelInfo("lateral", lateral, ("beta", "phi", "p", "r"), ("rad", "rad", "rad/s", "rad/s")),
    "augmented": ModelInfo(
        "augmented",
        augmented,
        ("beta", "phi", "p", "r", "tau1", "tau2"),
        ("rad", "rad", "rad/s", "rad/s", "rad", "rad/s"),
    ),
}


def get_model(name: str) -> ModelInfo:
    """The model called ``name``, with its field, state names and units.

    **Arguments:**
    - ``name``: ``"lateral"`` (the basic 4-state model) or ``"augmented"`` (6 states).

    **Returns:** its ``ModelInfo`` (``name``, ``vector_field``, ``state_names``, ``state_units``,
    ``roll_index``, ``beta_index``, ``phase_index``, ``dim``).

    **Raises:** ``ValueError`` (one line, listing the valid names) for another name.
    """
    return MODELS[check_model_name(name)]


__all__ = [
    "MODELS",
    "ModelInfo",
    "NOMINAL_DELTA",
    "NOMINAL_EPS",
    "NOMINAL_OMEGA",
    "WingRockParams",
    "augmented",
    "get_model",
    "lateral",
    "wing_rock_params",
]
