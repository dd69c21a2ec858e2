"""The documentation site: it builds strictly, documents every exported name, opens in a browser,
and neither the pages nor the package's docstrings and comments record history.

The site is built once per session into a temporary folder (``mkdocs build --strict``: a broken
link, a missing reference or a docstring mkdocstrings cannot read fails it; the notebooks are
rendered with their stored outputs, not executed). Headless Chromium (Debian's ``chromium``)
then opens three pages as a reader would; each screenshot must show more than a blank page, and
the page's DOM its heading. The code blocks of the pages are run by ``tests/test_readme.py``.
"""

import ast
import dataclasses
import enum
import inspect
import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

import wingrock_jax
import wingrock_jax.wingrock

ROOT = Path(__file__).resolve().parent.parent
API_PAGE = ROOT / "docs" / "reference" / "api.md"
DIRECTIVE = re.compile(r"^::: (wingrock_jax(?:\.wingrock)?)\.(\w+)$", re.M)  # (namespace, name)
NAMESPACES = (wingrock_jax, wingrock_jax.wingrock)
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
    "--window-size=1280,900",
]
# (page, its heading): the home page, one how-to page, the API page
PAGES = [
    ("index.html", "wingrock-jax"),
    ("how-to/sweep/index.html", "A detuning sweep, on every core and across machines"),
    ("reference/api/index.html", "API reference"),
]
# History in prose: a date stamp, a machine-load figure, a tracker issue number.
HISTORY = re.compile(
    r"\b20\d\d-[01]\d-[0-3]\d\b"
    r"|\bload(?: average)?(?: of)? \d"
    r"|\b[Ii]ssues? #?\d+\b"
    r"|(?<![\w&])#\d{1,4}\b"
)


@pytest.fixture(scope="session")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1", PYTHONPATH=os.environ.get("PYTHONPATH", str(ROOT)))
    build = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert build.returncode == 0, build.stderr[-4000:]
    return out


@pytest.mark.slow
def test_site_builds_strictly_with_every_page(site):
    for page in ["index.html", "getting-started/index.html", "tutorials/02_your_own_model/index.html"]:
        assert (site / page).stat().st_size > 1000, page
    for page, _ in PAGES:
        assert (site / page).exists(), page
    tutorial = (site / "tutorials/02_your_own_model/index.html").read_text()
    assert "77 points, mu in [-0.250, 0.300], end: parameter bound reached" in tutorial  # a stored output
    cli = (site / "reference/cli/index.html").read_text()
    assert cli.count("usage: wingrock") >= 8  # every command's generated --help


def test_api_page_documents_exactly_the_exported_names_each_where_it_is_imported_from():
    text = API_PAGE.read_text()
    documented = DIRECTIVE.findall(text)
    assert len(documented) == len(set(documented))
    assert len(documented) == text.count("\n::: ")  # no entry the pattern misses
    exported = [(ns.__name__, name) for ns in NAMESPACES for name in ns.__all__]
    assert sorted(documented) == sorted(exported)
    core, aircraft = text.split("## The aircraft layer")
    assert {ns for ns, _ in DIRECTIVE.findall(core)} == {"wingrock_jax"}
    assert {ns for ns, _ in DIRECTIVE.findall(aircraft)} == {"wingrock_jax.wingrock"}
    for namespace, name in documented:  # `from <namespace> import <name>`, as a reader writes it
        scope = {}
        exec(f"from {namespace} import {name}", scope)
        assert scope[name] is getattr(sys.modules[namespace], name)


@pytest.mark.slow
def test_api_page_renders_every_documented_name_from_its_docstring(site):
    html = (site / "reference/api/index.html").read_text()
    for namespace, name in DIRECTIVE.findall(API_PAGE.read_text()):
        assert f'id="{namespace}.{name}"' in html, name


def returns_a_value(function) -> bool:
    """Whether ``function``'s own body (not a nested function's) returns or yields a value."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(function)))
    stack, found = list(ast.iter_child_nodes(tree.body[0])), False
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
            continue
        found |= isinstance(node, (ast.Yield, ast.YieldFrom))
        found |= isinstance(node, ast.Return) and not (
            node.value is None or (isinstance(node.value, ast.Constant) and node.value.value is None)
        )
        stack.extend(ast.iter_child_nodes(node))
    return found


def docstring_form_faults(name: str, obj) -> list[str]:
    """What the docstring of ``obj`` (a function, method or class rendered on the API page) lacks:
    ``**Arguments:**`` when it takes arguments (a result class may list its fields as
    ``**Attributes:**`` instead), ``**Returns:**`` when a function returns a value. Public methods
    of a class are checked too; properties read as attributes and are not."""
    doc = inspect.getdoc(obj) or ""
    if not doc:
        return [f"{name}: no docstring"]
    faults = []
    if inspect.isclass(obj):
        if issubclass(obj, (enum.Enum, Exception)):
            fields = []
        else:
            fields = [f.name for f in dataclasses.fields(obj)] if dataclasses.is_dataclass(obj) else []
        if fields and "**Arguments:**" not in doc and "**Attributes:**" not in doc:
            faults.append(f"{name}: no **Arguments:** (or **Attributes:**) for {fields}")
        for member, value in vars(obj).items():
            if member.startswith("_") or isinstance(value, property):
                continue
            function = value.__func__ if isinstance(value, (classmethod, staticmethod)) else value
            if inspect.isfunction(function):
                faults += docstring_form_faults(f"{name}.{member}", function)
        return faults
    if not callable(obj):
        return []  # a constant (MODELS): its docstring says what it holds
    function = inspect.unwrap(obj)
    params = [p for p in inspect.signature(function).parameters if p not in ("self", "cls")]
    if params and "**Arguments:**" not in doc:
        faults.append(f"{name}: no **Arguments:** for {params}")
    if returns_a_value(function) and "**Returns:**" not in doc:
        faults.append(f"{name}: no **Returns:**")
    return faults


def test_docstring_form_check_finds_what_it_should():
    def documented(x, y):
        """Sum.

        **Arguments:**
        - `x`, `y`: numbers.

        **Returns:** their sum."""
        return x + y

    def silent(x):
        """Nothing to say."""

        def inner():
            return x

        inner()

    def returning(x):
        """Half of it."""
        return x / 2

    assert docstring_form_faults("documented", documented) == []
    assert docstring_form_faults("silent", silent) == ["silent: no **Arguments:** for ['x']"]
    assert docstring_form_faults("returning", returning) == [
        "returning: no **Arguments:** for ['x']",
        "returning: no **Returns:**",
    ]


def test_every_rendered_docstring_has_arguments_and_returns():
    faults = []
    for namespace, name in DIRECTIVE.findall(API_PAGE.read_text()):
        faults += docstring_form_faults(f"{namespace}.{name}", getattr(sys.modules[namespace], name))
    assert faults == []


def test_recorded_results_are_their_json_rendered():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import record
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    results = sorted(record.RESULTS.glob("*.json"))
    assert len(results) >= 5
    for path in results:
        rec = json.loads(path.read_text())
        assert {"benchmark", "command", "date", "machine", "versions", "tables"} <= set(rec), path.name
        assert re.match(r"20\d\d-\d\d-\d\d", rec["date"]) and rec["versions"].get("jax"), path.name
        assert path.with_suffix(".md").read_text() == record.render(rec), (
            f"run python benchmarks/record.py ({path.name})"
        )
    docs = (ROOT / "docs" / "explanation" / "benchmarks.md").read_text()
    for path in results:
        assert f'--8<-- "{path.with_suffix(".md").name}"' in docs, path.name


def history_lines() -> list[str]:
    files = [ROOT / "README.md", *(ROOT / "docs").rglob("*.md"), *(ROOT / "wingrock_jax").rglob("*.py")]
    found = []
    for path in files:
        for number, line in enumerate(path.read_text().splitlines(), 1):
            if HISTORY.search(line):
                found.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    return found


def test_history_pattern_finds_what_it_should():
    for line in ["measured 2026-12-15", "at load 3.5", "load average 1.3", "issue 15: at", "see #12"]:
        assert HISTORY.search(line), line
    for line in ["Eq. (1), 1996", "x[0] ** 2", "the load of the batch", "Table 2"]:
        assert not HISTORY.search(line), line


def test_no_dates_loads_or_issue_numbers_in_the_docs_or_the_package():
    assert history_lines() == []


def chromium(*args, user_data_dir: Path, timeout: int = 120) -> subprocess.CompletedProcess:
    exe = shutil.which("chromium")
    assert exe, "Debian's chromium is needed (.ci/run installs it)"
    return subprocess.run(
        [exe, *CHROMIUM_FLAGS, f"--user-data-dir={user_data_dir}", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.mark.slow
@pytest.mark.parametrize("page,heading", PAGES, ids=[p for p, _ in PAGES])
def test_page_opens_in_chromium_with_its_heading(page, heading, site, tmp_path):
    url = (site / page).as_uri()
    png = tmp_path / "page.png"
    shot = chromium(f"--screenshot={png}", url, user_data_dir=tmp_path / "profile-shot")
    assert png.exists(), shot.stderr[-2000:]
    pixels = matplotlib.image.imread(png)[..., :3]
    assert pixels.shape[:2] == (900, 1280)
    assert pixels.std() > 0.05  # not a blank page
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 50  # text and a header, not a flat fill
    dom = chromium("--dump-dom", url, user_data_dir=tmp_path / "profile-dom").stdout
    h1 = re.search(r"<h1[^>]*>(.*?)</h1>", dom, re.S)
    assert h1, dom[:2000]
    assert re.sub(r"<[^>]+>", "", h1.group(1)).strip().rstrip("¶") == heading  # ¶: the heading's permalink


def test_a_benchmark_records_its_result_with_machine_date_and_versions(tmp_path, monkeypatch):
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import record
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    monkeypatch.setattr(record, "RESULTS", tmp_path)
    table = {"title": "t", "columns": ["B", "ratio |x|"], "rows": [[1, 0.25], [16, None]]}
    path = record.write("probe", [table], ["a note"], command="python benchmarks/probe.py")
    rec = json.loads(path.read_text())
    assert rec["machine"]["cores"] == os.cpu_count() and rec["versions"]["jax"]
    assert re.fullmatch(r"20\d\d-\d\d-\d\dT\d\d:\d\d:\d\dZ", rec["date"])
    md = (tmp_path / "probe.md").read_text()
    assert "| B | ratio \\|x\\| |" in md and "| 1 | 0.25 |" in md and "| 16 |  |" in md and "- a note" in md
