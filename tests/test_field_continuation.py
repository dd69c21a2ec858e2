"""``wingrock continue`` and the generic pipeline on a user's field (tests/user_fields.py).

One compiled program serves the module: a sweep over a (fold of cycles or none) and c (an
equilibrium at the origin or one that moves with the parameter), checked against closed forms.
"""

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wingrock_jax import schemas
from wingrock_jax.cli import main
from wingrock_jax.commands.continue_ import POINT_COLUMNS
from wingrock_jax.commands.continue_restart import find_label

from .fakes import child_env, wingrock_child

FIELDS = Path(__file__).with_name("user_fields.py")
A_VALUES = (0.5, 1.0, -0.5)
C_VALUES = (0.0, 0.5)
B = -0.5  # period 2π/(1 + bρ) grows along the branch
MAX_PERIOD = 10.0


@pytest.fixture(scope="module")
def swept_files(tmp_path_factory):
    """The sweep's JSON and CSV files, written by one run (with the bifurcation diagram)."""
    folder = tmp_path_factory.mktemp("continue")
    out, table = folder / "sweep.json", folder / "points.csv"
    argv = _swept_argv(out, "--csv", str(table), "--plot", str(folder / "diagram.png"))
    assert main(argv) == 0
    assert (folder / "diagram.png").stat().st_size > 10_000  # the bifurcation diagram, drawn
    return out, table


@pytest.fixture(scope="module")
def swept(swept_files):
    out, _ = swept_files
    return json.loads(out.read_text(), parse_constant=lambda c: pytest.fail(f"non-finite {c} in the JSON"))


@pytest.mark.slow
def test_sweep_json_validates_against_its_schema(swept):
    """--sweep: the same member records as a single run, under ``members`` alone."""
    schemas.validator("continue").validate(swept)
    assert "periodic" not in swept and len(swept["members"]) == len(A_VALUES) * len(C_VALUES)


@pytest.mark.slow
def test_csv_holds_every_point_of_the_json(swept, swept_files):
    """One row per point of every cycle branch, in the JSON's values (floats to the last bit)."""
    _, table = swept_files
    rows = list(csv.DictReader(table.open()))
    assert list(rows[0]) == ["member", "p_b", "p_a", "p_c", "branch", "from_hopf", *POINT_COLUMNS]
    expected = [
        (m, k, point)
        for m, member in enumerate(swept["members"])
        for k, branch in enumerate(member["periodic"])
        for point in branch["points"]
    ]
    assert len(rows) == len(expected) > 0
    for row, (m, k, point) in zip(rows, expected):
        params = swept["members"][m]["params"]
        assert (int(row["member"]), int(row["branch"]), int(row["from_hopf"])) == (m, k, 0)
        assert [float(row[f"p_{name}"]) for name in ("a", "b", "c")] == [params[n] for n in ("a", "b", "c")]
        assert int(row["stable"]) == point["stable"]
        for key in ("param", "period", "max_abs_multiplier", "amplitude"):
            assert float(row[key]) == point[key]


@pytest.mark.slow
def test_sweep_members_grid_and_hopf(swept):
    members = swept["members"]
    assert swept["parameter"] == "mu"
    assert [(m["params"]["a"], m["params"]["c"]) for m in members] == [(a, c) for a in A_VALUES for c in C_VALUES]
    for m in members:
        a, c = m["params"]["a"], m["params"]["c"]
        (hopf,) = m["hopf"]  # the equilibrium moves with mu for c != 0: found on its branch all the same
        assert hopf["param"] == pytest.approx(0.0, abs=1e-10)
        assert hopf["x"] == pytest.approx([c, 0.0], abs=1e-10)
        assert hopf["frequency"] == pytest.approx(1.0, rel=1e-10)
        assert hopf["lyapunov_coefficient"] == pytest.approx(2 * a, rel=1e-8)
        assert hopf["criticality"] == ("subcritical" if a > 0 else "supercritical")
        assert m["equilibrium"]["termination"] == "parameter bound reached"


@pytest.mark.slow
def test_fold_of_cycles_at_minus_a_squared_over_four(swept):
    for m in swept["members"]:
        a = m["params"]["a"]
        (branch,) = m["periodic"]
        folds = [sp for sp in branch["special_points"] if sp["kind"] == "fold"]
        others = [sp for sp in branch["special_points"] if sp["kind"] != "fold"]
        assert others == []  # a planar field has no period doubling or torus
        if a < 0:
            assert folds == []
            continue
        (fold,) = folds
        assert fold["status"] == "converged"
        assert fold["param"] == pytest.approx(-a * a / 4, abs=1e-8)
        assert fold["period"] == pytest.approx(2 * math.pi / (1 + B * a / 2), rel=1e-8)


@pytest.mark.slow
def test_cycle_points_stability_and_termination(swept):
    for m in swept["members"]:
        a = m["params"]["a"]
        (branch,) = m["periodic"]
        points = branch["points"]
        mu = np.array([p["param"] for p in points])
        period = np.array([p["period"] for p in points])
        stable = np.array([p["stable"] for p in points])
        # Floquet: the nontrivial multiplier is exp(T·∂(r g)/∂r) = exp(2Tρ(a − 2ρ)), ρ from the period.
        rho = (2 * math.pi / period - 1) / B
        expected = np.exp(2 * period * rho * (a - 2 * rho))
        assert np.array([p["max_abs_multiplier"] for p in points]) == pytest.approx(expected, rel=1e-6, abs=1e-9)
        assert mu == pytest.approx(rho**2 - a * rho, abs=1e-8)  # every cycle on g(ρ, μ) = 0
        clear = np.abs(a - 2 * rho) > 1e-6  # away from the fold, where the multiplier is 1
        assert np.array_equal(stable[clear], (2 * rho > a)[clear])
        if a > 0:
            # the bound hit exactly, as λ's are: the last cycle has the period MAX_PERIOD
            assert branch["termination"] == "period bound reached" and MAX_PERIOD > period[-2]
            assert period[-1] == pytest.approx(MAX_PERIOD, rel=1e-12)
        else:
            assert branch["termination"] == "parameter bound reached" and mu[-1] == pytest.approx(0.5, abs=1e-12)


PARAMS = ["--param", "a=1", "--param", "b=0", "--param", "c=0"]
BAUTIN = ["user_fields.py:moving_bautin", "--parameter", "mu", "--range=0:1"]


@pytest.mark.parametrize(
    "argv, words",
    [
        (["missing.py:f", "--parameter", "mu", "--range=0:1"], "no such file 'missing.py'"),
        (["user_fields.py:nothing", "--parameter", "mu", "--range=0:1"], "defines no function 'nothing'"),
        (
            ["user_fields.py:wrong_shape", "--parameter", "mu", "--range=0:1", "--x0", "0,0"],
            "returned shape (3,); it must return a real floating-point array of the state's shape (2,)",
        ),
        (["user_fields.py:with_numpy", "--parameter", "mu", "--range=0:1", "--x0", "1,1"], "cannot be traced by JAX"),
        (["user_fields.py:not_finite", "--parameter", "mu", "--range=0:1", "--x0", "1,1"], "non-finite"),
        ([*BAUTIN, "--param", "a=nan", "--param", "b=0", "--param", "c=0"], "--param a must be finite"),
        (["user_fields.py:moving_bautin", "--parameter", "mu", "--range=1:1", *PARAMS], "LO < HI"),
        ([*BAUTIN, *PARAMS, "--param", "d=1"], "unknown parameter 'd'"),
        (
            ["user_fields.py:moving_bautin", "--parameter", "nu", "--range=0:1", *PARAMS, "--param", "mu=0"],
            "unknown parameter 'nu'",
        ),
        ([*BAUTIN, "--param", "b=0", "--param", "c=0", "--sweep", "a=1,x"], "--sweep a must be a number"),
        ([*BAUTIN, *PARAMS, "--x0", "0,inf"], "--x0 must be finite"),
        ([*BAUTIN, *PARAMS, "--max-period", "-1"], "--max-period must be > 0"),
        ([*BAUTIN, *PARAMS, "--json", "/no/such/dir/x.json"], "does not exist"),
        ([*BAUTIN, "--param", "a=1", "--param", "c=0"], "reads p['b'], which is not given: add --param b=VALUE"),
    ],
)
def test_bad_input_one_line_exit_2(argv, words, capsys, monkeypatch):
    monkeypatch.chdir(FIELDS.parent)
    assert main(["continue", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("wingrock continue: error:") and words in err[0], err


def test_help_does_not_import_jax():
    code = (
        "import sys; from wingrock_jax.cli import main\n"
        "try: main(['continue', '--help'])\nexcept SystemExit as e: print(e.code, 'jax' in sys.modules)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.stdout.strip().endswith("0 False") and "--max-period" in proc.stdout and "example:" in proc.stdout


@pytest.mark.slow
def test_no_equilibrium_is_a_recorded_failure(swept, tmp_path, capsys):
    """Newton from far away fails (the same program: x0 is an argument): exit code 1, one line,
    and the JSON records why for every member."""
    out = tmp_path / "far.json"
    argv = [
        "continue",
        f"{FIELDS}:moving_bautin",
        "--parameter",
        "mu",
        "--range=-1:0.5",
        "--param",
        f"b={B}",
        "--sweep",
        "a=" + ",".join(map(str, A_VALUES)),
        "--sweep",
        "c=" + ",".join(map(str, C_VALUES)),
        "--x0",
        "1e6,1e6",
        "--json",
        str(out),
    ]
    assert main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert err == "wingrock continue: failed: no equilibrium converged from x0 = [1e+06, 1e+06] at mu = -1"
    for m in json.loads(out.read_text())["members"]:
        assert m["hopf"] == [] and m["periodic"] == []
        assert m["equilibrium"]["termination"].startswith("no equilibrium converged")


def test_python_api_refuses_bad_arguments():
    from wingrock_jax import field_pipeline, field_sweep

    from .user_fields import moving_bautin

    with pytest.raises(ValueError, match="lam_min < lam_max"):
        field_pipeline(moving_bautin, 2, "mu", 0.5, 0.5)
    pipeline = field_pipeline(moving_bautin, 2, "mu", -1.0, 0.5)
    with pytest.raises(ValueError, match="max_period must be > 0"):
        field_sweep(pipeline, [{"mu": 0.0, "a": 1.0, "b": 0.0, "c": 0.0}], np.zeros(2), max_period=0.0)
    with pytest.raises(ValueError, match="same keys"):
        field_sweep(pipeline, [{"mu": 0.0, "a": 1.0, "b": 0.0, "c": 0.0}, {"mu": 0.0, "a": 1.0}], np.zeros(2))


def test_probe_counts_unpacked_parameters_as_read():
    from wingrock_jax.commands.continue_ import probe_field

    from .user_fields import from_namedtuple

    assert probe_field(from_namedtuple, "from_namedtuple", None, {"mu": 0.1, "a": -1.0}).tolist() == [0.0, 0.0]


def test_a_field_file_is_imported_once_until_it_changes(tmp_path):
    """The same unchanged file gives the same function (so a second ``run`` in one process
    reuses the programs compiled for it); a changed one, even of the same size, is imported again."""
    from wingrock_jax.commands.continue_ import load_field

    file = tmp_path / "field.py"
    file.write_text("def f(x, p):\n    return 1\n")
    first = load_field(str(file), "f")
    assert load_field(str(file), "f") is first
    file.write_text("def f(x, p):\n    return 2\n")
    again = load_field(str(file), "f")
    assert again is not first and again(None, None) == 2


def _swept_argv(out, *extra):
    """The ``swept`` fixture's command line (the same compiled program), writing ``out``."""
    return [
        "continue",
        f"{FIELDS}:moving_bautin",
        "--parameter",
        "mu",
        "--range",  # a negative LO after a space
        "-1:0.5",
        "--param",
        f"b={B}",
        "--sweep",
        "a=" + ",".join(map(str, A_VALUES)),
        "--sweep",
        "c=" + ",".join(map(str, C_VALUES)),
        "--max-period",
        str(MAX_PERIOD),
        "--json",
        str(out),
        *extra,
    ]


class _Lowerings:
    """Counts the programs JAX lowers (traces and converts to MLIR): a jit cache hit lowers none."""

    def __init__(self):
        import jax.monitoring

        self.count = 0
        jax.monitoring.register_event_duration_secs_listener(self)

    def __call__(self, event, duration, **kwargs):
        if event == "/jax/core/compile/jaxpr_to_mlir_module_duration":
            self.count += 1


@pytest.mark.slow
def test_step_flags_are_runtime_values(swept, tmp_path, capsys):
    """--ds, --ds-min, --ds-max and --newton-tol change the run, not the program: nothing is
    lowered again, and the branches still meet their closed forms."""
    lowered = _Lowerings()
    out = tmp_path / "steps.json"
    steps = ["--ds", "0.004", "--ds-min", "1e-8", "--ds-max", "0.02", "--newton-tol", "1e-11"]
    assert main(_swept_argv(out, *steps)) == 0
    assert lowered.count == 0
    members = json.loads(out.read_text())["members"]
    assert swept["complete"] is True and swept["incomplete"] == [] and swept["no_cycles"] is None
    for m, old in zip(members, swept["members"]):
        a = m["params"]["a"]
        (branch,) = m["periodic"]
        assert len(branch["points"]) > len(old["periodic"][0]["points"])  # smaller steps: more points
        for sp in branch["special_points"]:
            assert sp["kind"] == "fold" and sp["param"] == pytest.approx(-a * a / 4, abs=1e-8)
        assert len(branch["special_points"]) == (1 if a > 0 else 0)


@pytest.mark.slow
def test_no_hopf_point_when_cycles_were_asked_for_exits_1(swept, tmp_path, capsys):
    """--max-period asks for cycles; over [−1, −0.5] there is no Hopf point (the same program: the
    range is a runtime value): exit 1, "no cycles: ..." on stderr, and the JSON says why."""
    out = tmp_path / "none.json"
    argv = _swept_argv(out)
    argv[argv.index("-1:0.5")] = "-1:-0.5"
    assert main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert err == (
        "wingrock continue: no cycles: no Hopf point in [-1, -0.5] (the equilibrium branch: parameter bound reached)"
    )
    record = json.loads(out.read_text())
    assert record["no_cycles"] == err.split("no cycles: ")[1]
    assert all(m["hopf"] == [] and m["periodic"] == [] for m in record["members"])
    assert record["complete"] is True  # every branch computed covered its range


@pytest.mark.slow
def test_max_points_says_how_many_and_which_flag_at_the_top_level(swept, tmp_path, capsys):
    """--max-points 12 ends every cycle branch early: its termination says how many points and
    which flag raises the limit, and the record's top level lists every incomplete branch."""
    out = tmp_path / "short.json"
    assert main(_swept_argv(out, "--max-points", "12")) == 0
    record = json.loads(out.read_text())
    assert record["complete"] is False and record["no_cycles"] is None
    ended = "maximum number of points reached (12 points used; raise --max-points)"
    assert record["incomplete"] == [
        {
            "member": m,
            "branch": "periodic",
            "index": 0,
            "param": rec["periodic"][0]["points"][-1]["param"],
            "termination": ended,
        }
        for m, rec in enumerate(record["members"])
    ]
    for m in record["members"]:
        (branch,) = m["periodic"]
        assert branch["termination"] == ended and len(branch["points"]) == 12


def _fold_label(doc: dict, a: float, c: float):
    """The label, member and branch record of the fold of the member (a, c) in a sweep's JSON."""
    for member in doc["members"]:
        if member["params"]["a"] == a and member["params"]["c"] == c:
            (record,) = member["periodic"]
            (fold,) = record["special_points"]
            return fold["label"], member, record
    raise AssertionError(f"no member a={a}, c={c}")


@pytest.mark.slow
def test_every_special_point_is_labelled_and_restartable(swept):
    """Labels run 1, 2, ... over the members' special points; each record holds its cycle's point
    x0 in the field's coordinates and the unit tangent there, and the inputs name the field."""
    labels = [sp["label"] for m in swept["members"] for r in m["periodic"] for sp in r["special_points"]]
    assert labels == list(range(1, len(labels) + 1)) and len(labels) == 4  # a > 0: one fold per member
    _, member, record = _fold_label(swept, 1.0, 0.5)
    fold = record["special_points"][0]
    mu = fold["param"]
    centre = np.array([0.5 * (1 + mu), 0.5 * mu**2])  # the equilibrium moves with μ (c = 0.5)
    assert np.linalg.norm(np.array(fold["x0"]) - centre) == pytest.approx(math.sqrt(0.5), rel=1e-8)  # r² = a/2
    assert len(fold["tangent"]) == 4 and np.all(np.isfinite(fold["tangent"])) and np.any(fold["tangent"])
    inputs = swept["inputs"]
    assert inputs["field"] == f"{FIELDS.resolve()}:moving_bautin" and inputs["range"] == [-1.0, 0.5]
    assert inputs["params"] == {"b": B} and inputs["sweep"] == {"a": list(A_VALUES), "c": list(C_VALUES)}
    assert inputs["max_period"] == MAX_PERIOD and inputs["steps"]["max_points"] == 300


def _in_a_fresh_process(argv: list[str]) -> None:
    """Run ``argv`` as a fresh process of this checkout (the suite's cache) and check it exits 0."""
    child = subprocess.run(argv, capture_output=True, text=True, env=child_env(), timeout=600)
    assert child.returncode == 0, child.stderr


def _restarted_in_a_fresh_process(source: str, out: Path, *flags) -> dict:
    """The document that ``wingrock continue --from SOURCE *flags --json OUT`` writes in a fresh
    process (which reads the saved run from disk), after checking that it exits 0 and that the
    document validates against its schema."""
    _in_a_fresh_process(wingrock_child("continue", "--from", source, *flags, "--json", str(out)))
    doc = json.loads(out.read_text())
    schemas.validator("continue").validate(doc)
    return doc


_RESTART_IN_A_FRESH_PROCESS = """
import json, sys
import wingrock_jax as wr
from wingrock_jax.commands.continue_ import field_store_key, load_field

fields, source, out, steps = sys.argv[1:]
pipeline = wr.field_pipeline(
    load_field(fields, "moving_bautin"), 2, "mu", -1.0, 1.0,
    options=wr.cycle_options(-1.0, 1.0, **json.loads(steps)),
    store_key=field_store_key(fields, "moving_bautin"),
)
loaded = wr.Branch.load(source)
wr.restart_cycles(pipeline, loaded, loaded.folds[0], max_period=40.0).save(out)
"""


def _pipeline(lam_max: float, steps: dict):
    """The pipeline of the ``swept`` fixture's field and steps over [-1, lam_max] (the same
    programs: the range and steps are runtime values)."""
    import wingrock_jax as wr
    from wingrock_jax.commands.continue_ import field_store_key, load_field

    return wr.field_pipeline(
        load_field(str(FIELDS), "moving_bautin"),
        2,
        "mu",
        -1.0,
        lam_max,
        options=wr.cycle_options(-1.0, lam_max, **steps),
        store_key=field_store_key(str(FIELDS), "moving_bautin"),
    )


@pytest.mark.slow
def test_restart_from_a_saved_fold_in_a_fresh_process_is_the_restart_in_memory(swept, swept_files, tmp_path):
    """From the fold of the member a = 1, c = 0.5 over a wider range and to a longer period:
    in memory from the ``field_sweep`` branch (:func:`wingrock_jax.restart_cycles`); in a fresh
    process from that branch saved and loaded (``Branch.save``/``Branch.load``); and by
    ``wingrock continue --from FILE.json:LABEL`` in a fresh process that reads the sweep's
    document. The three branches agree to 1e-12; the branch goes on from the fold (μ = −a²/4)
    the way it went, on the large cycles r² = (a + √(a² + 4μ))/2 of period 2π/(1 + b r²), to the
    new range's end."""
    import wingrock_jax as wr

    label, member, record = _fold_label(swept, 1.0, 0.5)
    inputs = swept["inputs"]
    members = [{**m["params"], "mu": -1.0} for m in swept["members"]]  # as the CLI's: the same program
    results = wr.field_sweep(_pipeline(0.5, inputs["steps"]), members, inputs["x0"], max_period=MAX_PERIOD)
    (branch,) = results[swept["members"].index(member)].branches
    np.testing.assert_array_equal(branch.lam, [p["param"] for p in record["points"]])  # Python's sweep is the CLI's
    assert branch.metadata["first_cycle"] == [record["first_cycle"]["amplitude"], record["first_cycle"]["period"]]
    again = wr.restart_cycles(_pipeline(1.0, inputs["steps"]), branch, branch.folds[0], max_period=40.0)
    assert (
        again.metadata["first_cycle"] == branch.metadata["first_cycle"]
    )  # a restart of it tests a return to the same cycle

    branch.save(tmp_path / "cycles")
    script = [sys.executable, "-c", _RESTART_IN_A_FRESH_PROCESS, str(FIELDS)]
    _in_a_fresh_process([*script, str(tmp_path / "cycles"), str(tmp_path / "again"), json.dumps(inputs["steps"])])
    loaded = wr.Branch.load(tmp_path / "again")
    for name in ("lam", "period", "x0", "peaks"):
        np.testing.assert_allclose(getattr(loaded, name), getattr(again, name), rtol=0, atol=1e-12, err_msg=name)
    assert loaded.termination == again.termination and loaded.metadata["first_cycle"] == again.metadata["first_cycle"]

    out, _ = swept_files
    doc = _restarted_in_a_fresh_process(
        f"{out}:{label}", tmp_path / "restart.json", "--range=-1:1", "--max-period", "40"
    )
    fold = record["special_points"][0]
    assert doc["restarted_from"] == {
        "file": f"{out}",
        "label": label,
        "branch": "periodic",
        **{k: fold[k] for k in ("kind", "param", "period")},
    }
    (restarted,) = doc["periodic"]
    assert restarted["termination"] == "parameter bound reached" and doc["complete"] is True
    assert restarted["first_cycle"] == record["first_cycle"]
    assert restarted["doublings"] == record["doublings"] + restarted["refinements"] == again.metadata["doublings"]
    points = restarted["points"]
    assert len(points) == len(again)
    np.testing.assert_allclose([p["param"] for p in points], again.lam, rtol=0, atol=1e-12)
    np.testing.assert_allclose([p["period"] for p in points], again.period, rtol=0, atol=1e-12)
    np.testing.assert_allclose([p["amplitude"] for p in points], again.peaks.max(axis=1), rtol=0, atol=1e-12)
    mu = again.lam
    assert mu[0] == pytest.approx(-0.25, abs=1e-9) and mu[-1] == pytest.approx(1.0, abs=1e-12)
    steps = np.diff(mu)
    assert steps[0] >= -1e-12 and np.all(
        steps[1:] > 0
    )  # on from the fold (its first step along it), onto the large cycles
    rho = (1.0 + np.sqrt(1.0 + 4.0 * mu)) / 2.0
    np.testing.assert_allclose(again.period, 2 * np.pi / (1.0 + B * rho), rtol=1e-8)
    assert doc["inputs"]["range"] == [-1.0, 1.0] and doc["inputs"]["params"] == member["params"]


def test_a_restart_needs_a_branch_that_says_where_it_came_from():
    """A branch without the metadata a restart reads (here: one of the wing-rock program) is
    refused in one line naming what is missing, before anything is computed."""
    import wingrock_jax as wr

    branch = wr.Branch(*([np.zeros(1)] * 7), [], "done", ("x", "y"), metadata={"hopf_equilibrium": [0.0, 0.0]})
    point = wr.SpecialPoint("fold", 0, 0.0, 1.0, np.zeros(2), np.zeros(2), "converged", z=np.zeros(4))
    with pytest.raises(
        ValueError, match="holds no 'params', 'first_cycle', 'doublings': restart a branch of field_sweep"
    ):
        wr.restart_cycles(None, branch, point)
    result = wr.FieldResult(
        {}, {"folds": [{"param": None, "x": None, "status": "not located", "tangent": None}]}, [], 0, []
    )
    with pytest.raises(ValueError, match=r"i must index a located fold of the equilibria, one of \[\], got 0"):
        result.fold_start(0)
    branch.metadata.update(params={}, first_cycle=[1.0, 1.0], doublings=0)
    with pytest.raises(ValueError, match=r"point \(fold at 0\) holds no z and tangent"):
        wr.restart_cycles(None, branch, point)


@pytest.mark.parametrize(
    "extra, words",
    [
        ([":7"], "has no special point labelled 7: its labels are 1 to 4"),
        ([":x"], "--from must be FILE.json:LABEL"),
        ([":1", "--param", "a=2"], "--from restarts the saved run's field and parameters: drop --param"),
        ([":1", "user_fields.py:moving_bautin"], "drop FILE.py:FUNC"),
        ([":1", "--range=1:0"], "LO < HI"),
    ],
)
@pytest.mark.slow
def test_a_bad_restart_is_one_line_exit_2(swept_files, extra, words, capsys):
    out, _ = swept_files
    target, *rest = extra
    argv = ["continue", *[a for a in rest if a.endswith(".py:moving_bautin")], "--from", f"{out}{target}"]
    argv += [a for a in rest if not a.endswith(".py:moving_bautin")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("wingrock continue: error:") and words in err[0], err


def test_a_restart_needs_a_continue_document(tmp_path, capsys):
    """A file that is not a ``wingrock continue --json`` document, or none at all, is refused in one line."""
    other = tmp_path / "other.json"
    other.write_text('{"alpha_deg": 14.3}')
    for path, words in ((other, "holds no 'inputs'"), (tmp_path / "none.json", "cannot read")):
        assert main(["continue", "--from", f"{path}:1"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], err
    assert main(["continue", "--parameter", "mu"]) == 2
    assert "FILE.py:FUNC, --range required" in capsys.readouterr().err


def test_a_label_is_found_in_any_member_and_branch():
    """Labels number the special points across members and branches; a label not there is None."""
    doc = {
        "members": [
            {"periodic": [{"special_points": [{"label": 1}]}, {"special_points": []}]},
            {"periodic": [{"special_points": [{"label": 2}, {"label": 3, "kind": "fold"}]}]},
        ]
    }
    assert find_label(doc, 3) == (1, 0, {"label": 3, "kind": "fold"})
    assert find_label(doc, 1)[:2] == (0, 0) and find_label(doc, 4) is None


FHN = ["user_fields.py:fitzhugh_nagumo", "--parameter", "I", "--range=-1:1", "--x0=-1.78,-0.89", "--max-points", "20"]


_FOLD_RESTART_IN_A_FRESH_PROCESS = """
import json, sys
from pathlib import Path
import wingrock_jax as wr
from wingrock_jax.commands.continue_ import field_store_key, load_field

fields, folder, inputs = sys.argv[1], Path(sys.argv[2]), json.loads(sys.argv[3])
pipeline = wr.field_pipeline(
    load_field(fields, "fitzhugh_nagumo"), 2, "I", -1.0, 1.0,
    options=wr.cycle_options(-1.0, 1.0, **inputs["steps"]),
    store_key=field_store_key(fields, "fitzhugh_nagumo"),
)
run = wr.FieldResult.load(folder / "run")
(again,) = wr.field_sweep(pipeline, [run.params], inputs["x0"], start=run.fold_start(1))
again.save(folder / "again")
"""


@pytest.mark.slow
def test_restart_from_a_saved_fold_of_the_equilibria_in_a_fresh_process_is_the_restart_in_memory(tmp_path, monkeypatch):
    """FitzHugh–Nagumo's S-curve of equilibria, folds labelled 1 and 2 (before any cycle's special
    point) and both Hopf points, at their closed forms. Restarted from label 2 by ``--from`` in a fresh process that
    reads the saved document, and in Python (:func:`field_sweep`'s ``start``): the equilibria go
    on from the fold the way they went, up the upper branch to the range's end, without finding
    the fold they start from again, and the Hopf point on it and its cycles are those of the
    restart in memory to 1e-12, the Hopf point at its closed form."""
    import wingrock_jax as wr
    from wingrock_jax.commands.continue_ import field_store_key

    from .user_fields import fitzhugh_nagumo

    monkeypatch.chdir(FIELDS.parent)
    saved = tmp_path / "fhn.json"
    assert main(["continue", *FHN, "--json", str(saved)]) == 0
    doc = json.loads(saved.read_text())
    schemas.validator("continue").validate(doc)
    first, second = doc["equilibrium"]["folds"]
    root = 1 / math.sqrt(2)
    assert [first["label"], second["label"]] == [1, 2]
    assert first["param"] == pytest.approx(root / 3, abs=1e-9) and second["param"] == pytest.approx(-root / 3, abs=1e-9)
    assert second["x"] == pytest.approx([root, root / 2], abs=1e-8) and abs(second["tangent"][-1]) < 1e-6
    # both Hopf points, the upper one 0.0033 past the fold, where its pair of eigenvalues is born
    # from two real ones already unstable (the real part of a complex pair, undefined before,
    # bracketed none of it: the Hopf test is defined everywhere, _equilibrium_branch.hopf_test)
    hopf_params = sorted(h["param"] for h in doc["hopf"])
    assert hopf_params == pytest.approx([-0.3 * math.sqrt(0.6), 0.3 * math.sqrt(0.6)], abs=1e-9)
    assert doc["hopf_not_located"] == 0
    cycle_labels = [sp["label"] for r in doc["periodic"] for sp in r["special_points"]]
    assert cycle_labels == list(range(3, 3 + len(cycle_labels)))
    # every point of the equilibria is one (f = 0), and their stability changes only across a
    # fold or a Hopf point: on each segment where it changes, one of them lies in between
    points = doc["equilibrium"]["points"]
    assert len(points) == doc["equilibrium"]["count"] and points[-1]["param"] == 1.0
    for p in points:
        assert np.max(np.abs(fitzhugh_nagumo(np.array(p["x"]), {"I": p["param"]}))) < 1e-9
    special = [f["param"] for f in doc["equilibrium"]["folds"]] + [h["param"] for h in doc["hopf"]]
    changes = [(a["param"], b["param"]) for a, b in zip(points, points[1:]) if a["stable"] != b["stable"]]
    assert len(changes) >= 2
    for ends in changes:
        assert any(min(ends) - 1e-9 <= s <= max(ends) + 1e-9 for s in special), ends

    pipeline = wr.field_pipeline(
        fitzhugh_nagumo,
        2,
        "I",
        -1.0,
        1.0,
        options=wr.cycle_options(-1.0, 1.0, **doc["inputs"]["steps"]),
        store_key=field_store_key(str(FIELDS), "fitzhugh_nagumo"),
    )
    start = (second["x"] + [second["param"]], second["tangent"])
    (in_memory,) = wr.field_sweep(pipeline, [{"I": -1.0}], np.zeros(2), start=start)
    # the run in Python, saved, loaded in a fresh process and restarted there from its fold
    (run,) = wr.field_sweep(pipeline, [{"I": -1.0}], doc["inputs"]["x0"])
    np.testing.assert_array_equal(run.fold_start(1)[0], start[0])  # Python's run is the CLI's
    run.save(tmp_path / "run")
    script = [sys.executable, "-c", _FOLD_RESTART_IN_A_FRESH_PROCESS, str(FIELDS)]
    _in_a_fresh_process([*script, str(tmp_path), json.dumps(doc["inputs"])])
    loaded = wr.FieldResult.load(tmp_path / "again")
    assert loaded.equilibrium == in_memory.equilibrium
    (hopf_loaded,) = loaded.hopf
    assert float(hopf_loaded.lam) == pytest.approx(float(in_memory.hopf[0].lam), abs=1e-12)
    for name in ("lam", "period", "x0"):
        np.testing.assert_allclose(
            getattr(loaded.branches[0], name), getattr(in_memory.branches[0], name), rtol=0, atol=1e-12
        )
    again = _restarted_in_a_fresh_process(f"{saved}:2", tmp_path / "restart.json")
    assert again["restarted_from"] == {
        "file": str(saved),
        "label": 2,
        "branch": "equilibrium",
        "kind": "fold",
        "param": second["param"],
        "period": None,
    }
    equilibrium = again["equilibrium"]
    assert equilibrium["termination"] == "parameter bound reached" and equilibrium["folds"] == []
    assert equilibrium["count"] == in_memory.equilibrium["count"]
    (hopf,) = again["hopf"]
    (hopf_in_memory,) = in_memory.hopf
    assert hopf["param"] == pytest.approx(-0.3 * math.sqrt(0.6), abs=1e-9)
    assert hopf["frequency"] == pytest.approx(0.2, abs=1e-9)
    assert hopf["param"] == pytest.approx(float(hopf_in_memory.lam), abs=1e-12)
    (cycles,) = again["periodic"]
    (branch,) = in_memory.branches
    np.testing.assert_allclose([p["param"] for p in cycles["points"]], branch.lam, rtol=0, atol=1e-12)
    np.testing.assert_allclose([p["period"] for p in cycles["points"]], branch.period, rtol=0, atol=1e-12)
