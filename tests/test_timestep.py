"""Tests of hybrid_grasp.timestep: choosing dt by comparing a run with a finer one.

The check's figures are tested against the runs themselves (recomputed here from the two
results), against the RK4 error's fourth order in dt (halving the step divides the differences
by about 16), and on the built-in paper scenario, whose dt = 1e-3 s rests on them.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pinocchio as pin
import pytest

from hybrid_grasp import load_scenario
from hybrid_grasp.cli import main
from hybrid_grasp.exceptions import ConfigurationError, ScenarioError
from hybrid_grasp.experiment import run_scenario
from hybrid_grasp.timestep import check_timestep

#: A short paper run: the motion's first 50 ms, where the error dynamics are fastest.
SHORT = 0.05


@pytest.fixture(scope="module")
def paper():
    return load_scenario()


def test_the_papers_step_changes_phi_and_the_forces_by_round_off_sizes(paper):
    """The built-in scenario's dt = 1e-3 s against 1e-4 s over the whole 1 s run: the figures
    its file quotes (phi 1.2e-10 deg, forces 8.7e-10 N), bounded here with a factor 4 of slack
    for other machines' round-off."""
    assert paper.simulation.dt == 1e-3
    check = check_timestep(paper, 1e-3)
    assert check.reference_dt == pytest.approx(1e-4, rel=1e-12)
    assert (check.steps, check.reference_steps) == (1000, 10000)
    assert np.degrees(check.rotation_error) < 5e-10
    assert check.force_error < 4e-9
    assert check.position_error < 1e-12  # (the object only turns about Sigma_O)
    assert check.violation < 1e-15


def test_the_figures_are_the_runs_differences(paper):
    check = check_timestep(paper, 1e-3, 2.5e-4, duration=SHORT)
    runs = [run_scenario(paper, write=False, progress=False, duration=SHORT, dt=dt).result
            for dt in (1e-3, 2.5e-4)]
    a, b = runs
    assert check.force_error == np.abs(a.forces - b.forces).max()
    assert check.torque_error == np.abs(a.tau - b.tau).max()
    angles = [np.linalg.norm(pin.log3(a.pose_at(k).rotation.T @ b.pose_at(k).rotation))
              for k in range(a.t.size)]
    assert check.rotation_error == pytest.approx(max(angles), rel=1e-12)
    assert check.rotation_error > 0.0 and check.force_error > 0.0  # a real difference


def test_the_differences_shrink_at_rk4s_order(paper):
    """Errors at dt and dt / 2 against a step 8 times finer: RK4's fourth order makes their
    ratio about 2^4 = 16 (with the reference's own error and the zero-order hold, between 8
    and 32)."""
    fine = 1.25e-4
    coarse = check_timestep(paper, 1e-3, fine, duration=SHORT)
    half = check_timestep(paper, 5e-4, fine, duration=SHORT)
    for name in ("rotation_error", "force_error"):
        ratio = getattr(coarse, name) / getattr(half, name)
        assert 8.0 < ratio < 32.0, (name, ratio)


def test_bad_steps_are_named(paper):
    with pytest.raises(ConfigurationError, match="reference_dt"):
        check_timestep(paper, 1e-4, 1e-3)
    with pytest.raises(ScenarioError, match="controller.period: must be a whole multiple of "
                                            "simulation.dt = 0.0003"):
        check_timestep(paper, 1e-3, 3e-4, duration=SHORT)


def test_a_frictional_run_is_checked_at_the_frictional_step(paper):
    """With simulation.frictional.dt set, the frictional model's step is the one checked (and
    the bilateral step is left alone)."""
    assert paper.simulation.frictional.dt == 1e-4
    assert paper.simulation.dt_of("frictional") == 1e-4
    assert paper.simulation.dt_of("mujoco") == 1e-4
    assert paper.simulation.dt_of("bilateral") == 1e-3
    check = check_timestep(paper, 1e-3, 5e-4, contacts="frictional", duration=0.01)
    assert check.contacts == "frictional"
    assert (check.steps, check.reference_steps) == (10, 20)
    no_frictional_dt = dataclasses.replace(paper, simulation=dataclasses.replace(
        paper.simulation, frictional=dataclasses.replace(paper.simulation.frictional, dt=None)))
    assert no_frictional_dt.simulation.dt_of("frictional") == 1e-3


def test_the_command_line_prints_the_check(capsys):
    assert main(["check-dt", "--dt", "1e-3", "--reference", "5e-4", "--duration", "0.01",
                 "--json", "--no-progress"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["dt"] == 1e-3 and report["reference_dt"] == 5e-4
    assert report["rotation_error_deg"] == pytest.approx(np.degrees(report["rotation_error"]))
    assert main(["check-dt", "--dt", "1e-3", "--duration", "0.01", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "dt = 0.001 s (10 steps" in text and "against 0.0001 s" in text
