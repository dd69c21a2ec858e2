"""Values are checked before they reach a solver: every parameter has a physical range, stated in
--help and in a one-line error (exit code 2) naming the parameter. Computations are stubbed to
fail the test if they start; nothing compiles except the small rest-state Jacobian of one test."""

import math

import numpy as np
import pytest

from wingrock_jax.cli import build_parser, main
from wingrock_jax.wingrock import wing_rock_params
from wingrock_jax.wingrock.records import hopf_record_from_values

from .fakes import forbid, replace_everywhere

COMPUTE = [
    ("wingrock_jax.wingrock.branch_program", "wing_rock_hopf_record"),
    ("wingrock_jax.wingrock.branch_program", "wing_rock_branch"),
    ("wingrock_jax.wingrock.orbit", "stored_orbit"),
    ("wingrock_jax.wingrock._sweep", "sweep"),
    ("wingrock_jax.wingrock._sweep", "grid"),
    ("wingrock_jax.wingrock.tuning", "tune"),
    ("wingrock_jax.wingrock._reproduce", "compute"),
]


@pytest.fixture
def no_computing(monkeypatch):
    for module, name in COMPUTE:
        forbid(monkeypatch, module, name)


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["hopf", "--omega", "1e-300"], "omega must lie in [0.1, 20] rad/s"),
        (["hopf", "--omega", "1e-160"], "omega must lie in [0.1, 20] rad/s"),
        (["hopf", "--omega", "1e308"], "omega must lie in [0.1, 20] rad/s"),
        (["hopf", "--delta", "1e308"], "delta must lie in [0, 10] 1/s"),
        (["hopf", "--eps", "1e308"], "eps must lie in [0, 100] 1/(rad·s)"),
        (["branch", "--omega", "-4.8"], "omega must lie in"),
        (["orbit", "--alpha", "14.3", "--perturbation", "nan"], "perturbation must be finite"),
        (["orbit", "--alpha", "14.3", "--perturbation", "inf"], "perturbation must be finite"),
        (["orbit", "--alpha", "14.3", "--perturbation", "1e308"], "perturbation must have magnitude in [0.05, 30] deg"),
        (["orbit", "--alpha", "14.3", "--perturbation", "0"], "perturbation must have magnitude in [0.05, 30] deg"),
        (["orbit", "--alpha", "14.3", "--omega", "1e308"], "omega must lie in"),
        (["tune", "--omega-start", "4.8", "--omega-max", "1e308"], "omega-max must lie in [0.1, 20] rad/s"),
        (["tune", "--omega-start", "4.8", "--eps", "-1"], "eps must lie in"),
        (
            ["sweep", "--omega", "4:5:100000", "--delta", "0.1:0.4:100000"],
            "= 10000000000 parameter sets; at most 10000",
        ),
        (["sweep", "--omega", "4:5:101", "--delta", "0.1:0.4:100"], "101 x 100 x 1 = 10100"),
        (["sweep", "--omega", "4.8,25"], "--omega must lie in [0.1, 20]"),
        (["reproduce", "--chunk-size", "0"], "chunk-size must be an integer >= 1"),
    ],
)
def test_out_of_range_values_are_refused(no_computing, capsys, tmp_path, monkeypatch, argv, fragment):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and fragment in err, err
    assert list(tmp_path.iterdir()) == []  # reproduce --chunk-size 0 creates no folder


def test_reproduce_chunk_size_refused_before_the_cache_folder(no_computing, capsys, tmp_path):
    assert (
        main(["reproduce", "--chunk-size", "0", "--cache-dir", str(tmp_path / "c"), "--out", str(tmp_path / "o")]) == 2
    )
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["hopf", "branch", "orbit", "sweep", "tune"])
def test_ranges_are_stated_in_help(command):
    sub = build_parser()._subparsers._group_actions[0].choices[command]
    text = " ".join(sub.format_help().split())
    if command == "tune":
        assert "ω in [0.1, 20] rad/s" in text and "δ in [0, 10] 1/s" in text
    else:
        assert "ω in [0.1, 20] rad/s" in text and "ε in [0, 100] 1/(rad·s)" in text


@pytest.mark.parametrize(
    "kw, name",
    [
        (dict(omega=-4.8), "omega"),
        (dict(omega=1e-300), "omega"),
        (dict(delta=11.0), "delta"),
        (dict(eps=1e308), "eps"),
        (dict(alpha_deg=20.0), "alpha"),
    ],
)
def test_python_parameters_are_checked_like_the_cli(kw, name):
    with pytest.raises(ValueError, match=name) as err:
        wing_rock_params(**kw)
    assert "\n" not in str(err.value)


def test_a_failed_hopf_point_is_null_with_a_status():
    record = hopf_record_from_values(float("nan"), float("nan"), float("nan"))
    assert record["status"].startswith("failed") and record["alpha_deg"] is None and record["criticality"] is None
    good = hopf_record_from_values(13.46, 2.31, -0.1)
    assert good["status"] == "converged" and good["criticality"] == "supercritical"


def test_a_failed_hopf_command_writes_null_and_exits_1(monkeypatch, capsys, tmp_path):
    import json

    nan = hopf_record_from_values(float("nan"), float("nan"), float("nan"))
    replace_everywhere(
        monkeypatch, "wingrock_jax.wingrock.branch_program", "wing_rock_hopf_record", lambda *a, **k: nan
    )
    target = tmp_path / "h.json"
    assert main(["hopf", "--json", str(target)]) == 1
    assert capsys.readouterr().err.strip().startswith("wingrock hopf: failed")
    record = json.loads(target.read_text(), parse_constant=lambda c: pytest.fail(f"bare {c}"))
    assert record["alpha_deg"] is None and record["status"].startswith("failed")


@pytest.mark.slow
def test_orbit_never_calls_an_unstable_rest_state_stable(monkeypatch):
    """At α = 14.3 deg, past the Hopf point at 13.46 deg, the rest state is unstable: a simulation
    that ends at rest (here forced by a stub) must not be reported as a stable equilibrium."""
    from wingrock_jax.commands.orbit import orbit_record

    replace_everywhere(monkeypatch, "wingrock_jax.wingrock.orbit", "stored_orbit", lambda *a, **k: None)
    record = orbit_record("augmented", 14.3, 4.8, 0.2, 1.0, perturbation_deg=0.5)
    assert record["attractor"] is None and record["stable"] is False and "unstable" in record["status"]
    assert record["rest_growth_rate_1_s"] > 0
    below = orbit_record("augmented", 12.0, 4.8, 0.2, 1.0, perturbation_deg=0.5)
    assert below["attractor"] == "equilibrium" and below["stable"] is True
    assert math.isfinite(below["rest_growth_rate_1_s"]) and below["rest_growth_rate_1_s"] < 0
    assert np.isclose(record["alpha_deg"], 14.3)
