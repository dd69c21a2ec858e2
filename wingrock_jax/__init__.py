"""wingrock-jax: differentiable, batched continuation of periodic orbits, for aircraft wing rock.

Two layers. The generic core works for any vector field f(x, params) (bottom up): equilibria /
hopf -> shooting (integrators) -> continuation -> bifurcations -> periodic (branches from Hopf
points) -> equilibrium_branch / field_sweep (equilibria, Hopf points, cycles, batches) ->
sensitivity / fold_curve (exact gradients, two-parameter curves). The aircraft layer,
:mod:`wingrock_jax.wingrock`, sits on top: the models, user units and records, the whole branch
as one stored program, its batches, jumps and hysteresis, tuning and the paper's reproduction.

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
    # the generic core: any vector field f(x, params)
    "locate": "bifurcations",
    "Branch": "branch",
    "SpecialPoint": "branch",
    "ContinuationOptions": "continuation",
    "RawBranch": "continuation",
    "Status": "results",
    "continuation": "continuation",
    "SolverError": "errors",
    "equilibrium": "equilibria",
    "jacobian": "equilibria",
    "root_locus": "equilibria",
    "EquilibriumProblem": "equilibrium_branch",
    "equilibrium_branch": "equilibrium_branch",
    "equilibrium_options": "equilibrium_branch",
    "FieldResult": "field_sweep",
    "field_pipeline": "field_sweep",
    "field_sweep": "field_sweep",
    "FoldCurve": "fold_curve",
    "bautin_point": "fold_curve",
    "curve_options": "fold_curve",
    "fold_curve": "fold_curve",
    "HopfPoint": "hopf",
    "find_hopf": "hopf",
    "locate_hopf": "hopf",
    "lyapunov_coefficient": "hopf",
    "DiffraxIntegrator": "integrators",
    "FixedStepRK": "integrators",
    "choose_n_steps": "integrators",
    "continue_periodic": "periodic",
    "raw_to_branch": "periodic",
    "start_from_hopf": "periodic",
    "fold_point": "sensitivity",
    "fold_sensitivity": "sensitivity",
    "fold_values": "sensitivity",
    "hopf_point": "sensitivity",
    "hopf_sensitivity": "sensitivity",
    "hopf_values": "sensitivity",
    "orbit_peak": "sensitivity",
    "PeriodicOrbitProblem": "shooting",
    "floquet_multipliers": "shooting",
    "use_all_cores": "_jax_setup",
    "CycleBranch": "cycle_branches",
    "continue_cycles": "cycle_branches",
    "switch_branches": "cycle_branches",
    "switched_cycles": "field_switching",
    "MultipleShootingProblem": "multiple_shooting",
    "multiple_shooting_problem": "multiple_shooting",
    "Solution": "roots",
    "implicit_root": "roots",
    "newton": "roots",
    # the aircraft layer (wingrock_jax.wingrock)
    "MODELS": "wingrock.models",
    "WingRockParams": "wingrock.models",
    "augmented": "wingrock.models",
    "get_model": "wingrock.models",
    "lateral": "wingrock.models",
    "wing_rock_params": "wingrock.models",
    "wing_rock_branch": "wingrock.branch_program",
    "WingRockFoldCurve": "wingrock.fold_curve",
    "locate_bautin": "wingrock.fold_curve",
    "wing_rock_fold_curve": "wingrock.fold_curve",
    "attracting_orbit": "wingrock.orbit",
    "quasi_static_jumps": "wingrock.orbit",
    "default_options": "wingrock.problem",
    "wing_rock_hopf": "wingrock.problem",
    "wing_rock_problem": "wingrock.problem",
    "reproduce": "wingrock.reproduce",
    "fold_jacobian": "wingrock.sensitivity",
    "fold_sensitivities": "wingrock.sensitivity",
    "hopf_jacobian": "wingrock.sensitivity",
    "hopf_sensitivities": "wingrock.sensitivity",
    "with_values": "wingrock.sensitivity",
    "first_loss": "wingrock.stability_loss",
    "SweepResult": "wingrock.sweep",
    "grid": "wingrock.sweep",
    "sweep": "wingrock.sweep",
    "design_chart": "wingrock.sweep_plots",
    "jump_objective": "wingrock.tuning",
    "minimize": "wingrock.tuning",
    "tune": "wingrock.tuning",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:  # a submodule, e.g. ``wingrock_jax.wingrock.sweep``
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
