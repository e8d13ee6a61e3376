"""Tests of the ``hybrid-grasp`` command line (hybrid_grasp.cli): analyze [--json], scenarios.

The JSON report of the paper's scenario is compared with the values derived by hand in
reference_problems; one test runs the installed console script in a subprocess.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hybrid_grasp.cli import main
from hybrid_grasp.scenario import builtin_scenarios
from tests import reference_problems as rp

EXACT = 1e-12


def check_paper_report(report: dict) -> None:
    answers = rp.paper_known_answers()
    assert report["scenario"] == "paper-sec8"
    assert (report["D"], report["d"], report["M"], report["L"]) == (3, 2, 4, 3)
    np.testing.assert_allclose(np.array(report["J"]), answers.J, rtol=0.0, atol=EXACT)
    np.testing.assert_allclose(np.array(report["G_O"]), answers.G_O, rtol=0.0, atol=EXACT)
    contacts = report["contacts"]
    assert [c["name"] for c in contacts] == ["C11", "C12", "C21"]
    assert [c["link"] for c in contacts] == ["finger1_link1", "finger1_link2", "finger2_tip"]
    assert [c["mu"] for c in contacts] == [0.3, 0.3, 0.3]
    np.testing.assert_allclose([c["point"] for c in contacts], answers.points, rtol=0, atol=EXACT)
    np.testing.assert_allclose([c["normal"] for c in contacts], answers.normals, rtol=0, atol=EXACT)
    dims = report["dims"]
    assert {key: dims[key] for key in answers.dims} == answers.dims


def test_analyze_json(capsys):
    assert main(["analyze", "--json"]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    report = json.loads(captured.out)
    assert {"J", "G_O", "contacts", "D", "d", "M", "dims"} <= set(report)
    check_paper_report(report)


@pytest.mark.parametrize("source", ["paper-sec8", "path"])
def test_analyze_json_named_scenario(capsys, source):
    argument = str(builtin_scenarios()["paper-sec8"]) if source == "path" else source
    assert main(["analyze", argument, "--json"]) == 0
    check_paper_report(json.loads(capsys.readouterr().out))


def test_analyze_summary(capsys):
    assert main(["analyze"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0].startswith("Scenario paper-sec8: Paper Sec. VIII")
    assert lines[1] == "hand two_finger_planar.urdf (planar, D = 3, d = 2, M = 4), 3 contacts:"
    for name, link in (("C11", "finger1_link1"), ("C12", "finger1_link2"), ("C21", "finger2_tip")):
        assert any(line.split()[:3] == [name, "on", link] for line in lines)
    assert "J (6 x 4):" in lines and "G_O (3 x 6):" in lines
    first_row = lines[lines.index("J (6 x 4):") + 1]
    expected_row = rp.paper_known_answers().J[0]
    np.testing.assert_allclose([float(x) for x in first_row.strip(" []").split(",")], expected_row,
                               rtol=0.0, atol=5e-7)  # printed with 6 decimals
    assert "rank J = 4, rank G_O = 3" in out
    assert "hybrid active/passive closure" in out


def test_scenarios_lists_the_builtin_ones(capsys):
    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == len(builtin_scenarios())
    assert any(line.startswith("paper-sec8 (default): Paper Sec. VIII") for line in lines)


@pytest.mark.parametrize(
    ("contents", "message"),
    [
        (None, "hybrid-grasp: error: no scenario '"),  # no such file
        ("[hand\n", "invalid TOML"),
        ("name = 'x'\n", "hybrid-grasp: error: hand: is required"),
    ],
)
def test_bad_scenario_exits_with_code_2(tmp_path, capsys, contents, message):
    path = tmp_path / "bad.toml"
    if contents is not None:
        path.write_text(contents)
    assert main(["analyze", str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert message in captured.err
    assert captured.err.startswith("hybrid-grasp: error: ")


def test_invalid_scenario_value_exits_with_code_2(tmp_path, capsys):
    text = builtin_scenarios()["paper-sec8"].read_text().replace("mu = 0.3", "mu = 0.0", 1)
    path = tmp_path / "zero-mu.toml"
    path.write_text(text)
    assert main(["analyze", "--json", str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == ("hybrid-grasp: error: contacts[0].mu: must be a finite number > 0, "
                            "got 0.0\n")


def test_missing_command_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as info:
        main([])
    assert info.value.code == 2
    assert "usage: hybrid-grasp" in capsys.readouterr().err


def _console_script() -> str:
    script = Path(sys.executable).parent / "hybrid-grasp"
    return str(script) if script.is_file() else shutil.which("hybrid-grasp")


def test_console_script_analyze_json(tmp_path):
    script = _console_script()
    assert script is not None, "the hybrid-grasp console script is not installed"
    result = subprocess.run([script, "analyze", "--json"], cwd=tmp_path, capture_output=True,
                            text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stderr
    check_paper_report(json.loads(result.stdout))


def test_console_script_bad_scenario(tmp_path):
    result = subprocess.run([_console_script(), "analyze", "no-such-scenario"], cwd=tmp_path,
                            capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 2
    assert result.stdout == ""
    assert result.stderr.startswith("hybrid-grasp: error: no scenario 'no-such-scenario'")
