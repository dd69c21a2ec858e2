"""wingrock-jax: differentiable, batched continuation of periodic orbits, for aircraft wing rock.

Layers (bottom up): models -> equilibria / hopf -> shooting (integrators) -> continuation ->
bifurcations -> periodic (branches from Hopf points) -> wing_rock (user-unit conveniences) ->
branch_program (a whole wing-rock branch as one stored program) -> sweep (batches of them).
"""

from . import _jax_setup  # noqa: F401  (float64 and the compilation cache, before any array)
from .bifurcations import locate
from .branch import Branch, SpecialPoint
from .continuation import ContinuationOptions, RawBranch, Status, continuation
from .equilibria import equilibrium, jacobian, root_locus
from .hopf import HopfPoint, find_hopf, locate_hopf, lyapunov_coefficient
from .integrators import DiffraxIntegrator, FixedStepRK, choose_n_steps
from .models import MODELS, WingRockParams, augmented, get_model, lateral, wing_rock_params
from .periodic import continue_periodic, raw_to_branch, start_from_hopf
from .shooting import PeriodicOrbitProblem, floquet_multipliers
from .branch_program import wing_rock_branch
from .wing_rock import wing_rock_hopf, wing_rock_problem

__all__ = [
    "Branch",
    "ContinuationOptions",
    "DiffraxIntegrator",
    "FixedStepRK",
    "HopfPoint",
    "MODELS",
    "PeriodicOrbitProblem",
    "RawBranch",
    "SpecialPoint",
    "Status",
    "WingRockParams",
    "augmented",
    "choose_n_steps",
    "continuation",
    "continue_periodic",
    "equilibrium",
    "find_hopf",
    "floquet_multipliers",
    "get_model",
    "jacobian",
    "lateral",
    "locate",
    "locate_hopf",
    "lyapunov_coefficient",
    "raw_to_branch",
    "root_locus",
    "start_from_hopf",
    "wing_rock_branch",
    "wing_rock_hopf",
    "wing_rock_params",
    "wing_rock_problem",
]
