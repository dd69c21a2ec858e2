"""wingrock-jax: differentiable, batched continuation of periodic orbits, for aircraft wing rock.

Layers (bottom up): models -> equilibria / hopf -> shooting (integrators) -> continuation ->
bifurcations -> periodic (branches from Hopf points) -> equilibrium_branch / field_sweep (any
field: equilibria, Hopf points, cycles, batches) -> wing_rock (user-unit conveniences) ->
branch_program (a whole wing-rock branch as one stored program) -> sweep (batches of them).

The public names below are loaded on first use (PEP 562), so that importing the package, and the
command line's ``--help``, do not wait for JAX; float64 and the compilation cache are configured
here before JAX is loaded (:mod:`wingrock_jax._jax_setup`).
"""

import importlib
import sys
import types

from . import _jax_setup

_jax_setup.configure()

# public name -> the module that defines it
_EXPORTS = {
    "locate": "bifurcations",
    "Branch": "branch",
    "SpecialPoint": "branch",
    "ContinuationOptions": "continuation",
    "RawBranch": "continuation",
    "Status": "continuation",
    "continuation": "continuation",
    "equilibrium": "equilibria",
    "EquilibriumProblem": "equilibrium_branch",
    "equilibrium_branch": "equilibrium_branch",
    "equilibrium_options": "equilibrium_branch",
    "FieldResult": "field_sweep",
    "field_pipeline": "field_sweep",
    "field_sweep": "field_sweep",
    "jacobian": "equilibria",
    "root_locus": "equilibria",
    "HopfPoint": "hopf",
    "find_hopf": "hopf",
    "locate_hopf": "hopf",
    "lyapunov_coefficient": "hopf",
    "DiffraxIntegrator": "integrators",
    "FixedStepRK": "integrators",
    "choose_n_steps": "integrators",
    "MODELS": "models",
    "WingRockParams": "models",
    "augmented": "models",
    "get_model": "models",
    "lateral": "models",
    "wing_rock_params": "models",
    "continue_periodic": "periodic",
    "raw_to_branch": "periodic",
    "start_from_hopf": "periodic",
    "PeriodicOrbitProblem": "shooting",
    "floquet_multipliers": "shooting",
    "wing_rock_branch": "branch_program",
    "wing_rock_hopf": "wing_rock",
    "wing_rock_problem": "wing_rock",
    "use_all_cores": "_jax_setup",
    "CycleBranch": "cycle_branches",
    "continue_cycles": "cycle_branches",
    "switch_branches": "cycle_branches",
    "switched_cycles": "field_switching",
    "MultipleShootingProblem": "multiple_shooting",
    "multiple_shooting_problem": "multiple_shooting",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:  # a submodule, e.g. ``wingrock_jax.sweep``
        try:
            return importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError:
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


class _Package(types.ModuleType):
    """Keeps a public function named like its module (``continuation``) from being replaced by
    the module when the import system binds the submodule to the package."""

    def __setattr__(self, name, value):
        if isinstance(value, types.ModuleType) and _EXPORTS.get(name) == name:
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
