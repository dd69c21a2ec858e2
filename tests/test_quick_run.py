"""The developers' quick run, ``pytest -m "not slow"``, still reaches every module of the package.

A static scan (no JAX): a test module counts when at least one of its tests is not marked
``slow``; the package modules it names (imports, ``wr.<public name>``, dotted names in strings,
the commands of command lines in a module that uses :mod:`wingrock_jax.cli`) and everything
those import when they load must cover the package. The package loads its public names on first
use, so the closure is not everything.
"""

import ast
import functools
from pathlib import Path

import pytest

import wingrock_jax
import wingrock_jax.wingrock
from wingrock_jax._lazy import exports

PACKAGE = Path(wingrock_jax.__file__).resolve().parent
TESTS = Path(__file__).resolve().parent


def package_modules() -> set[str]:
    """Every module of the package, dotted below it: ``{"cli", "commands.branch", ...}``."""
    names = set()
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if parts:
            names.add(".".join(parts))
    return names


def resolve(name: str, modules: set[str]) -> str | None:
    """The longest package module that a dotted name below the package starts with."""
    parts = name.split(".")
    for end in range(len(parts), 0, -1):
        if ".".join(parts[:end]) in modules:
            return ".".join(parts[:end])
    return None


def loaded_with(module: str, modules: set[str]) -> set[str]:
    """The package modules that a module imports at its top level (run when it is loaded)."""
    path = PACKAGE / (module.replace(".", "/") + ".py")
    if not path.exists():
        path = PACKAGE / module.replace(".", "/") / "__init__.py"
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package.split(".") if package else []
            base = base[: len(base) - (node.level - 1)] if node.level > 1 else base
            stem = ".".join([*base, *([node.module] if node.module else [])])
            for alias in node.names:
                hit = resolve(f"{stem}.{alias.name}".strip("."), modules) or resolve(stem, modules)
                if hit:
                    found.add(hit)
        elif isinstance(node, ast.ImportFrom | ast.Import):
            targets = [node.module] if isinstance(node, ast.ImportFrom) else [a.name for a in node.names]
            extra = [f"{node.module}.{a.name}" for a in node.names] if isinstance(node, ast.ImportFrom) else []
            for target in [*targets, *extra]:
                if target and target.startswith("wingrock_jax."):
                    hit = resolve(target.removeprefix("wingrock_jax."), modules)
                    if hit:
                        found.add(hit)
    return found


def is_slow(decorators) -> bool:
    return any("mark.slow" in ast.unparse(d) for d in decorators)


def named_by(tree: ast.Module, modules: set[str]) -> set[str]:
    """The package modules a test module names directly."""
    homes = {  # a namespace -> {public name: its defining module, dotted}
        namespace.__name__: exports(namespace.__name__, namespace.__file__)
        for namespace in (wingrock_jax, wingrock_jax.wingrock)
    }
    commands = {m.removeprefix("commands.").rstrip("_"): m for m in modules if m.startswith("commands.")}
    cli = "wingrock_jax.cli" in ast.unparse(tree)
    found = set()
    for node in ast.walk(tree):
        dotted = []
        if isinstance(node, ast.Import):
            dotted = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("wingrock_jax"):
            dotted = [node.module, *(f"{node.module}.{a.name}" for a in node.names)]
            dotted += [homes[node.module][a.name] for a in node.names if a.name in homes.get(node.module, {})]
        elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "wr":
            if node.attr in homes["wingrock_jax"]:
                dotted = [homes["wingrock_jax"][node.attr]]
            dotted.append(f"wingrock_jax.{node.attr}")
        elif isinstance(node, ast.Attribute):
            dotted = [ast.unparse(node)]
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            dotted = [node.value]  # a monkeypatch target, a module run with -m
        elif isinstance(node, ast.List | ast.Tuple) and node.elts and cli and isinstance(node.elts[0], ast.Constant):
            if node.elts[0].value in commands:  # a command line: ["tune", "--omega-start", ...]
                found.add(commands[node.elts[0].value])
        for name in dotted:
            if name.startswith("wingrock_jax."):
                hit = resolve(name.removeprefix("wingrock_jax."), modules)
                if hit:
                    found.add(hit)
    return found


@functools.cache
def quick_run_reaches() -> set[str]:
    modules = package_modules()
    reached = set()
    for path in sorted(TESTS.glob("test_*.py")):
        tree = ast.parse(path.read_text())
        module_slow = any(
            isinstance(node, ast.Assign)
            and any(getattr(t, "id", "") == "pytestmark" for t in node.targets)
            and "mark.slow" in ast.unparse(node.value)
            for node in tree.body
        )
        tests = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name.startswith("test_")]
        if module_slow or all(is_slow(t.decorator_list) for t in tests):
            continue
        reached |= named_by(tree, modules)
    todo = list(reached)
    while todo:
        for hit in loaded_with(todo.pop(), modules) - reached:
            reached.add(hit)
            todo.append(hit)
    return reached


def test_the_scan_follows_imports_and_names():
    modules = package_modules()
    assert {"cli", "commands.branch", "wingrock.branch_program", "wingrock.models"} <= modules
    assert "wingrock.models" in loaded_with("wingrock.problem", modules)
    tree = ast.parse("import wingrock_jax as wr\nwr.newton\nfrom wingrock_jax.cli import main\nmain(['hopf'])")
    assert named_by(tree, modules) == {"roots", "cli", "commands.hopf"}


@pytest.mark.parametrize("module", sorted(package_modules()))
def test_every_module_is_reached_by_a_test_that_is_not_slow(module):
    assert module in quick_run_reaches(), f"only slow tests reach wingrock_jax.{module}: give it a quick test"


def test_only_the_first_group_compiles_the_wing_rock_branches_in_the_quick_run():
    """A quick test of the second xdist group that reads a wing-rock branch fixture would compile
    the branch program on both workers at once: in the whole suite the first group has stored it
    by then, in the quick run it has not."""
    from .conftest import GROUPS

    branches = {"nominal_branch", "branch_omega_45", "branch_omega_42", "lateral_branch"}
    readers = []
    for name in GROUPS["fields-then-derivatives"]:
        tree = ast.parse((TESTS / f"{name}.py").read_text())
        args = {n.name: {a.arg for a in n.args.args} for n in tree.body if isinstance(n, ast.FunctionDef)}

        def reads(function, seen=()):
            own = args.get(function, set())
            return bool(own & branches) or any(reads(a, (*seen, a)) for a in own - set(seen) if a in args)

        for node in tree.body:
            if isinstance(node, ast.FunctionDef) and node.name.startswith("test_"):
                if not is_slow(node.decorator_list) and reads(node.name):
                    readers.append(f"{name}::{node.name}")
    assert readers == [], f"quick tests of the second group that read a wing-rock branch (mark them slow): {readers}"
