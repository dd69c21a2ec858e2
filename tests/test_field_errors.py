"""``wingrock continue`` on wrong fields and wrong flags: each error speaks of the field (its
file and line) or of the flag, in one line, exit code 2, no traceback (tests/bad_fields.py).

All but the last test are refused before any continuation is compiled; the last runs one
program, for a field that prints, on a range far wider than the default steps.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wingrock_jax import schemas
from wingrock_jax.cli import main

HERE = Path(__file__).parent
RANGE = ["--parameter", "mu", "--range", "-1:0.5"]  # a negative LO after a space


def line_of(text: str) -> str:
    """``"bad_fields.py:N:"``, N the first line of tests/bad_fields.py holding ``text``."""
    lines = (HERE / "bad_fields.py").read_text().splitlines()
    return f"bad_fields.py:{next(i for i, line in enumerate(lines, 1) if text in line)}:"


def one_line_error(capsys, argv, code=2):
    assert main(["continue", *argv]) == code
    captured = capsys.readouterr()
    err = [line for line in captured.err.strip().splitlines() if line.startswith("wingrock")]  # the rest: prints
    assert len(err) == 1 and "Traceback" not in captured.err, captured.err
    assert captured.out == ""  # nothing the field prints reaches stdout
    return err[0]


@pytest.mark.slow
@pytest.mark.parametrize(
    "func, extra, words",
    [
        ("raises_own", [], [line_of('raise ValueError("boom")'), "raises_own raised ValueError: boom"]),
        ("raises_own", ["--x0", "0,0"], [line_of('raise ValueError("boom")'), "ValueError: boom"]),
        ("reads_attribute", ["--x0", "0,0"], [line_of("p.mu"), "AttributeError", "read p['mu'], not p.mu"]),
        ("one_argument", [], [line_of("def one_argument"), "one_argument(x) must take two arguments, (x, p)"]),
        ("returns_list", [], ["returns_list returned a list", "real floating-point array", "--x0"]),
        ("returns_complex", ["--x0", "0,0"], ["dtype complex128", "shape (2,)", "the length of --x0"]),
        ("table_lookup", ["--x0", "0,0"], [line_of("TABLE["), "KeyError: 'missing_table_entry'"]),
        ("reads_index", ["--x0", "0,0"], [line_of("p[0]"), "reads p[0]", "its keys are the strings 'mu'"]),
        ("with_callback", ["--x0", "1,1"], [line_of("pure_callback("), "jax.pure_callback", "jax.custom_jvp"]),
        (
            "noisy_bautin",
            ["--param", "a=1", "--param", "shell=1", "--x0", "0"],
            ["returned shape (2,)", "--x0 with 2 values"],
        ),
    ],
)
def test_the_field_is_named(func, extra, words, capsys, monkeypatch):
    monkeypatch.chdir(HERE)
    err = one_line_error(capsys, [f"bad_fields.py:{func}", *RANGE, *extra])
    assert err.startswith("wingrock continue: error:")
    for w in words:
        assert w in err, err
    assert "--param" not in err or func == "reads_index"  # a missing key of the user's own table is not a flag


def test_a_missing_parameter_is_blamed_on_param(capsys, monkeypatch):
    monkeypatch.chdir(HERE)
    err = one_line_error(capsys, ["bad_fields.py:noisy_bautin", *RANGE])
    assert "reads p['a'], which is not given: add --param a=VALUE" in err


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--param", "a=1", "--param", "a=2"], "--param a is given twice"),
        (["--param", "a=1", "--max-points", "1"], "--max-points must be an integer in [2, 100000]"),
        (["--param", "a=1", "--max-points", "1.5"], "--max-points must be an integer in [2, 100000]"),
        (["--param", "a=1", "--ds", "-0.1"], "--ds must be a finite number > 0"),
        (["--param", "a=1", "--ds-min", "nan"], "--ds-min must be a finite number > 0"),
        (["--param", "a=1", "--ds-max", "inf"], "--ds-max must be a finite number > 0"),
        (["--param", "a=1", "--ds-min", "0.1", "--ds-max", "0.01"], "--ds-min must be <= --ds-max"),
        (["--param", "a=1", "--ds", "0.5", "--ds-max", "0.1"], "--ds must lie in [--ds-min, --ds-max] = [1e-07, 0.1]"),
        (["--param", "a=1", "--newton-tol", "1e-3"], "--newton-tol must be a number in [1e-14, 1e-06]"),
    ],
)
def test_flags_are_named_with_their_range(extra, words, capsys, monkeypatch):
    monkeypatch.chdir(HERE)
    err = one_line_error(capsys, ["bad_fields.py:noisy_bautin", *RANGE, *extra])
    assert words in err, err


@pytest.mark.parametrize(
    "range_, words",
    [
        ("-1e-9:1e-9", ["--range -1e-9:1e-9 is too narrow", "2e-06", "--ds-min 1e-07"]),
        ("-1e308:1e308", ["--range LO and HI must lie in [-1e+15, 1e+15]"]),
    ],
)
def test_a_range_too_narrow_or_too_wide_names_range_and_the_limits(range_, words, capsys, monkeypatch):
    monkeypatch.chdir(HERE)
    err = one_line_error(
        capsys, ["bad_fields.py:noisy_bautin", "--parameter", "mu", f"--range={range_}", "--param=a=1"]
    )
    for w in words:
        assert w in err, err
    assert "ds must" not in err and "finite" not in err  # none of the options' own messages


def test_a_smaller_ds_min_admits_a_narrow_range():
    from wingrock_jax.cli import build_parser
    from wingrock_jax.commands.continue_ import step_options

    args = build_parser().parse_args(
        ["continue", "f.py:f", "--parameter", "mu", "--range=-1e-9:1e-9", "--ds-min=1e-12"]
    )
    steps = step_options(args, -1e-9, 1e-9)
    # the cycles' steps are measured in the weighted norm (λ as a fraction of the range): their
    # defaults do not depend on the range's width
    assert steps["ds_min"] == 1e-12 and steps["ds_max"] == pytest.approx(0.05) and steps["ds"] == pytest.approx(0.01)


@pytest.mark.parametrize(
    "text, error",
    [
        ("import sys\nprint('noise')\nsys.exit(3)\n", "importing bad.py:3 failed: SystemExit: 3"),
        ("x = 1\nraise RuntimeError('two\\nlines')\n", "importing bad.py:2 failed: RuntimeError: two"),
        ("def f(x, p:\n", "importing bad.py failed: SyntaxError"),
    ],
)
def test_anything_raised_at_import_is_one_line_naming_the_file(text, error, tmp_path, capsys):
    file = tmp_path / "bad.py"
    file.write_text(text)
    err = one_line_error(capsys, [f"{file}:f", *RANGE])
    assert error in err, err


@pytest.mark.slow
def test_a_bad_file_in_a_fresh_process_exits_2_without_traceback(tmp_path):
    file = tmp_path / "bad.py"
    file.write_text("import sys\nsys.exit(3)\n")
    proc = subprocess.run(
        [sys.executable, "-m", "wingrock_jax.cli", "continue", f"{file}:f", *RANGE],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip() == "wingrock continue: error: FILE.py:FUNC: importing bad.py:2 failed: SystemExit: 3"


def test_version_and_negative_values_everywhere(capsys):
    from importlib.metadata import version

    from wingrock_jax.cli import build_parser

    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0 and capsys.readouterr().out.strip() == f"wingrock {version('wingrock-jax')}"
    parser = build_parser()
    args = parser.parse_args(["continue", "f.py:f", *RANGE, "--x0", "-1,-2", "--sweep", "a=-1:1:3", "--ds", "1e-3"])
    assert (args.range, args.x0, args.sweep, args.ds) == ("-1:0.5", "-1,-2", ["a=-1:1:3"], "1e-3")
    assert parser.parse_args(["branch", "--alpha-min", "-1e-3"]).alpha_min == "-1e-3"
    assert parser.parse_args(["sweep", "--omega", "-1:2:3"]).omega == "-1:2:3"
    assert parser.parse_args(["orbit", "--alpha", "-14.3", "--perturbation", "-.5"]).perturbation == "-.5"
    assert parser.parse_args(["tune", "--omega-start", "-inf"]).omega_start == "-inf"
    with pytest.raises(SystemExit):  # a word that is not a number is still an unknown option
        parser.parse_args(["continue", "f.py:f", "--parameter", "mu", "--range", "-x"])


def test_step_flags_follow_one_another():
    from wingrock_jax.cli import build_parser
    from wingrock_jax.commands.common import step_settings

    defaults = {"ds": 0.01, "ds_min": 1e-7, "ds_max": 0.05}

    def steps(*flags):
        return step_settings(build_parser().parse_args(["branch", *flags]), defaults)

    assert steps() == defaults
    assert steps("--ds", "0.2") == {"ds": 0.2, "ds_min": 1e-7, "ds_max": 0.2}
    assert steps("--ds-max", "1e-3") == {"ds": 1e-3, "ds_min": 1e-7, "ds_max": 1e-3}
    assert steps("--ds-min", "0.5") == {"ds": 0.5, "ds_min": 0.5, "ds_max": 0.5}
    assert steps("--max-points", "900", "--newton-tol", "1e-12") == {**defaults, "max_points": 900, "newton_tol": 1e-12}
    with pytest.raises(ValueError, match=r"--ds must lie in \[--ds-min, --ds-max\] = \[0.3, 0.3\], got 0.2"):
        steps("--ds", "0.2", "--ds-min", "0.3")


def test_branch_refuses_bad_step_flags(capsys):
    assert main(["branch", "--ds-max", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["wingrock branch: error: --ds-max must be a finite number > 0, got '0'"]


def _record(eq_end, ends, points=1):
    return {
        "equilibrium": {"termination": eq_end},
        "periodic": [
            {"from_hopf": i, "termination": e, "points": [{"param": 0.1}] * points} for i, e in enumerate(ends)
        ],
    }


def test_what_ended_early_and_why_no_cycles():
    from wingrock_jax.commands.continue_ import incomplete_branches, no_cycles
    from wingrock_jax.results import Status

    bound, start = Status.PARAMETER_BOUND.message, Status.START_FAILED.message
    collapsed = Status.STEP_COLLAPSE_NEWTON.message
    members = [_record(bound, [bound, Status.PERIOD_BOUND.message]), _record(collapsed, [collapsed])]
    assert incomplete_branches(members) == [
        {"member": 1, "branch": "equilibrium", "index": None, "param": None, "termination": collapsed},
        {"member": 1, "branch": "periodic", "index": 0, "param": 0.1, "termination": collapsed},
    ]
    assert no_cycles(members, (-1, 1), asked=False) is None
    failed = [_record(bound, [start], points=0)]  # a Hopf point whose start failed: cycles asked, none computed
    assert no_cycles(failed, (-1, 1), asked=False) == f"no cycle branch started from 1 Hopf point(s): {start}"
    none = [_record(bound, [])]
    assert no_cycles(none, (-1, 1), asked=False) is None  # no Hopf point, no cycles asked for
    assert no_cycles(none, (-1, 1), asked=True) == f"no Hopf point in [-1, 1] (the equilibrium branch: {bound})"


def test_field_sweep_names_a_missing_key_and_a_wrong_x0():
    from wingrock_jax import field_pipeline, field_sweep

    from .bad_fields import noisy_bautin

    pipeline = field_pipeline(noisy_bautin, 2, "mu", -1.0, 0.5)
    with pytest.raises(ValueError, match=r"reads the parameter 'a', which the members of params_batch do not hold"):
        field_sweep(pipeline, [{"mu": 0.0}], np.zeros(2))
    with pytest.raises(ValueError, match=r"params_batch\[1\] lacks 'a'"):
        field_sweep(pipeline, [{"mu": 0.0, "a": 1.0}, {"mu": 0.0}], np.zeros(2))
    with pytest.raises(ValueError, match=r"params_batch\[0\]\['a'\] must be a number"):
        field_sweep(pipeline, [{"mu": 0.0, "a": "one"}], np.zeros(2))
    with pytest.raises(ValueError, match=r"x0 must have the pipeline's state shape \(2,\) \(its n\), got shape \(3,\)"):
        field_sweep(pipeline, [{"mu": 0.0, "a": 1.0, "shell": 1.0}], np.zeros(3))
    wrong_n = field_pipeline(noisy_bautin, 3, "mu", -1.0, 0.5)
    with pytest.raises(ValueError, match=r"state's shape \(3,\)"):
        field_sweep(wrong_n, [{"mu": 0.0, "a": 1.0, "shell": 1.0}], np.zeros(3))
    member = [{"mu": 0.0, "a": 1.0, "shell": 1.0}]
    for start, why in (
        (([0.0, 0.0], [0.0, 0.0, 1.0]), r"start's z must be 3 finite numbers \(x, λ\), got \[0.0, 0.0\]"),
        (([0.0, 0.0, 0.1], [0.0, np.nan, 1.0]), r"start's tangent must be 3 finite numbers"),
        (([0.0, 0.0, 0.1], [0.0, 0.0, 0.0]), r"start's tangent must not be zero"),
    ):
        with pytest.raises(ValueError, match=why):
            field_sweep(pipeline, member, np.zeros(2), start=start)


@pytest.mark.slow
def test_a_wide_range_finds_its_hopf_point_and_prints_go_to_stderr(capfd, monkeypatch):
    """μ over [−1e10, 2.5]: the equilibria's Newton tolerance and step guard follow the range's
    size (field_sweep.range_settings), so the Hopf point at μ = 0 is found, and the equilibria's
    step of ~1e8 after it is cut at the bound 2.5 (nearer than their smallest step, 100), which
    ends both branches there; the field prints at import and whenever it is traced, all of it on
    stderr, and --json - stays valid JSON."""
    monkeypatch.chdir(HERE)
    argv = ["continue", "bad_fields.py:noisy_bautin", "--parameter", "mu", "--range=-1e10:2.5", "--param", "a=-1"]
    assert main([*argv, "--param", "shell=1e300", "--json", "-"]) == 0
    out, err = capfd.readouterr()
    record = json.loads(out)
    schemas.validator("continue").validate(record)
    assert "noisy_bautin: called" in err
    (hopf,) = record["hopf"]
    assert hopf["param"] == pytest.approx(0.0, abs=1e-9) and hopf["frequency"] == pytest.approx(1.0, rel=1e-9)
    # supercritical (a < 0): cycles of radius² ρ with ρ² + ρ = μ; the amplitude is the largest of
    # 256 samples of a component, within 1 − cos(π/256) = 7.5e-5 of the radius
    (branch,) = record["periodic"]
    mu = np.array([p["param"] for p in branch["points"]])
    rho = np.array([p["amplitude"] for p in branch["points"]]) ** 2
    assert mu[-1] == 2.5 and mu == pytest.approx(rho**2 + rho, rel=3e-4)
    assert branch["termination"] == "parameter bound reached" and record["incomplete"] == []
    assert record["no_cycles"] is None and record["equilibrium"]["termination"] == "parameter bound reached"


@pytest.mark.slow
def test_a_hopf_point_whose_cycles_cannot_start_is_no_cycles(tmp_path, capsys, monkeypatch):
    """The field is NaN beyond r² = 1e-12, inside the smallest first cycle that a start tries
    (r² = 1e-10, periodic.START_AMPLITUDES, at a finer resolution too): its Hopf point
    is found, no cycle starts, and the command exits 1 with "no cycles: ..." (the same program as
    the test above: the range and the parameters are runtime values)."""
    monkeypatch.chdir(HERE)
    out = tmp_path / "none.json"
    argv = ["continue", "bad_fields.py:noisy_bautin", *RANGE, "--param", "a=1", "--param", "shell=1e-12"]
    assert main([*argv, "--json", str(out)]) == 1
    why = "no cycle branch started from 1 Hopf point(s): no small cycle converged near the Hopf point"
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("wingrock")]
    assert err == [f"wingrock continue: no cycles: {why}"]
    record = json.loads(out.read_text())
    (hopf,) = record["hopf"]
    assert hopf["param"] == pytest.approx(0.0, abs=1e-10)
    assert record["no_cycles"] == why and record["complete"] is False
    assert record["incomplete"] == [
        {"member": 0, "branch": "periodic", "index": 0, "param": None, "termination": why.split(": ")[1]}
    ]
