"""The public names: listed once, in each namespace's ``if TYPE_CHECKING:`` block, where type
checkers read them; loaded on first use at run time; each name in one namespace only, the
aircraft's in :mod:`wingrock_jax.wingrock`; no module named like a public name; and the examples
of the README, the docs and the notebooks import only public names, each from its namespace.
Nothing here compiles."""

import ast
import json
import pkgutil
import re
import subprocess
import sys
from pathlib import Path

import pytest

import wingrock_jax
import wingrock_jax.wingrock
from wingrock_jax._lazy import exports

from .fakes import child_env

ROOT = Path(__file__).resolve().parent.parent
NAMESPACES = (wingrock_jax, wingrock_jax.wingrock)


def table(namespace) -> dict[str, str]:
    return exports(namespace.__name__, namespace.__file__)


def type_checking_imports(namespace) -> list[tuple[str, str, str | None]]:
    """``(module, name, asname)`` of every import in the namespace's ``if TYPE_CHECKING:`` block,
    read by ``ast`` as a type checker reads it."""
    tree = ast.parse(Path(namespace.__file__).read_text())
    block = next(n for n in tree.body if isinstance(n, ast.If) and ast.unparse(n.test) == "TYPE_CHECKING")
    return [(node.module, a.name, a.asname) for node in block.body for a in node.names]


@pytest.mark.parametrize("namespace", NAMESPACES, ids=lambda ns: ns.__name__)
def test_all_and_dir_are_the_type_checking_imports(namespace):
    imports = type_checking_imports(namespace)
    assert all(asname == name for _, name, asname in imports)  # `name as name`: re-exported
    names = sorted(name for _, name, _ in imports)
    assert len(names) == len(set(names))
    assert namespace.__all__ == names
    assert dir(namespace) == names
    scope = {}
    exec(f"from {namespace.__name__} import *", scope)
    assert sorted(k for k in scope if k != "__builtins__") == names


@pytest.mark.parametrize("namespace", NAMESPACES, ids=lambda ns: ns.__name__)
def test_each_name_loads_from_the_module_that_defines_it(namespace):
    for name, module in table(namespace).items():
        value = getattr(namespace, name)
        assert value is getattr(sys.modules[module], name), name
        defined_in = getattr(value, "__module__", None)
        if defined_in is not None and defined_in.startswith("wingrock_jax"):
            # the block names the defining module or the package holding it, not a re-export
            assert defined_in == module or defined_in.startswith(f"{module}."), name


def test_each_name_has_one_home_and_the_aircraft_names_are_not_at_the_top():
    core, aircraft = (set(ns.__all__) for ns in NAMESPACES)
    assert not core & aircraft
    for name in ["sweep", "tune", "minimize", "grid", "reproduce", "default_options", "wing_rock_branch", "MODELS"]:
        assert name in aircraft and not hasattr(wingrock_jax, name), name
    with pytest.raises(AttributeError, match="module 'wingrock_jax' has no attribute 'sweep'"):
        wingrock_jax.sweep  # noqa: B018
    assert {m for m in table(wingrock_jax).values() if m.startswith("wingrock_jax.wingrock")} == set()
    assert all(m.startswith("wingrock_jax.wingrock.") for m in table(wingrock_jax.wingrock).values())


@pytest.mark.parametrize("namespace", NAMESPACES, ids=lambda ns: ns.__name__)
def test_no_module_is_named_like_a_public_name(namespace):
    """The import system binds a loaded submodule to its package's attribute of the same name:
    a module named like a public function would replace the function."""
    submodules = {m.name for m in pkgutil.iter_modules(namespace.__path__)}
    assert not submodules & set(namespace.__all__)
    for name in namespace.__all__:  # each loaded (the submodules with it): still the public object
        assert getattr(namespace, name) is getattr(sys.modules[table(namespace)[name]], name)


def test_a_submodule_is_still_an_attribute_and_a_missing_name_says_so():
    assert wingrock_jax.wingrock.models is sys.modules["wingrock_jax.wingrock.models"]
    with pytest.raises(AttributeError, match="module 'wingrock_jax.wingrock' has no attribute 'nonexistent'"):
        wingrock_jax.wingrock.nonexistent  # noqa: B018
    assert not hasattr(wingrock_jax, "__wrapped__")  # as inspect.unwrap asks


def test_importing_the_namespaces_and_listing_their_names_waits_for_no_jax():
    probe = (
        "import json, sys, wingrock_jax, wingrock_jax.wingrock\n"
        "names = [len(wingrock_jax.__all__), len(dir(wingrock_jax.wingrock))]\n"
        "before = 'jax' in sys.modules\n"
        "wingrock_jax.newton\n"
        "print(json.dumps([names, before, 'jax' in sys.modules]))"
    )
    run = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=child_env(), timeout=120)
    assert run.returncode == 0, run.stderr
    names, before, after = json.loads(run.stdout)
    assert names == [len(wingrock_jax.__all__), len(wingrock_jax.wingrock.__all__)]
    assert (before, after) == (False, True)


def test_a_block_that_is_not_plain_imports_is_refused(tmp_path):
    init = tmp_path / "__init__.py"
    init.write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .x import y as z\n")
    with pytest.raises(ImportError, match=r"__init__.py:3: the TYPE_CHECKING block holds only"):
        exports("pkg", str(init))
    init.write_text("x = 1\n")
    with pytest.raises(ImportError, match="must be listed in one `if TYPE_CHECKING:` block"):
        exports("pkg", str(init))
    init.write_text("if TYPE_CHECKING:\n    from .x import y as y, w as w\n    from .v import u as u\n")
    assert exports("pkg", str(init)) == {"y": "pkg.x", "w": "pkg.x", "u": "pkg.v"}


# --------------------------------------------------------------------------- the examples

FENCE = re.compile(r"^```python\n(.*?)^```", re.M | re.S)


def example_sources() -> list[tuple[str, str]]:
    """``(where, code)`` of every Python block of the README and the docs pages, and of every
    code cell of the notebooks (IPython's ``%`` lines dropped)."""
    found = []
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]:
        for number, block in enumerate(FENCE.findall(page.read_text()), 1):
            found.append((f"{page.relative_to(ROOT)} block {number}", block))
    for notebook in sorted((ROOT / "notebooks").glob("*.ipynb")):
        cells = json.loads(notebook.read_text())["cells"]
        for number, cell in enumerate((c for c in cells if c["cell_type"] == "code"), 1):
            source = "".join(cell["source"])
            code = "\n".join(line for line in source.splitlines() if not line.startswith("%"))
            found.append((f"{notebook.relative_to(ROOT)} cell {number}", code))
    return found


def surface_faults(where: str, code: str) -> list[str]:
    """Where ``code`` reaches past the public surface: a name imported from a namespace that
    does not export it (a submodule is fine), a public name imported from a module other than
    its namespace, ``wr.X`` for an ``X`` that ``wingrock_jax`` neither exports nor holds as a
    submodule."""
    homes = {ns.__name__: set(ns.__all__) for ns in NAMESPACES}
    public = set().union(*homes.values())
    faults = []
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("wingrock_jax"):
            for alias in node.names:
                if node.module in homes:
                    is_module = (ROOT / node.module.replace(".", "/") / alias.name).exists() or (
                        ROOT / node.module.replace(".", "/") / f"{alias.name}.py"
                    ).exists()
                    if alias.name not in homes[node.module] and not is_module:
                        faults.append(f"{where}: {alias.name} is not exported by {node.module}")
                elif alias.name in public:
                    faults.append(f"{where}: {alias.name} imported from {node.module}, not its namespace")
        elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "wr":
            is_module = (ROOT / "wingrock_jax" / node.attr).is_dir() or (
                ROOT / "wingrock_jax" / f"{node.attr}.py"
            ).exists()
            if node.attr not in homes["wingrock_jax"] and not is_module:
                faults.append(f"{where}: wr.{node.attr} is not exported by wingrock_jax")
    return faults


def test_the_surface_check_finds_what_it_should():
    assert surface_faults("x", "import wingrock_jax as wr\nwr.find_hopf\nwr.wingrock\nwr.plotting") == []
    assert surface_faults("x", "from wingrock_jax.wingrock import sweep, figures") == []
    assert surface_faults("x", "import wingrock_jax as wr\nwr.sweep") == ["x: wr.sweep is not exported by wingrock_jax"]
    assert surface_faults("x", "from wingrock_jax import wing_rock_branch") == [
        "x: wing_rock_branch is not exported by wingrock_jax"
    ]
    assert surface_faults("x", "from wingrock_jax.wingrock.tuning import tune") == [
        "x: tune imported from wingrock_jax.wingrock.tuning, not its namespace"
    ]


def test_the_examples_use_only_public_names_each_from_its_namespace():
    examples = example_sources()
    assert len(examples) > 40  # README, every docs page and the three notebooks were read
    faults = [f for where, code in examples for f in surface_faults(where, code)]
    assert faults == []
