"""Shared test set-up: a repo-local persistent compilation cache and session-wide branches.

Branches are computed once per session and shared: compilation dominates the suite's time.
"""

import os
from pathlib import Path

os.environ.setdefault("WINGROCK_JAX_CACHE", str(Path(__file__).resolve().parent.parent / ".jax_cache"))

import pytest  # noqa: E402

import wingrock_jax as wr  # noqa: E402


@pytest.fixture(scope="session")
def nominal_branch():
    """Augmented model, ω = 4.8, δ = 0.2, ε = 1.0, α window 12 to 16.5 deg."""
    return wr.wing_rock_branch("augmented", 4.8, 0.2, 1.0)


@pytest.fixture(scope="session")
def branch_omega_45():
    return wr.wing_rock_branch("augmented", 4.5, 0.2, 1.0)


@pytest.fixture(scope="session")
def branch_omega_42():
    return wr.wing_rock_branch("augmented", 4.2, 0.2, 1.0)


@pytest.fixture(scope="session")
def lateral_branch():
    """Basic (4-state) model, α window 12 to 16.5 deg."""
    return wr.wing_rock_branch("lateral")


# The longest modules first, so that the two xdist workers of `-n 2 --dist loadfile` (each runs
# whole modules) stay busy to the end: XLA compiles on one core. Modules share compiled programs
# whatever their order: in a worker through JAX's caches, across workers through the persistent
# cache and the program store in `.jax_cache/`. Measured cold on 2 cores: one worker 476 s; two
# workers with the notebooks and reproduce last 352 s, with the longest modules first 315 s.
MODULE_ORDER = (
    "test_reproduce", "test_sweep", "test_notebook_03", "test_sensitivity", "test_fold_curve", "test_tuning",
    "test_generic_gradients", "test_field_continuation", "test_stability_loss", "test_distributed", "test_wing_rock", "test_normal_forms", "test_shooting", "test_cli", "test_readme", "test_notebooks",
    "test_continuation",
)


def pytest_collection_modifyitems(session, config, items):
    def rank(item):
        name = item.module.__name__.rsplit(".", 1)[-1]
        return MODULE_ORDER.index(name) if name in MODULE_ORDER else len(MODULE_ORDER)

    items.sort(key=rank)  # stable: the order inside a module is kept
