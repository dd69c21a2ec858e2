"""Tuning ω to suppress the jump: the answer is a Bautin point, verified by branches either side;
the general bounded minimiser; the ``wingrock tune`` command."""

import argparse
import json

import pytest

from wingrock_jax import schemas
from wingrock_jax.commands import tune as tune_command
from wingrock_jax.wingrock import wing_rock_params
from wingrock_jax.wingrock.fold_curve import locate_bautin
from wingrock_jax.wingrock.tuning import minimize, tune

AUTO_BAUTIN = (4.342632998, 4.571883314)


@pytest.fixture(scope="module")
def tuned(nominal_branch):
    return tune(4.8, 0.2, 1.0)


@pytest.mark.slow
def test_tune_finds_the_lower_bautin_point_and_verifies_it(tuned):
    assert tuned["omega_critical"] == pytest.approx(AUTO_BAUTIN[0], abs=1e-6)
    assert tuned["direction"] == "down"
    assert tuned["verified"] is True
    assert [p["omega"] for p in tuned["bautin_points"]] == pytest.approx(AUTO_BAUTIN, abs=1e-6)
    before, beyond = tuned["verification"]["before"], tuned["verification"]["beyond"]
    assert before["omega"] > tuned["omega_critical"] > beyond["omega"]
    assert len(before["folds_alpha_deg"]) == 1 and before["criticality"] == "subcritical"
    assert beyond["folds_alpha_deg"] == [] and beyond["criticality"] == "supercritical"
    # the answer is where the fold curve of the large fold ends (same point, found directly)
    params = wing_rock_params(14.3, 4.8, 0.2, 1.0)
    assert locate_bautin("augmented", params, "omega", 4.4)["omega"] == pytest.approx(
        tuned["omega_critical"], abs=1e-10
    )


@pytest.mark.slow
def test_tune_rejects_a_start_without_jump(nominal_branch):
    with pytest.raises(ValueError, match="no jump already"):
        tune(4.2)
    with pytest.raises(ValueError, match=r"omega-start must lie in \[0.1, 20\]"):
        tune(-1.0)


def test_minimize_respects_bounds_and_converges():
    params = wing_rock_params(14.3, 4.8, 0.2, 1.0)

    def objective(p):
        return (p.omega - 4.5) ** 2 + (p.delta - 0.05) ** 2 + 0.1 * (p.eps - 1.2) ** 2

    res = minimize(objective, params, bounds={"delta": (0.1, 1.0)}, steps=2000)
    assert res["values"]["omega"] == pytest.approx(4.5, abs=1e-4)
    assert res["values"]["delta"] == pytest.approx(0.1, abs=1e-12)  # held at the bound
    assert res["values"]["eps"] == pytest.approx(1.2, abs=1e-3)
    assert res["gradient"]["delta"] > 0  # KKT at the lower bound
    assert float(res["params"].omega) == pytest.approx(res["values"]["omega"])
    with pytest.raises(ValueError, match="low < high"):
        minimize(objective, params, bounds={"omega": (5.0, 4.0)})


@pytest.mark.slow
def test_tune_command_json(tmp_path, tuned, capsys):
    parser = argparse.ArgumentParser()
    tune_command.register(parser.add_subparsers(dest="command"))
    out = tmp_path / "tune.json"
    args = parser.parse_args(["tune", "--omega-start", "4.8", "--json", str(out)])
    assert args.handler(args) == 0
    record = json.loads(out.read_text())
    schemas.validator("tune").validate(record)
    assert {"omega_critical", "direction", "bautin_points", "verified", "iterations"} <= set(record)
    assert record["omega_critical"] == pytest.approx(tuned["omega_critical"], abs=1e-12)
    assert record["bautin_points"][0].keys() == {"omega", "alpha_deg"}
    assert "verified: True" in capsys.readouterr().out
    bad = parser.parse_args(["tune", "--omega-start", "abc"])
    with pytest.raises(ValueError, match="omega-start must be a number"):
        bad.handler(bad)
