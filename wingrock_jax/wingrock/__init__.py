"""The aircraft layer: wing rock (Ananthkrishnan & Sudhakar 1996) on top of the generic core.

Everything that names the aircraft lives here: the models and their parameters
(:mod:`.models`), their physical ranges (:mod:`.ranges`), the shooting problem in α [deg] and
the Hopf point in user units (:mod:`.problem`), the JSON/CSV records (:mod:`.records`), the
whole branch as one stored program (:mod:`.branch_program`) and its batches (:mod:`._sweep`,
:mod:`.sweep_plots`), the jump and hysteresis analysis (:mod:`.orbit`, :mod:`.stability_loss`),
the aircraft's sensitivities and fold curves (:mod:`.sensitivity`, :mod:`.fold_curve`), tuning of
ω (:mod:`.tuning`) and the paper's reproduction (:mod:`._reproduce`).

The public names are the imports of the ``if TYPE_CHECKING:`` block below; at run time each loads
on first use, as in :mod:`wingrock_jax`, so that the command line's parsers (which read
:mod:`.defaults` and :mod:`.ranges`) do not wait for JAX.
"""

from typing import TYPE_CHECKING

from .. import _lazy

if TYPE_CHECKING:
    from ._reproduce import Cycle as Cycle
    from ._reproduce import cycle_on_branch as cycle_on_branch
    from ._reproduce import reproduce as reproduce
    from ._sweep import SweepResult as SweepResult
    from ._sweep import grid as grid
    from ._sweep import sweep as sweep
    from .branch_program import wing_rock_branch as wing_rock_branch
    from .fold_curve import WingRockFoldCurve as WingRockFoldCurve
    from .fold_curve import locate_bautin as locate_bautin
    from .fold_curve import wing_rock_fold_curve as wing_rock_fold_curve
    from .models import MODELS as MODELS
    from .models import WingRockParams as WingRockParams
    from .models import augmented as augmented
    from .models import get_model as get_model
    from .models import lateral as lateral
    from .models import wing_rock_params as wing_rock_params
    from .orbit import attracting_orbit as attracting_orbit
    from .orbit import quasi_static_jumps as quasi_static_jumps
    from .problem import default_options as default_options
    from .problem import wing_rock_hopf as wing_rock_hopf
    from .problem import wing_rock_problem as wing_rock_problem
    from .records import special_record as special_record
    from .sensitivity import fold_jacobian as fold_jacobian
    from .sensitivity import fold_sensitivities as fold_sensitivities
    from .sensitivity import hopf_jacobian as hopf_jacobian
    from .sensitivity import hopf_sensitivities as hopf_sensitivities
    from .sensitivity import with_values as with_values
    from .stability_loss import first_loss as first_loss
    from .sweep_plots import design_chart as design_chart
    from .tuning import jump_objective as jump_objective
    from .tuning import minimize as minimize
    from .tuning import tune as tune
else:  # type checkers see the names above, and no __getattr__ that would let any name pass
    __getattr__, __dir__ = _lazy.attach(__name__, __file__)
