"""`wingrock reproduce`: the ten figures and summary.json, checked against AUTO-07p and the paper.

One run of the command (through ``wingrock_jax.cli.main``) serves every test. The session
branches are requested first, so that in the suite the command reuses their compiled programs.
Reference numbers: AUTO-07p, NTST=100 (benchmarks/auto07p/reference_output.txt).
"""

import json
import struct
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from wingrock_jax import cli, plotting, schemas
from wingrock_jax.wingrock import _reproduce as rp
from wingrock_jax.wingrock import figures, sweep_plots
from wingrock_jax.wingrock._sweep import NO_LARGE_CYCLE, NO_LOWER_FOLD

HOPF_ALPHA = 13.461465877
HOPF_FREQUENCY = 2.313004027
AUTO_FOLDS = {  # omega: [(alpha [deg], period [s], peak roll [deg]), ...] in branch order
    4.2: [],
    4.5: [(13.380265043, 2.675324931, 20.269403)],
    4.8: [(13.890320011, 2.638071013, 13.882924), (13.075179883, 2.546532012, 35.101648)],
    5.04: [(14.773172629, 2.535480097, 22.065265), (12.961074564, 2.433819477, 41.502963)],
}
# Bautin points on the Hopf line at omega = 4.3426 and 4.5719: subcritical only between them.
CRITICALITY = {4.2: "supercritical", 4.5: "subcritical", 4.8: "supercritical", 5.04: "supercritical"}
FIGURES = [
    "fig01_root_locus",
    "fig02_basic_peak_roll",
    "fig03_basic_frequency",
    "fig04_augmented_peak_roll",
    "fig05_augmented_peak_tau1",
    "fig06_augmented_frequency",
    "fig07_orbit_p_beta",
    "fig08_orbit_p_tau1",
    "fig09_detuning_peak_roll",
    "fig10_detuning_twice_frequency",
    "fig11_design_chart",
]


@pytest.fixture(scope="module")
def reproduced_with_figures(tmp_path_factory, nominal_branch, branch_omega_45, branch_omega_42, lateral_branch):
    """(output directory, summary, {figure name: the Figure the command saved})."""
    out = tmp_path_factory.mktemp("reproduce")
    saved = {}
    save = rp.save_figure
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(rp, "save_figure", lambda fig, path: (saved.__setitem__(Path(path).stem, fig), save(fig, path)))
        # the default --chunk-size 1: the design-chart sweep reuses the single-branch program
        assert cli.main(["reproduce", "--out", str(out)]) == 0
    return out, json.loads((out / "summary.json").read_text()), saved


@pytest.fixture(scope="module")
def reproduced(reproduced_with_figures):
    out, summary, _ = reproduced_with_figures
    return out, summary


@pytest.mark.slow
def test_no_text_overlaps_another_or_a_legend(reproduced_with_figures):
    """Every figure, as matplotlib's Agg renderer lays it out: no label, tick label, title or
    annotation overlaps another, and none overlaps a legend."""
    _, _, figures = reproduced_with_figures
    assert sorted(figures) == sorted(FIGURES)
    for name, fig in figures.items():
        assert plotting.text_collisions(fig) == [], name


def test_overlap_check_sees_an_overlap():
    from matplotlib.figure import Figure

    fig = Figure()
    ax = fig.subplots()
    ax.annotate("fold 13.08°", (0.5, 0.5))
    ax.annotate("fold 13.38°", (0.52, 0.5))
    ax.legend(handles=plotting.legend_handles(), loc="lower left")
    ax.annotate("under the legend", (0.01, 0.02))
    assert plotting.text_collisions(fig) == [("fold 13.08°", "fold 13.38°"), ("under the legend", "legend")]


@pytest.mark.slow
def test_design_chart_hatches_blank_cells_and_says_why(reproduced_with_figures):
    """Fig. 11: δ = 0.1, ω >= 4.8 has no width (the large cycles' fold lies below the α window):
    at ω = 4.8 the branch leaves the window before they turn stable, so no large cycle is found
    at the fold; beyond, the small cycle is lost at a torus point and the simulated jump lands on
    a large cycle (a jump size, no width). The records say so, the cells are hatched, the legend
    explains."""
    _, summary, figures = reproduced_with_figures
    blank = [e for e in summary["design_sweep"]["records"] if e["hysteresis_width_deg"] is None]
    reasons = {e["omega"]: e["missing_reason"] for e in blank}
    assert {e["delta"] for e in blank} == {0.1} and min(reasons) >= 4.8 - 1e-9
    assert set(reasons.values()) == {NO_LARGE_CYCLE, NO_LOWER_FOLD} and reasons[min(reasons)] == NO_LARGE_CYCLE
    assert all((e["jump_size_deg"] is None) == (e["missing_reason"] == NO_LARGE_CYCLE) for e in blank)
    heat_map = figures["fig11_design_chart"].axes[0]
    hatched = [p for p in heat_map.patches if p.get_hatch()]
    assert len(hatched) == len(blank)
    labels = [t.get_text() for t in figures["fig11_design_chart"].legends[0].get_texts()]
    assert {f"no value: {NO_LARGE_CYCLE}", f"no value: {NO_LOWER_FOLD}", "jump α (simulation)"} <= set(labels)


@pytest.mark.slow
def test_design_chart_jumps_past_torus_points_are_simulated(reproduced):
    """Fig. 11: where the small cycle is lost at a torus point (δ = 0.2, ω >= 5.067; δ = 0.1,
    ω >= 4.867), the jump α comes from the quasi-static simulation, between the loss and the
    fold (which is only an upper bound there); elsewhere from the fold or the Hopf point."""
    _, summary = reproduced
    for e in summary["design_sweep"]["records"]:
        loss = e["first_loss"]
        if loss is not None and loss["type"] in ("torus", "period_doubling"):
            assert e["jump_from"] == "simulation"
            assert loss["alpha_deg"] < e["jump_alpha_deg"] < e["folds_alpha_deg"][0]
        else:
            assert e["jump_from"] in (None, "fold", "hopf")
    simulated = {(e["delta"], e["omega"]) for e in summary["design_sweep"]["records"] if e["jump_from"] == "simulation"}
    assert {(0.2, w) for w in (5.066667, 5.133333, 5.2)} | {(0.1, 4.866667)} <= simulated


def test_design_chart_folds_follow_their_family():
    """Where a fold has merged into the Hopf point, the remaining fold continues the family it
    belongs to (its peak roll), not 'fold 1' of the branch order."""

    def rec(omega, *folds):
        return {"params": {"omega": omega}, "folds": [{"alpha_deg": a, "peak_roll_deg": r} for a, r in folds]}

    rows = [
        rec(4.4, (13.40, 22.0)),
        rec(4.5, (13.38, 20.3)),
        rec(4.6, (13.50, 3.0), (13.30, 27.0)),
        rec(4.7, (13.70, 9.0), (13.20, 31.0)),
    ]
    small, large = sweep_plots.fold_families(rows)
    assert [w for w, _ in small] == [4.6, 4.7] and [f["alpha_deg"] for _, f in small] == [13.50, 13.70]
    assert [w for w, _ in large] == [4.4, 4.5, 4.6, 4.7]


@pytest.mark.slow
def test_writes_eleven_nonblank_png_figures(reproduced):
    out, summary = reproduced
    assert summary["figures"] == [f"{name}.png" for name in FIGURES]
    for name in FIGURES:
        data = (out / f"{name}.png").read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        width, height = struct.unpack(">II", data[16:24])
        assert width >= 600 and height >= 400
        pixels = matplotlib.image.imread(out / f"{name}.png")[..., :3]
        ink = np.mean(np.any(pixels < 0.6, axis=-1))  # dark pixels: curves, text, axes
        assert 0.01 < ink < 0.5, (name, ink)


@pytest.mark.slow
def test_summary_validates_against_its_schema(reproduced):
    _, summary = reproduced
    schemas.validator("summary").validate(summary)


@pytest.mark.slow
def test_hopf_point_matches_auto(reproduced):
    _, summary = reproduced
    assert summary["hopf"]["alpha_deg"] == pytest.approx(HOPF_ALPHA, abs=1e-7)
    assert summary["hopf"]["frequency_rad_s"] == pytest.approx(HOPF_FREQUENCY, abs=1e-7)
    assert summary["hopf"]["criticality"] == "supercritical"  # normal wing rock
    for entry in summary["augmented"]:  # the oscillator is damped: same Hopf point for every omega
        assert entry["hopf"]["alpha_deg"] == pytest.approx(HOPF_ALPHA, abs=1e-7)


@pytest.mark.slow
def test_criticality_and_folds_per_omega_match_auto(reproduced):
    _, summary = reproduced
    by_omega = {entry["omega"]: entry for entry in summary["augmented"]}
    assert sorted(by_omega) == sorted(AUTO_FOLDS)
    for omega, ref in AUTO_FOLDS.items():
        entry = by_omega[omega]
        assert entry["hopf"]["criticality"] == CRITICALITY[omega]
        assert (entry["hopf"]["lyapunov_coefficient"] > 0) == (CRITICALITY[omega] == "subcritical")
        assert entry["n_folds"] == len(ref), omega
        for fold, (alpha, period, roll) in zip(entry["folds"], ref):
            assert fold["status"] == "converged"
            assert fold["alpha_deg"] == pytest.approx(alpha, abs=1e-6)
            assert fold["period_s"] == pytest.approx(period, abs=1e-6)
            assert fold["peak_roll_deg"] == pytest.approx(roll, abs=1e-3)


@pytest.mark.slow
def test_jump_and_hysteresis(reproduced):
    """Fig. 4: two folds and hysteresis at 4.8; Fig. 9: subcritical at 4.5, normal at 4.2."""
    _, summary = reproduced
    by_omega = {entry["omega"]: entry for entry in summary["augmented"]}
    assert by_omega[4.2]["hysteresis_deg"] is None
    lo, hi = by_omega[4.5]["hysteresis_deg"]  # from the fold up to the subcritical Hopf point
    assert (lo, hi) == (pytest.approx(13.380265043, abs=1e-6), pytest.approx(HOPF_ALPHA, abs=1e-6))
    lo, hi = by_omega[4.8]["hysteresis_deg"]
    assert hi - lo == pytest.approx(13.890320011 - 13.075179883, abs=1e-6)
    # a 5 % increase of omega above 4.8 does not remove the folds (the paper)
    assert by_omega[5.04]["n_folds"] == 2


@pytest.mark.slow
def test_first_fold_is_at_resonance(reproduced):
    """Fig. 6/10: the first fold with increasing α has 2·ω_LC close to ω = 4.8."""
    _, summary = reproduced
    first = summary["first_fold_resonance"]
    assert first["alpha_deg"] == pytest.approx(13.890320011, abs=1e-6)
    assert first["two_omega_lc_rad_s"] == pytest.approx(4.8, rel=0.01)


@pytest.mark.slow
def test_basic_cycle_at_14_3_deg_matches_auto_and_paper(reproduced):
    _, summary = reproduced
    cycle = summary["basic_cycle"]
    assert cycle["converged"] and cycle["stable"]
    assert cycle["alpha_deg"] == 14.3
    assert cycle["period_s"] == pytest.approx(2.585232381, abs=1e-7)
    assert cycle["peak_beta_deg"] == pytest.approx(4.908588, abs=1e-5)
    assert cycle["peak_roll_deg"] == pytest.approx(34.258529, abs=1e-5)
    assert cycle["shooting_residual"] < 1e-10


@pytest.mark.slow
def test_augmented_orbit_of_figs_7_8(reproduced):
    """Fig. 7 one loop in p–β, Fig. 8 two loops in p–τ1: τ1 runs at twice the cycle frequency."""
    _, summary = reproduced
    cycle = summary["augmented_cycle"]
    assert cycle["converged"] and cycle["stable"]
    assert cycle["peak_roll_deg"] > 35.101648  # the large cycle, above the upper fold
    assert cycle["maxima_per_period"]["beta"] == 1 and cycle["maxima_per_period"]["p"] == 1
    assert cycle["maxima_per_period"]["tau1"] == 2


@pytest.mark.slow
def test_tau2_phase_branch_has_the_same_folds(reproduced):
    """Fig. 5's branch (τ2(0) = 0) is the same family of cycles with another phase point: its
    folds, located independently, sit at the same α as those of the p(0) = 0 branch."""
    _, summary = reproduced
    assert len(summary["tau2_phase_branch"]["folds_alpha_deg"]) == 2
    assert summary["tau2_phase_branch"]["max_distance_from_p_phase_deg"] < 1e-8


def test_unwritable_out_is_a_one_line_error(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert cli.main(["reproduce", "--out", str(blocker / "sub")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "out folder" in err and "does not exist" in err


def _jump_arrows(branch):
    """(α, from, to) of the jump arrows drawn for peak roll [deg]."""
    from matplotlib.figure import Figure

    ax = Figure().subplots()
    ax.set_xlim(12.0, 16.5)
    figures.draw_branch(ax, branch, figures.peak_deg(1, "roll"), jumps=True)
    arrows = [t for t in ax.texts if getattr(t, "arrow_patch", None) is not None]
    return sorted((t.xy[0], t.xyann[1], t.xy[1]) for t in arrows)


def test_hysteresis_jumps_drawn(nominal_branch, branch_omega_45, branch_omega_42):
    """ω = 4.8: down to rest at the lower fold, up to the large cycle at the upper fold;
    ω = 4.5: down at the fold, up at the subcritical Hopf point; ω = 4.2: no jump."""
    (a1, f1, t1), (a2, f2, t2) = _jump_arrows(nominal_branch)
    assert (a1, f1, t1) == (pytest.approx(13.075179883, abs=1e-6), pytest.approx(35.101648, abs=1e-3), 0.0)
    assert a2 == pytest.approx(13.890320011, abs=1e-6) and f2 == pytest.approx(13.882924, abs=1e-3)
    assert 45.0 < t2 < 55.0  # the stable large cycle at 13.89 deg
    (a1, f1, t1), (a2, f2, t2) = _jump_arrows(branch_omega_45)
    assert (a1, f1, t1) == (pytest.approx(13.380265043, abs=1e-6), pytest.approx(20.269403, abs=1e-3), 0.0)
    assert (a2, f2) == (pytest.approx(HOPF_ALPHA, abs=1e-6), 0.0) and t2 > 20.269403
    assert _jump_arrows(branch_omega_42) == []


@pytest.mark.slow
def test_design_chart_sweep_matches_branches_and_bautin_point(reproduced):
    """Fig. 11's sweep at δ = 0.2: ω = 4.8 has AUTO-07p's folds and hysteresis width; the jump
    appears between ω = 4.333 and 4.400, where the Bautin point ω = 4.3426 (AUTO-07p's GH)
    makes the Hopf point subcritical."""
    _, summary = reproduced
    entries = summary["design_sweep"]["records"]
    assert len(entries) == 64 and summary["figures"][-1] == "fig11_design_chart.png"
    row = sorted((e for e in entries if e["delta"] == 0.2), key=lambda e: e["omega"])
    nominal = next(e for e in row if abs(e["omega"] - 4.8) < 1e-9)
    assert nominal["folds_alpha_deg"] == [pytest.approx(a, abs=1e-6) for a, _, _ in AUTO_FOLDS[4.8]]
    assert nominal["hysteresis_width_deg"] == pytest.approx(13.890320011 - 13.075179883, abs=1e-6)
    jumps = [e["omega"] for e in row if e["jump"]]
    quiet = [e["omega"] for e in row if not e["jump"]]
    assert max(quiet) < 4.342632998 < min(jumps)
