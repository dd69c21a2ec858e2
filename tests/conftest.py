"""Shared test set-up: a repo-local persistent compilation cache and session-wide branches.

Branches are computed once per session and shared: compilation dominates the suite's time.
"""

import os
from pathlib import Path

os.environ.setdefault("WINGROCK_JAX_CACHE", str(Path(__file__).resolve().parent.parent / ".jax_cache"))

import pytest  # noqa: E402

from wingrock_jax.wingrock import wing_rock_branch  # noqa: E402


@pytest.fixture(scope="session")
def nominal_branch():
    """Augmented model, ω = 4.8, δ = 0.2, ε = 1.0, α window 12 to 16.5 deg."""
    return wing_rock_branch("augmented", 4.8, 0.2, 1.0)


@pytest.fixture(scope="session")
def branch_omega_45():
    return wing_rock_branch("augmented", 4.5, 0.2, 1.0)


@pytest.fixture(scope="session")
def branch_omega_42():
    return wing_rock_branch("augmented", 4.2, 0.2, 1.0)


@pytest.fixture(scope="session")
def lateral_branch():
    """Basic (4-state) model, α window 12 to 16.5 deg."""
    return wing_rock_branch("lateral")


# Two xdist workers (`-n 2 --dist loadgroup`), each running one fixed group of modules in order.
# XLA compiles on one core, and a program two workers need at once is compiled twice, so each
# group holds the modules that share programs: the wing-rock branch, sweep, jump and orbit
# programs in one; the small fields of the generic tests, then the wing-rock derivative programs
# (fold and Hopf systems, fold curves, tuning) in the other, which by then loads the branch
# program the first group has compiled from the persistent cache and the program store
# (`.jax_cache/`), and then the fields of the phase conditions and multiple shooting; the
# textbook zoo (a program of its own) ends the first group (placed to balance the two groups'
# measured times: CHANGELOG.md). Within a worker, programs are shared through JAX's
# in-memory caches. A module in neither group is a unit of its own, which xdist hands out at
# the start with the groups (each worker is given two units when there are enough).
GROUPS = {
    "branches": (
        "test_wing_rock",
        "test_sweep",
        "test_distributed",
        "test_stability_loss",
        "test_reproduce",
        "test_cli",
        "test_program_store",
        "test_continuation",
        "test_readme",
        "test_notebooks",
        "test_interrupt",
        "test_output_paths",
        "test_value_ranges",
        "test_atomic_writes",
        "test_cache_corruption",
        "test_textbook_zoo",
    ),
    "fields-then-derivatives": (
        "test_normal_forms",
        "test_field_continuation",
        "test_field_errors",
        "test_equilibrium_branch",
        "test_find_hopf",
        "test_generic_gradients",
        "test_sweep_batching",
        "test_api_failures",
        "test_shooting",
        "test_sensitivity",
        "test_fold_curve",
        "test_tuning",
        "test_notebook_03",
        "test_phase_conditions",
        "test_unstable_cycles",
    ),
}
MODULE_ORDER = GROUPS["branches"] + GROUPS["fields-then-derivatives"]


def pytest_collection_modifyitems(session, config, items):
    def module(item):
        return item.module.__name__.rsplit(".", 1)[-1]

    def rank(item):
        name = module(item)
        return MODULE_ORDER.index(name) if name in MODULE_ORDER else len(MODULE_ORDER)

    group_of = {name: group for group, names in GROUPS.items() for name in names}
    for item in items:
        item.add_marker(pytest.mark.xdist_group(group_of.get(module(item), module(item))))
    items.sort(key=rank)  # stable: the order inside a module is kept
