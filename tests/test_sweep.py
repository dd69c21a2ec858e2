"""Batch detuning sweeps: vmapped branches against single-branch runs, AUTO-07p and the paper.

One batch program (bucket of 4 members) serves every test; a sweep over several devices and
processes is tested in tests/test_distributed.py.
"""

import json
import math

import numpy as np
import pytest

from wingrock_jax import schemas
from wingrock_jax.cli import main
from wingrock_jax.commands.sweep import parse_values, sweep_record
from wingrock_jax.outputs import json_text
from wingrock_jax.results import Status
from wingrock_jax.wingrock import _sweep as sw

# AUTO-07p (benchmarks/auto07p/reference_output.txt), δ = 0.2, ε = 1.
AUTO_HOPF = 13.461465877
AUTO_FOLDS = {4.8: (13.890320011, 13.075179883), 4.5: (13.380265043,), 4.2: ()}
AUTO_FOLD_ROLL = {4.8: (13.882924, 35.101648), 4.5: (20.269403,)}
BAD_OMEGA = 1.0e3  # the fixed RK steps per period are unstable: the start fails


@pytest.fixture(scope="module")
def batch():
    """Members ω = 4.8, 4.5, 4.2 and one failing member, in one compiled call (bucket 4).

    ω = 1000 is outside the physical range the API accepts (wingrock.ranges.PARAMETER_RANGES, for
    exactly this reason), so the check is switched off here: the program itself must still keep
    a failing member's status without disturbing the others."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sw, "check_parameter_values", lambda values: None)
        return sw.sweep([4.8, 4.5, 4.2, BAD_OMEGA])


@pytest.fixture(scope="module")
def records(batch):
    return batch.records()


def _single(request, omega):
    name = {4.8: "nominal_branch", 4.5: "branch_omega_45", 4.2: "branch_omega_42"}[omega]
    return request.getfixturevalue(name)


@pytest.mark.slow
@pytest.mark.parametrize("i, omega", [(0, 4.8), (1, 4.5), (2, 4.2)])
def test_batch_members_equal_single_branches(request, batch, records, i, omega):
    single = _single(request, omega)
    rec = records[i]
    folds = [sp for sp in single.folds if sp.status == "converged"]
    assert [f["status"] for f in rec["folds"]] == ["converged"] * len(folds)
    for got, want in zip(rec["folds"], folds):
        assert abs(got["alpha_deg"] - want.lam) < 1e-9
        assert abs(got["period_s"] - want.period) < 1e-9
        assert abs(got["peak_roll_deg"] - math.degrees(want.peaks[1])) < 1e-7
        assert abs(got["peak_beta_deg"] - math.degrees(want.peaks[0])) < 1e-7
    # The whole branch: same points (same adaptive steps), same stability, same termination.
    branch = batch.branch(i)
    assert len(branch) == len(single)
    np.testing.assert_allclose(branch.lam, single.lam, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(branch.stable, single.stable)
    assert rec["termination"] == single.termination
    assert abs(rec["hopf"]["alpha_deg"] - single.metadata["hopf"]["alpha_deg"]) < 1e-9
    assert abs(rec["hopf"]["lyapunov_coefficient"] - single.metadata["hopf"]["lyapunov_coefficient"]) < 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("i, omega", [(0, 4.8), (1, 4.5), (2, 4.2)])
def test_folds_and_hysteresis_match_auto07p(records, i, omega):
    rec = records[i]
    assert abs(rec["hopf"]["alpha_deg"] - AUTO_HOPF) < 1e-8
    got = [f["alpha_deg"] for f in rec["folds"]]
    assert len(got) == len(AUTO_FOLDS[omega])
    for g, want in zip(got, AUTO_FOLDS[omega]):
        assert abs(g - want) < 1e-8
    for f, want in zip(rec["folds"], AUTO_FOLD_ROLL.get(omega, ())):
        assert abs(f["peak_roll_deg"] - want) < 1e-5
    expected_width = {4.8: 13.890320011 - 13.075179883, 4.5: AUTO_HOPF - 13.380265043, 4.2: 0.0}[omega]
    assert abs(rec["hysteresis_width_deg"] - expected_width) < 1e-8


@pytest.mark.slow
def test_jump_flags_agree_with_the_paper(records):
    """Paper, Figs. 7-9: ω = 4.2 no jump; 4.5 jump at the subcritical Hopf point; 4.8 jump at
    the fold where the small cycle disappears."""
    r48, r45, r42 = records[:3]
    assert r42["jump"] is False and r42["jump_size_deg"] == 0.0 and r42["hysteresis_width_deg"] == 0.0
    assert r42["hopf"]["criticality"] == "supercritical"
    assert r45["jump"] is True and r45["jump_at"] == "hopf" and r45["hopf"]["criticality"] == "subcritical"
    assert r48["jump"] is True and r48["jump_at"] == "fold" and r48["hopf"]["criticality"] == "supercritical"
    assert abs(r48["jump_alpha_deg"] - AUTO_FOLDS[4.8][0]) < 1e-8
    assert abs(r45["jump_alpha_deg"] - AUTO_HOPF) < 1e-8
    # Large jumps: from ~14 deg (or 0) to ~50 deg (or ~29 deg) of peak roll.
    assert 30.0 < r48["jump_size_deg"] < 45.0
    assert 20.0 < r45["jump_size_deg"] < 40.0


@pytest.mark.slow
@pytest.mark.parametrize("i, omega", [(0, 4.8), (1, 4.5)])
def test_jump_target_lies_on_the_stable_upper_branch(request, records, i, omega):
    """The pinned-α Newton point equals interpolation of the single branch's last stable
    segment at the jump α (independent: branch points, not the corrector)."""
    single = _single(request, omega)
    rec = records[i]
    last = single.folds[-1].index + 1
    lam, roll = single.lam[last:], np.degrees(single.peaks[last:, 1])
    assert np.all(single.stable[last:]) and np.all(np.diff(lam) > 0)
    k = int(np.searchsorted(lam, rec["jump_alpha_deg"]))
    # α as a cubic in peak roll through the four nearest points (smooth also next to a fold,
    # where roll(α) has a square-root shape), solved for the roll at the jump α.
    sel = slice(max(k - 2, 0), max(k - 2, 0) + 4)
    coeffs = np.polyfit(roll[sel], lam[sel], 3)
    coeffs[-1] -= rec["jump_alpha_deg"]
    roots = np.roots(coeffs)
    roots = roots[np.abs(roots.imag) < 1e-9].real
    expected = roots[np.argmin(np.abs(roots - roll[k]))]
    assert roll[k - 1] <= expected <= roll[k]
    assert abs(rec["upper_peak_roll_deg"] - expected) < 2e-3
    small = 0.0 if rec["jump_at"] == "hopf" else rec["folds"][0]["peak_roll_deg"]
    assert abs(rec["jump_size_deg"] - (rec["upper_peak_roll_deg"] - small)) < 1e-12


@pytest.mark.slow
def test_failing_member_does_not_spoil_the_others(batch, records):
    bad = records[3]
    assert bad["params"]["omega"] == BAD_OMEGA
    assert int(batch.outcome[3]) == Status.START_FAILED
    assert bad["termination"] == Status.START_FAILED.message
    assert bad["folds"] == [] and bad["jump"] is None and bad["hysteresis_width_deg"] is None
    assert int(batch.raw.count[3]) == 0
    # The same three members without the failing one (same bucket: no recompilation).
    alone = sw.sweep([4.8, 4.5, 4.2])
    for key in ("upper_z", "hopf_alpha_deg", "lyapunov_coefficient"):
        np.testing.assert_array_equal(alone.data[key], batch.data[key][:3])
    np.testing.assert_array_equal(alone.points.z, batch.points.z[:3])
    np.testing.assert_array_equal(alone.raw.z, batch.raw.z[:3])


def test_bucket_sizes():
    assert [sw.bucket_size(n) for n in (1, 2, 3, 4, 5, 64, 65, 256)] == [1, 2, 4, 4, 8, 64, 128, 256]
    assert [sw.bucket_size(n, 2) for n in (1, 2, 3, 5)] == [2, 2, 4, 8]
    assert sw.bucket_size(5, 3) == 6


def test_grid_product_order():
    w, d, e = sw.grid([4.2, 4.8, 5.0], [0.1, 0.2], [1.0])
    assert w.size == d.size == e.size == 6
    np.testing.assert_array_equal(w.reshape(1, 2, 3)[0, 1], [4.2, 4.8, 5.0])
    np.testing.assert_array_equal(d.reshape(1, 2, 3)[0, :, 0], [0.1, 0.2])


@pytest.mark.parametrize(
    "text, expected",
    [
        ("4.8", [4.8]),
        ("4.2,4.5, 4.8", [4.2, 4.5, 4.8]),
        ("4.2:5.2:5", [4.2, 4.45, 4.7, 4.95, 5.2]),
        ("5.2:4.2:3", [5.2, 4.7, 4.2]),
        ("4.5:4.5:1", [4.5]),
    ],
)
def test_parse_lists_and_ranges(text, expected):
    np.testing.assert_allclose(parse_values("omega", text), expected, rtol=0, atol=1e-15)


@pytest.mark.parametrize(
    "option, text, fragment",
    [
        ("--omega", "4.2:5.2", "START:STOP:N"),
        ("--omega", "4.2:5.2:0", "count N"),
        ("--omega", "4.2:5.2:x", "count N"),
        ("--omega", "4.2:4.2:3", "START != STOP"),
        ("--omega=", "-1:5:3", "[0.1, 20] rad/s"),  # a value starting with "-" needs the --opt=VALUE form
        ("--omega", "0,4.5", "[0.1, 20] rad/s"),
        ("--omega", "4.5,abc", "must be a number"),
        ("--omega", "4.5,nan", "finite"),
        ("--delta", "-0.1", "[0, 10] 1/s"),
        ("--eps", "1:2:3:4", "START:STOP:N"),
    ],
)
def test_bad_ranges_refused_with_one_line(capsys, option, text, fragment):
    if option.endswith("="):
        argv = ["sweep", option + text]
    else:
        argv = ["sweep", "--omega", "4.8", option, text] if option != "--omega" else ["sweep", option, text]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and fragment in err and option.rstrip("=") in err, err


@pytest.mark.slow
def test_cli_writes_json_csv_and_chart(tmp_path, records):
    out, table, chart = tmp_path / "s.json", tmp_path / "s.csv", tmp_path / "s.png"
    argv = ["sweep", "--omega", "4.8,4.5,4.2", "--json", str(out), "--csv", str(table), "--plot", str(chart)]
    assert main(argv) == 0
    doc = json.loads(out.read_text())
    schemas.validator("sweep").validate(doc)
    schemas.validator("sweep").validate(json.loads(json_text(sweep_record(records, "augmented"))))  # the failed member
    assert [r["params"]["omega"] for r in doc["records"]] == [4.8, 4.5, 4.2]
    for got, want in zip(doc["records"], records[:3]):
        assert set(want) <= set(got)
        assert got["jump"] == want["jump"] and got["hysteresis_width_deg"] == pytest.approx(
            want["hysteresis_width_deg"], abs=1e-12
        )
    rows = table.read_text().strip().splitlines()
    assert len(rows) == 4 and rows[0].startswith("omega,delta,eps")
    assert chart.stat().st_size > 10_000


@pytest.mark.slow
def test_design_chart_on_a_grid(tmp_path):
    """The chart from synthetic records on a 2 x 3 (δ, ω) grid: heat maps and fold curves."""
    from wingrock_jax.wingrock.sweep_plots import design_chart, plot_design_chart

    recs = []
    for d in (0.1, 0.2):
        for w in (4.2, 4.8, 5.0):
            folds = [] if w == 4.2 else [{"alpha_deg": 13.5 + w / 10}, {"alpha_deg": 13.0}]
            width = 0.0 if not folds else folds[0]["alpha_deg"] - 13.0
            recs.append(
                {
                    "params": {"omega": w, "delta": d, "eps": 1.0},
                    "folds": folds,
                    "hysteresis_width_deg": width,
                    "jump": bool(folds),
                    "jump_size_deg": 30.0 * width,
                    "hopf": {"alpha_deg": 13.46},
                }
            )
    fig = design_chart(recs)
    mesh = fig.axes[0].collections[0]
    np.testing.assert_allclose(mesh.get_array().reshape(2, 3)[1], [r["hysteresis_width_deg"] for r in recs[3:]])
    assert plot_design_chart(recs, tmp_path / "c.png").stat().st_size > 10_000
    with pytest.raises(ValueError, match="eps"):
        design_chart(recs, eps=2.0)


def test_api_input_validation():
    with pytest.raises(ValueError, match=r"omega must lie in \[0.1, 20\]"):
        sw.sweep([4.8, -1.0])
    with pytest.raises(ValueError, match="one length"):
        sw.sweep([4.8, 4.5], [0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match="max_folds"):
        sw.sweep([4.8], max_folds=0)
