"""The main job on the paper's scenario: acceptance figures of issue 6, files, CLI."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import re

import numpy as np
import pytest

from hybrid_grasp import Grasp, decompose, load_scenario
from hybrid_grasp.cli import main, run_report
from hybrid_grasp.exceptions import FrictionFallbackWarning, HybridGraspError
from hybrid_grasp.experiment import analytic_error, run_scenario
from hybrid_grasp.friction import friction_margins


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    """The built-in paper scenario, 1 s, all defaults (Lambda_ext, online design, RK4, 1 ms)."""
    out = tmp_path_factory.mktemp("paper-run")
    return run_scenario(load_scenario(), out, progress=False)


def test_paper_run_follows_the_analytic_error_dynamics(paper_run):
    s = paper_run.summary
    # the 1 ms zero-order hold alone accounts for about 0.03 deg
    assert s["max_phi_error_vs_analytic_deg"] <= 0.05
    assert s["max_phi_error_vs_analytic_after_0.1s_deg"] <= 0.005
    assert s["phi_end_deg"] == pytest.approx(10.0, abs=1e-3)


def test_paper_run_has_three_internal_forces_that_converge_within_50_ms(paper_run):
    s = paper_run.summary
    assert s["dims"]["b_ext"] == 3 and s["dims"]["b"] == 1
    assert len(s["f_tilde_settling_1pct_s"]) == 3
    assert max(s["f_tilde_settling_1pct_s"]) <= 0.050
    assert min(abs(e) for e in s["f_tilde_initial_error"]) > 0.01  # there is an error to remove


def test_paper_run_fidelity(paper_run):
    s = paper_run.summary
    assert s["decoupling_residual_motion"] <= 1e-8
    assert s["decoupling_residual_force"] <= 1e-8
    assert s["max_constraint_violation_m"] <= 1e-9
    assert s["orthogonality_residual"] <= 1e-12
    assert s["min_friction_margin_after_0.2s_N"] >= 0.0
    assert s["internal_force_fallback_steps"] == 0
    assert s["max_force_prediction_error_N"] <= 1e-9


def test_paper_run_files(paper_run):
    files = paper_run.files
    for key in ("trajectory", "summary", "figure3", "friction", "result"):
        assert files[key].is_file() and files[key].stat().st_size > 0
    with files["trajectory"].open() as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    for column in ("t", "zeta_1", "zeta_d_1", "phi_deg", "phi_d_deg", "f_tilde_1", "f_tilde_3",
                   "f_tilde_d_3", "C11_normal_N", "C12_tangential_N", "C21_margin_N",
                   "constraint_violation_m"):
        assert column in header
    assert len(rows) == 1 + 1001  # one row per control period, t = 0 .. 1 s
    table = np.array(rows[1:], float)
    phi = table[:, header.index("phi_deg")]
    phi_d = table[:, header.index("phi_d_deg")]
    assert phi[0] == pytest.approx(0.0, abs=1e-12) and phi_d[0] == pytest.approx(-1.0, abs=1e-12)
    summary = json.loads(files["summary"].read_text())
    for key in ("dims", "orthogonality_residual", "max_constraint_violation_m",
                "min_friction_margin_N", "min_friction_margin_after_0.2s_N",
                "decoupling_residual_motion", "decoupling_residual_force", "wall_time_s",
                "real_time_factor", "max_phi_error_vs_analytic_deg",
                "max_phi_error_vs_analytic_after_0.1s_deg", "slip_events"):
        assert key in summary
    assert not list(files["summary"].parent.glob(".*.tmp"))  # no temporary file left behind


def test_zeta_is_phi_for_the_paper_grasp(paper_run):
    c = paper_run.result.controller
    phi = paper_run.result.object_pose[:, 2]
    np.testing.assert_allclose(c["zeta"][:, 0], phi, atol=1e-12)


def test_control_period_equal_to_dt_removes_the_hold_error():
    out = run_scenario(load_scenario(), write=False, duration=0.15, control_period=1e-4,
                       dt=1e-4, progress=False)
    assert out.summary["max_phi_error_vs_analytic_deg"] <= 0.005


def test_paper_lambda_runs_and_reports_the_friction_violation():
    with pytest.warns(FrictionFallbackWarning):
        out = run_scenario(load_scenario(), write=False, duration=0.1, lambda_choice="paper",
                           progress=False)
    s = out.summary
    assert s["lambda"] == "paper" and s["dims"]["b"] == 1
    assert s["friction_violated"]
    assert s["internal_force_fallback_steps"] > 0
    assert s["min_friction_margin_N"] < 0.0
    assert s["slip_events"], "the slip must be listed"
    # the fallback is counted with its first instant (the design is infeasible from the start)
    assert s["internal_force_fallback_first_t_s"] == 0.0
    lines = run_report(s)
    assert any(line.startswith(f"no feasible internal force at "
                               f"{s['internal_force_fallback_steps']} control steps (first at "
                               "t = 0.0000 s)") for line in lines)
    assert any(line.endswith("-- FRICTION VIOLATED (the no-sliding assumption fails)")
               for line in lines)


def test_the_summary_reports_conditioning_units_and_the_motion_outside_the_safc(paper_run):
    s = paper_run.summary
    state = load_scenario().grasp().initial_state()
    assert s["condition_numbers"] == decompose(state.J, state.G_O).condition_numbers
    assert s["active_coordinates_unit"] == "rad"  # the paper's SAFC is the rotation about z
    # the desired motion is a rotation about Sigma_O, inside the SAFC before and during the run
    assert s["desired_motion_outside_safc"] <= 1e-12
    assert 0.0 <= s["desired_motion_outside_safc_in_run"] <= 1e-9
    assert s["internal_force_fallback_first_t_s"] is None


def test_the_printed_report_gives_units_and_verdicts(paper_run):
    lines = run_report(paper_run.summary)
    assert lines[1] == "condition numbers: J 2.5, G_O 15.4, E~_P2 G_OJ 1"
    assert lines[3].startswith("max constraint violation ") and lines[3].endswith(
        " m (<= 1e-09: met)")
    assert "; 0 slip events (friction held)" in lines[4]
    phi = next(line for line in lines if line.startswith("phi vs analytic"))
    assert phi.count(": met)") == 2 and "NOT MET" not in phi
    assert "rad, after 0.1 s" in next(line for line in lines if line.startswith("active"))
    assert lines[-2] == ("internal-force errors below 1 % of their value before control: "
                         "f~_1 1.0 ms, f~_2 1.0 ms, f~_3 1.0 ms")


def test_a_short_run_says_what_it_cannot_report(paper_run):
    short = dict(paper_run.summary, **{"min_friction_margin_after_0.2s_N": None,
                                       "f_tilde_settling_1pct_s": [None, 0.001]})
    lines = run_report(short)
    assert "(the run is shorter than 0.2 s)" in lines[4]
    assert lines[-2].endswith("f~_1 not within the run, f~_2 1.0 ms")
    assert run_report(dict(short, f_tilde_settling_1pct_s=[]))[-2] == (
        "no internal-force components (b = 0)")


@pytest.mark.parametrize(
    ("K_P", "K_V", "e0", "de0"),
    [(1e4, 100.0, -0.01, 0.0), (1e4, 200.0, 0.02, 1.0), (100.0, 5.0, 1.0, -3.0)],
)
def test_analytic_error_matches_the_closed_form(K_P, K_V, e0, de0):
    """Under-damped, critically damped and lightly damped cases against the textbook solution."""
    t = np.linspace(0.0, 0.2, 201)
    got = analytic_error(np.array([e0]), np.array([de0]), np.array([[K_P]]), np.array([[K_V]]), t)
    zeta = K_V / (2.0 * math.sqrt(K_P))
    wn = math.sqrt(K_P)
    if abs(zeta - 1.0) < 1e-12:
        expected = (e0 + (de0 + wn * e0) * t) * np.exp(-wn * t)
    else:
        wd = wn * math.sqrt(1.0 - zeta**2)
        expected = np.exp(-zeta * wn * t) * (
            e0 * np.cos(wd * t) + (de0 + zeta * wn * e0) / wd * np.sin(wd * t))
    np.testing.assert_allclose(got[:, 0], expected, atol=1e-12 * max(1.0, abs(e0), abs(de0)))


def test_cli_run_writes_the_files(tmp_path, capsys):
    code = main(["run", "--duration", "0.05", "--out", str(tmp_path / "run"), "--no-progress"])
    assert code == 0
    text = capsys.readouterr().out
    assert "decoupling residuals" in text and str(tmp_path / "run") in text
    for name in ("trajectory.csv", "summary.json", "figure3.png", "friction.png", "result.npz"):
        assert (tmp_path / "run" / name).is_file()


def test_a_builtin_file_name_is_found_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert load_scenario("paper-sec8.toml").name == "paper-sec8"
    (tmp_path / "paper-sec8.toml").write_text('name = "mine"\n')  # a local file comes first
    with pytest.raises(HybridGraspError, match="mine|hand"):
        load_scenario("paper-sec8.toml")


def test_cli_run_unknown_scenario_is_an_error(capsys):
    assert main(["run", "no-such-scenario"]) == 2
    assert "no scenario" in capsys.readouterr().err


def test_cli_scenarios_lists_the_builtin_ones(capsys):
    assert main(["scenarios"]) == 0
    assert "paper-sec8 (default)" in capsys.readouterr().out


def test_allegro_envelope_run_meets_the_fidelity_bars(tmp_path):
    """The spatial scenario: decoupling, constraint, analytic error dynamics, friction, files."""
    out = run_scenario(load_scenario("allegro-envelope"), tmp_path, duration=0.3, progress=False)
    s = out.summary
    d = s["dims"]
    assert d["D"] == 6 and d["a_tilde"] > 0 and d["p"] > 0
    assert s["decoupling_residual_motion"] <= 1e-8
    assert s["decoupling_residual_force"] <= 1e-8
    assert s["max_constraint_violation_m"] <= 1e-9
    # the 1 deg initial error decays as e'' + K_V e' + K_P e = 0, up to the 1 ms hold [rad]
    assert s["max_active_error_vs_analytic"] <= 1e-3
    assert s["max_active_error_vs_analytic_after_0.1s"] <= 1e-4
    assert s["min_friction_margin_N"] >= 0.0 and not s["slip_events"]
    assert max(s["f_tilde_settling_1pct_s"]) <= 0.050
    for key in ("trajectory", "summary", "figure3", "friction", "result"):
        assert out.files[key].is_file()


def test_cli_warnings_once_each_then_a_tally(tmp_path, capsys):
    """Each distinct warning is printed once, when it first happens; repeats are counted."""
    code = main(["run", "--lambda", "paper", "--duration", "0.05", "--out", str(tmp_path / "r"),
                 "--no-progress"])
    assert code == 0
    err = capsys.readouterr().err.splitlines()
    first = [line for line in err if line.startswith("hybrid-grasp: warning: internal forces "
                                                     "infeasible")]
    assert first and len(first) == len(set(first))  # no line twice
    tally = [line for line in err if " repeated " in line]
    assert tally and all(re.match(r"hybrid-grasp: warning: \w+ repeated \d+ times in all: ", line)
                         for line in tally)
    counts = sum(int(re.search(r"repeated (\d+) times", line)[1]) for line in tally
                 if "FrictionFallbackWarning" in line)
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert counts <= summary["internal_force_fallback_steps"]


def test_the_fingertip_takes_the_face_normal(paper_run):
    """C21 (finger 2's tip on the object's right face) has its normal fixed to the object: after
    the 10 deg turn its friction margin is 0.329 N, where a normal fixed to the tip link would say
    0.400 N (the tip turns 14.8 deg relative to the face); the other figures do not change."""
    grasp = load_scenario().grasp()
    assert grasp.normal_on == ("link", "link", "object")
    margins = paper_run.result.friction_margins[-1]
    assert margins[2] == pytest.approx(0.3290, abs=5e-4)
    contacts = [dataclasses.replace(c, normal_on="link") for c in grasp.contacts]
    link_fixed = Grasp(grasp.hand, grasp.object, contacts, grasp.q0)
    last = paper_run.result
    s = link_fixed.state(last.q[-1, :grasp.hand.nq], last.pose_at(last.t.size - 1))
    f = last.forces[-1]
    assert friction_margins(s.normals, s.tangents, f, grasp.mu)[2] == pytest.approx(
        0.3998, abs=5e-4)
    tip = last.pose_at(last.t.size - 1).rotation.T @ s.normals[2]  # the link normal, in Sigma_O
    assert math.degrees(math.atan2(tip[1], -tip[0])) == pytest.approx(14.8, abs=0.1)
