"""The ``wingrock`` command line: JSON contract and one-line errors for bad input."""

import json
import subprocess
import sys

import pytest

from wingrock_jax.cli import main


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


def test_bad_input_in_fresh_process_has_no_traceback():
    proc = subprocess.run(
        [sys.executable, "-m", "wingrock_jax.cli", "orbit", "--alpha", "21"], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "(-20, 20) deg" in proc.stderr


def test_hopf_json_contract(capsys):
    assert main(["hopf", "--omega", "4.5", "--json", "-"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert {"alpha_deg", "frequency_rad_s", "period_s", "lyapunov_coefficient", "criticality"} <= set(record)
    assert record["criticality"] == "subcritical"
    assert record["alpha_deg"] == pytest.approx(13.461465877, abs=1e-8)


def test_branch_json_csv_contract(tmp_path, capsys):
    out = tmp_path / "b.json"
    assert main(["branch", "--json", str(out), "--csv", str(tmp_path / "b.csv")]) == 0
    record = json.loads(out.read_text())
    assert {"model", "params", "hopf", "folds", "points", "termination", "torus", "period_doubling"} <= set(record)
    assert len(record["folds"]) == 2
    assert {"alpha_deg", "period_s", "peak_roll_deg", "peak_beta_deg"} <= set(record["folds"][0])
    point = record["points"][3]
    assert {"alpha_deg", "period_s", "peak_roll_deg", "peak_beta_deg", "stable", "floquet_abs"} <= set(point)
    assert record["termination"] == "parameter bound reached"
    # at ω = 4.8 the small cycle is lost at its fold (a torus point comes first only for ω ≳ 5.06)
    assert record["first_loss"]["type"] == "fold" and record["first_loss"]["located"] is True
    assert record["first_loss"]["alpha_deg"] == pytest.approx(13.890320011, abs=1e-7)
    assert (tmp_path / "b.csv").read_text().count("\n") == len(record["points"]) + 1


def test_orbit_json(capsys):
    assert main(["orbit", "--model", "lateral", "--alpha", "14.3", "--json", "-"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["period_s"] == pytest.approx(2.585232381, abs=1e-8)
    assert record["peak_roll_deg"] == pytest.approx(34.258529, abs=1e-4)
    assert record["stable"] is True and abs(record["floquet_abs"][0] - 1) < 1e-9


def test_orbit_below_hopf_settles_at_rest(capsys):
    assert main(["orbit", "--model", "lateral", "--alpha", "13.0", "--json", "-"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["attractor"] == "equilibrium" and record["period_s"] is None
