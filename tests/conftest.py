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


# Modules in dependency order of their compiled programs: the notebooks and `wingrock reproduce`
# repeat computations of the unit tests, so they come last and reuse what those compiled (in
# process through JAX's caches; across the two xdist workers of `-n 2 --dist loadfile`, which
# run whole modules, through the persistent cache and the program store in `.jax_cache/`). XLA
# compiles on one core, so two workers took the cold suite from 476 s to 310 s on 2 cores.
MODULE_ORDER = (
    "test_normal_forms", "test_shooting", "test_continuation", "test_wing_rock", "test_cli",
    "test_sensitivity", "test_fold_curve", "test_tuning", "test_sweep", "test_reproduce", "test_readme",
    "test_notebooks", "test_notebook_03",
)


def pytest_collection_modifyitems(session, config, items):
    def rank(item):
        name = item.module.__name__.rsplit(".", 1)[-1]
        return MODULE_ORDER.index(name) if name in MODULE_ORDER else -1

    items.sort(key=rank)  # stable: the order inside a module is kept
