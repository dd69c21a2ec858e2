"""The ``wingrock`` command line: JSON contract and one-line errors for bad input."""

import copy
import csv
import json
import math
import re
import subprocess
import sys

import jsonschema
import numpy as np
import pytest

from wingrock_jax import schemas
from wingrock_jax.cli import main
from wingrock_jax.periodic import STABILITY_TOL
from wingrock_jax.results import Status


@pytest.mark.parametrize(
    "argv, names",
    [
        (["hopf", "--omega", "-1"], "omega"),
        (["hopf", "--omega", "nan"], "omega"),
        (["hopf", "--delta", "-0.1"], "delta"),
        (["hopf", "--eps", "inf"], "eps"),
        (["hopf", "--model", "longitudinal"], "model"),
        (["branch", "--alpha-max", "20"], "alpha-max"),
        (["branch", "--alpha-min", "abc"], "alpha-min"),
        (["branch", "--alpha-min", "15", "--alpha-max", "14"], "alpha-min"),
        (["orbit", "--alpha", "25"], "alpha"),
        (["orbit", "--alpha", "fourteen"], "alpha"),
    ],
)
def test_bad_input_one_line_error(argv, names, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and names in err[0] and "Traceback" not in err[0]


@pytest.mark.slow
def test_bad_input_in_fresh_process_has_no_traceback():
    proc = subprocess.run(
        [sys.executable, "-m", "wingrock_jax.cli", "orbit", "--alpha", "21"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "(-20, 20) deg" in proc.stderr


def test_hopf_json_contract(capsys):
    """With ``--json -`` and ``--progress`` (forced: capsys's stderr is no terminal), stdout is
    the JSON record alone and the progress lines go to stderr."""
    assert main(["hopf", "--omega", "4.5", "--json", "-", "--progress"]) == 0
    captured = capsys.readouterr()
    record = json.loads(captured.out)
    assert "wingrock hopf: locating the Hopf point of the augmented model" in captured.err
    assert re.search(r"done in \d+\.\d s", captured.err)
    schemas.validator("hopf").validate(record)
    assert {"alpha_deg", "frequency_rad_s", "period_s", "lyapunov_coefficient", "criticality"} <= set(record)
    assert (record["param"], record["period"], record["frequency"]) == (
        record["alpha_deg"],
        record["period_s"],
        record["frequency_rad_s"],
    )
    assert record["criticality"] == "subcritical"
    assert record["alpha_deg"] == pytest.approx(13.461465877, abs=1e-8)


@pytest.mark.slow
def test_branch_json_csv_contract(tmp_path, capsys, monkeypatch):
    from wingrock_jax import outputs, plotting

    out = tmp_path / "b.json"
    figures, save = [], outputs.save_figure
    monkeypatch.setattr(outputs, "save_figure", lambda fig, path: (figures.append(fig), save(fig, path)))
    argv = ["branch", "--json", str(out), "--csv", str(tmp_path / "b.csv"), "--plot", str(tmp_path / "b.png")]
    assert main(argv) == 0
    # the plot spans the α window, so the fold labels stay clear of the tick labels
    assert figures[0].axes[0].get_xlim() == (12.0, 16.5)
    assert plotting.text_collisions(figures[0]) == []
    record = json.loads(out.read_text())
    _check_branch_record(record)
    assert {"model", "params", "hopf", "folds", "points", "termination", "torus", "period_doubling"} <= set(record)
    assert len(record["folds"]) == 2
    assert {"alpha_deg", "period_s", "peak_roll_deg", "peak_beta_deg"} <= set(record["folds"][0])
    point = record["points"][3]
    assert {"alpha_deg", "period_s", "peak_roll_deg", "peak_beta_deg", "stable", "floquet_abs"} <= set(point)
    assert record["termination"] == "parameter bound reached"
    # at ω = 4.8 the small cycle is lost at its fold (a torus point comes first only for ω ≳ 5.06)
    assert record["first_loss"]["type"] == "fold" and record["first_loss"]["located"] is True
    assert record["first_loss"]["alpha_deg"] == pytest.approx(13.890320011, abs=1e-7)
    rows = list(csv.DictReader((tmp_path / "b.csv").open()))
    assert len(rows) == len(record["points"])
    assert list(rows[0])[:2] == ["alpha_deg", "period_s"]
    assert {"peak_roll_deg", "peak_beta_deg", "peak_p_deg_s", "peak_tau1_deg", "roll0_deg", "stable"} <= set(rows[0])
    for row, point in zip(rows, record["points"]):  # the CSV and the JSON in the same units
        assert float(row["alpha_deg"]) == pytest.approx(point["alpha_deg"], rel=1e-15)
        assert float(row["peak_roll_deg"]) == pytest.approx(point["peak_roll_deg"], rel=1e-15)
        assert float(row["peak_beta_deg"]) == pytest.approx(point["peak_beta_deg"], rel=1e-15)
    assert 50.0 < float(rows[-1]["peak_roll_deg"]) < 90.0  # degrees at 16.5 deg (1.24 in radians)


@pytest.mark.slow
def test_branch_restarts_from_a_saved_fold_as_in_memory(nominal_branch, tmp_path, capsys):
    """``wingrock branch --from FILE.json:1`` goes on from the first fold (13.89 deg) the way the
    branch went, down to the second and up to the window's end, by the same stored program: its
    one fold is the nominal branch's second, its last cycle the nominal's last, and it is the
    restart in Python (``wing_rock_branch(start=...)``) from the branch in memory."""
    from wingrock_jax.wingrock import wing_rock_branch

    saved, again = tmp_path / "a.json", tmp_path / "b.json"
    assert main(["branch", "--json", str(saved)]) == 0
    doc = json.loads(saved.read_text())
    assert [sp["label"] for sp in doc["special_points"]] == [1, 2]
    assert doc["inputs"]["omega"] == 4.8 and doc["inputs"]["steps"]["max_points"] == 400
    assert main(["branch", "--from", f"{saved}:1", "--json", str(again)]) == 0
    title = " ".join(capsys.readouterr().out.split())  # the table's title, wrapped to the terminal
    assert "restarted from label 1 (fold at α = 13.890320010 deg)" in title
    record = json.loads(again.read_text())
    _check_branch_record(record)
    first, second = nominal_branch.folds
    assert record["restarted_from"] == {
        "file": str(saved),
        "label": 1,
        "kind": "fold",
        "alpha_deg": doc["special_points"][0]["alpha_deg"],
        "period_s": doc["special_points"][0]["period_s"],
    }
    assert record["inputs"] == doc["inputs"] and record["first_cycle"] == doc["first_cycle"]
    (fold,) = record["special_points"]  # the fold it starts from is not found again
    assert fold["kind"] == "fold" and fold["alpha_deg"] == pytest.approx(second.lam, abs=1e-9)
    assert fold["peak_roll_deg"] == pytest.approx(math.degrees(second.peaks[1]), abs=1e-7)
    points = record["points"]
    assert points[0]["alpha_deg"] == pytest.approx(first.lam, abs=1e-9) and points[1]["alpha_deg"] < first.lam
    assert record["termination"] == "parameter bound reached" and points[-1]["alpha_deg"] == 16.5
    assert points[-1]["peak_roll_deg"] == pytest.approx(math.degrees(nominal_branch.peaks[-1, 1]), abs=1e-7)
    in_memory = wing_rock_branch(start=(first, nominal_branch.metadata["first_cycle"]))
    np.testing.assert_allclose([p["alpha_deg"] for p in points], in_memory.lam, rtol=0, atol=1e-10)
    np.testing.assert_allclose(
        [p["peak_roll_deg"] for p in points], np.degrees(in_memory.peaks[:, 1]), rtol=0, atol=1e-8
    )


@pytest.mark.parametrize(
    "argv, words",
    [
        ([":3"], "has no special point labelled 3: its labels are 1 to 2"),
        ([":1", "--omega", "4.5"], "--from restarts the saved run's model and parameters: drop --omega"),
        ([":1", "--alpha-min", "13.95"], "must contain the start at 13.890320 deg"),
        (["x"], "--from must be FILE.json:LABEL"),
        ([":2"], "the point labelled 2 holds no x0 of the model's states (beta0_deg, roll0_deg,"),
    ],
)
def test_a_bad_branch_restart_is_one_line_exit_2(argv, words, tmp_path, capsys):
    """Refused before anything is computed (the saved document is written by hand)."""
    saved = tmp_path / "a.json"
    point = {"label": 1, "kind": "fold", "alpha_deg": 13.89032001, "period_s": 2.6, "status": "converged"}
    names = ("beta0_deg", "roll0_deg", "p0_deg_s", "r0_deg_s", "tau10_deg", "tau20_deg_s")
    point |= {"x0": dict.fromkeys(names, 1.0), "tangent": [0.0] * 7 + [1.0]}
    doc = {
        "special_points": [point, {**point, "label": 2, "x0": {}}],
        "first_cycle": {"amplitude_deg": 0.1, "period_s": 2.7},
    }
    doc["inputs"] = {"model": "augmented", "omega": 4.8, "delta": 0.2, "eps": 1.0, "phase": "p"}
    doc["inputs"] |= {"alpha_min_deg": 12.0, "alpha_max_deg": 16.5, "steps": {}}
    saved.write_text(json.dumps(doc))
    target, *rest = argv
    source = target if not target.startswith(":") else f"{saved}{target}"
    assert main(["branch", "--from", source, *rest]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and err.count("\n") == 0


def _check_branch_record(record: dict) -> None:
    """``branch --json`` validates against its schema, fails it with a special point's ``kind``
    renamed, and its common records say what its wing-rock views say."""
    validator = schemas.validator("branch")
    validator.validate(record)
    renamed = copy.deepcopy(record)
    renamed["special_points"][0]["type"] = renamed["special_points"][0].pop("kind")
    with pytest.raises(jsonschema.ValidationError):
        validator.validate(renamed)
    hopf = record["hopf"]
    assert (hopf["param"], hopf["period"], hopf["frequency"]) == (
        hopf["alpha_deg"],
        hopf["period_s"],
        hopf["frequency_rad_s"],
    )
    for kind, view in (("fold", "folds"), ("torus", "torus"), ("period_doubling", "period_doubling")):
        common = [sp for sp in record["special_points"] if sp["kind"] == kind]
        assert [sp["param"] for sp in common] == [sp["alpha_deg"] for sp in record[view]]
        assert [sp["period"] for sp in common] == [sp["period_s"] for sp in record[view]]
    for point in record["points"]:
        assert (point["param"], point["period"]) == (point["alpha_deg"], point["period_s"])
        assert point["max_abs_multiplier"] == max(point["floquet_abs"][1:])
        assert point["stable"] == (point["max_abs_multiplier"] < 1 + STABILITY_TOL)
    assert record["first_loss"]["kind"] == record["first_loss"]["type"]
    assert record["termination_status"] == Status.of(record["termination"]).label


def test_sweep_values_carry_no_float_noise():
    """A range's values are rounded to 12 significant digits, a list's are echoed as written, and
    grid() of a linspace gives the numbers a user would write: JSON without 0.30000000000000004."""
    from wingrock_jax.commands.sweep import parse_values
    from wingrock_jax.wingrock import grid

    assert list(parse_values("delta", "0.1:0.4:4")) == [0.1, 0.2, 0.3, 0.4]
    assert list(parse_values("omega", "4.2,4.35,5.04")) == [4.2, 4.35, 5.04]
    w, d, e = grid(np.linspace(4.2, 5.2, 11), np.linspace(0.1, 0.4, 4), [1.0])
    text = json.dumps({"omega": list(w), "delta": list(d), "eps": list(e)})
    assert max(len(v) for v in re.findall(r"[0-9.]+", text)) <= 4, text
    assert sorted(set(d)) == [0.1, 0.2, 0.3, 0.4]


@pytest.mark.slow
def test_orbit_json(capsys):
    assert main(["orbit", "--model", "lateral", "--alpha", "14.3", "--json", "-"]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""  # stderr is no terminal and --progress is not given: no progress line
    record = json.loads(captured.out)
    schemas.validator("orbit").validate(record)
    assert record["period_s"] == pytest.approx(2.585232381, abs=1e-8)
    assert record["peak_roll_deg"] == pytest.approx(34.258529, abs=1e-4)
    assert record["stable"] is True and abs(record["floquet_abs"][0] - 1) < 1e-9
    assert record["perturbation_deg"] == 0.5  # degrees, the default


@pytest.mark.slow
def test_orbit_perturbation_is_in_degrees(capsys, monkeypatch):
    """--perturbation 30 starts the simulation from β(0) = 30 deg (0.5236 rad)."""
    import wingrock_jax.wingrock.orbit

    starts = []  # the command imports stored_orbit when it runs: the stand-in records the start
    monkeypatch.setattr(wingrock_jax.wingrock.orbit, "stored_orbit", lambda problem, params, alpha, x: starts.append(x))
    assert main(["orbit", "--model", "lateral", "--alpha", "13.0", "--perturbation", "30", "--json", "-"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["perturbation_deg"] == 30.0
    assert float(starts[0][0]) == pytest.approx(math.radians(30.0), rel=1e-15)


@pytest.mark.slow
def test_orbit_below_hopf_settles_at_rest(capsys):
    assert main(["orbit", "--model", "lateral", "--alpha", "13.0", "--json", "-"]) == 0
    record = json.loads(capsys.readouterr().out)
    schemas.validator("orbit").validate(record)
    assert record["attractor"] == "equilibrium" and record["period_s"] is None
    assert Status.of(record["status"]) is Status.AT_REST


@pytest.mark.parametrize("command", ["hopf", "branch", "orbit", "reproduce", "sweep", "tune"])
def test_every_help_has_a_description_and_an_example(command, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([command, "--help"])
    assert exit_.value.code == 0
    text = capsys.readouterr().out
    description = text.split("\n\n")[1]  # after the usage block
    assert len(description.split()) >= 15 and not description.startswith(("options", "usage"))
    assert max(len(line) for line in description.splitlines()) <= 80
    example = text.split("example:\n")[1].strip().splitlines()[0]
    assert example.startswith(f"wingrock {command} ")


def test_sweep_table_is_one_line_per_record_within_80_columns(capsys):
    from wingrock_jax.commands.sweep import _print_table

    def record(omega, delta, folds, width, jump_at):
        return {
            "params": {"omega": omega, "delta": delta, "eps": 1.0},
            "hopf": {"criticality": "supercritical"},
            "folds": [{"alpha_deg": a} for a in folds],
            "hysteresis_width_deg": width,
            "jump": bool(jump_at),
            "jump_at": jump_at,
            "jump_size_deg": 35.1 if width else 0.0,
            "termination": "parameter bound reached",
        }

    records = [
        record(4.2, 0.2, [], 0.0, None),
        record(4.8, 0.2, [13.890320010, 13.075179883], 0.81514, "fold"),
        record(5.0, 0.1, [14.869095], None, "fold"),
    ]
    _print_table(records)
    lines = capsys.readouterr().out.splitlines()
    assert max(len(line.rstrip()) for line in lines) <= 80
    rows = [line for line in lines if line.lstrip().startswith(("4.2 ", "4.8 ", "5 "))]
    assert len(rows) == 3 and "13.8903 13.0752" in rows[1] and "[deg]" in "\n".join(lines)
    assert "every branch ended: parameter bound reached" in " ".join(" ".join(lines).split())


@pytest.mark.parametrize("flag, simulate", [([], True), (["--simulate-jumps"], True), (["--no-simulate-jumps"], False)])
def test_sweep_simulates_jumps_unless_told_not_to(monkeypatch, capsys, flag, simulate):
    import wingrock_jax.wingrock._sweep as sw

    seen = []

    class Result:
        def records(self, simulate_jumps):
            seen.append(simulate_jumps)
            return []

    monkeypatch.setattr(sw, "sweep_chunks", lambda *args, **kwargs: iter([Result()]))
    assert main(["sweep", "--omega", "5.1", "--json", "-", *flag]) == 0
    assert seen == [simulate] and json.loads(capsys.readouterr().out)["records"] == []


@pytest.mark.slow
def test_branch_step_flags_are_runtime_values(tmp_path):
    """--ds, --ds-max and --newton-tol of ``wingrock branch`` are inputs of its stored program:
    a second run with new ones lowers no program, and finds the same folds."""
    import jax.monitoring

    first, second = tmp_path / "a.json", tmp_path / "b.json"
    assert main(["branch", "--json", str(first)]) == 0
    lowered = []
    jax.monitoring.register_event_duration_secs_listener(
        lambda event, duration, **kw: lowered.append(event) if event.endswith("jaxpr_to_mlir_module_duration") else None
    )
    assert main(["branch", "--ds", "0.004", "--ds-max", "0.05", "--newton-tol", "1e-11", "--json", str(second)]) == 0
    assert lowered == []
    a, b = (json.loads(f.read_text()) for f in (first, second))
    assert len(b["points"]) > len(a["points"]) and b["termination"] == "parameter bound reached"
    assert [f["alpha_deg"] for f in b["folds"]] == pytest.approx([f["alpha_deg"] for f in a["folds"]], abs=1e-7)
