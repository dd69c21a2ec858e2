"""The aircraft layer: wing rock (Ananthkrishnan & Sudhakar 1996) on top of the generic core.

Everything that names the aircraft lives here: the models and their parameters
(:mod:`.models`), their physical ranges (:mod:`.ranges`), the shooting problem in α [deg] and
the Hopf point in user units (:mod:`.problem`), the JSON/CSV records (:mod:`.records`), the
whole branch as one stored program (:mod:`.branch_program`) and its batches (:mod:`.sweep`,
:mod:`.sweep_plots`), the jump and hysteresis analysis (:mod:`.orbit`, :mod:`.stability_loss`),
the aircraft's sensitivities and fold curves (:mod:`.sensitivity`, :mod:`.fold_curve`), tuning of
ω (:mod:`.tuning`) and the paper's reproduction (:mod:`.reproduce`). Nothing is imported here, so
that the command line's parsers (which read :mod:`.defaults` and :mod:`.ranges`) do not wait for
JAX; the public names are exported from :mod:`wingrock_jax`.
"""

import importlib


def __getattr__(name: str):
    """A submodule on first use (``wingrock_jax.wingrock.sweep``), as in :mod:`wingrock_jax`."""
    try:
        return importlib.import_module(f".{name}", __name__)
    except ModuleNotFoundError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
