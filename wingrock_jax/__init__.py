"""wingrock-jax: differentiable, batched continuation of periodic orbits, for aircraft wing rock.

Two layers. The generic core, here, works for any vector field f(x, params) (bottom up):
equilibria / Hopf points -> shooting (integrators) -> continuation -> bifurcations -> cycles from
Hopf points -> branches of equilibria and batches of fields -> exact gradients and two-parameter
curves. The aircraft layer, :mod:`wingrock_jax.wingrock`, sits on top and has its own names:
the models, user units and records, the whole branch as one stored program, its batches, jumps
and hysteresis, tuning and the paper's reproduction.

The public names are the imports of the ``if TYPE_CHECKING:`` block below, which type checkers
read; at run time each loads on first use (:mod:`wingrock_jax._lazy`), so that importing the
package, and the command line's ``--help``, do not wait for JAX. float64 and the compilation
cache are configured here before JAX is loaded (:mod:`wingrock_jax._jax_setup`).
"""

from typing import TYPE_CHECKING

from . import _jax_setup, _lazy

_jax_setup.configure()

if TYPE_CHECKING:
    from ._continuation import ContinuationOptions as ContinuationOptions
    from ._continuation import RawBranch as RawBranch
    from ._continuation import continuation as continuation
    from ._equilibrium_branch import EquilibriumProblem as EquilibriumProblem
    from ._equilibrium_branch import equilibrium_branch as equilibrium_branch
    from ._equilibrium_branch import equilibrium_options as equilibrium_options
    from ._field_sweep import FieldResult as FieldResult
    from ._field_sweep import cycle_options as cycle_options
    from ._field_sweep import field_pipeline as field_pipeline
    from ._field_sweep import field_sweep as field_sweep
    from ._field_sweep import restart_cycles as restart_cycles
    from ._fold_curve import FoldCurve as FoldCurve
    from ._fold_curve import bautin_point as bautin_point
    from ._fold_curve import curve_options as curve_options
    from ._fold_curve import fold_curve as fold_curve
    from ._jax_setup import use_all_cores as use_all_cores
    from .bifurcations import locate as locate
    from .branch import Branch as Branch
    from .branch import SpecialPoint as SpecialPoint
    from .cycle_branches import CycleBranch as CycleBranch
    from .cycle_branches import continue_cycles as continue_cycles
    from .cycle_branches import switch_branches as switch_branches
    from .equilibria import equilibrium as equilibrium
    from .equilibria import jacobian as jacobian
    from .equilibria import root_locus as root_locus
    from .errors import SolverError as SolverError
    from .field_switching import switched_cycles as switched_cycles
    from .hopf import HopfPoint as HopfPoint
    from .hopf import find_hopf as find_hopf
    from .hopf import locate_hopf as locate_hopf
    from .hopf import lyapunov_coefficient as lyapunov_coefficient
    from .integrators import DiffraxIntegrator as DiffraxIntegrator
    from .integrators import FixedStepRK as FixedStepRK
    from .integrators import choose_n_steps as choose_n_steps
    from .multiple_shooting import MultipleShootingProblem as MultipleShootingProblem
    from .multiple_shooting import multiple_shooting_problem as multiple_shooting_problem
    from .periodic import continue_periodic as continue_periodic
    from .periodic import raw_to_branch as raw_to_branch
    from .periodic import start_from_hopf as start_from_hopf
    from .periodic import start_from_orbit as start_from_orbit
    from .results import Status as Status
    from .roots import Solution as Solution
    from .roots import implicit_root as implicit_root
    from .roots import newton as newton
    from .sensitivity import fold_point as fold_point
    from .sensitivity import fold_sensitivity as fold_sensitivity
    from .sensitivity import fold_values as fold_values
    from .sensitivity import hopf_point as hopf_point
    from .sensitivity import hopf_sensitivity as hopf_sensitivity
    from .sensitivity import hopf_values as hopf_values
    from .sensitivity import orbit_peak as orbit_peak
    from .shooting import PeriodicOrbitProblem as PeriodicOrbitProblem
    from .shooting import floquet_multipliers as floquet_multipliers
else:  # type checkers see the names above, and no __getattr__ that would let any name pass
    __getattr__, __dir__ = _lazy.attach(__name__, __file__)
