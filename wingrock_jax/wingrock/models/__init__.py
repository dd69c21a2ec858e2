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
    """The model called ``name``, or a one-line ``ValueError`` listing the valid names."""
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
