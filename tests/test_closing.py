"""Tests of hybrid_grasp.closing and ``hybrid-grasp close``: hands that close on objects until
their links touch, never through them, and the closed grasp written as a scenario that runs."""

from __future__ import annotations

import dataclasses
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest

from hybrid_grasp import load_scenario
from hybrid_grasp.cli import main
from hybrid_grasp.closing import AT_LIMIT, TOUCHED, close_hand
from hybrid_grasp.contact_detection import ContactDetector
from hybrid_grasp.exceptions import ConfigurationError, ScenarioError
from hybrid_grasp.files import toml_text
from hybrid_grasp.scenario import closed_scenario, load_closing_problem, parse_scenario

CLOSING = Path(__file__).parents[1] / "scenarios" / "closing"
TOL = 1e-4


@pytest.fixture(scope="module")
def paper():
    return load_scenario()


def test_a_finger_closes_until_it_touches_and_never_goes_through(paper):
    q_open = paper.q0.copy()
    q_open[2:] = [0.9, 1.4]  # finger 2 opened away from the object
    closed = close_hand(paper.hand, paper.object, q_open, paper.object.pose,
                        joints=["finger2_joint1", "finger2_joint2"], speeds=[1.0, -1.0])
    assert closed.stopped == {"finger2_joint1": TOUCHED, "finger2_joint2": TOUCHED}
    assert np.any(closed.q[2:] != q_open[2:]) and np.array_equal(closed.q[:2], q_open[:2])
    gaps = ContactDetector(paper.hand, paper.object).link_gaps(closed.q, paper.object.pose)
    assert min(gaps.values()) >= -TOL  # no link inside the object beyond the tolerance
    finger2 = [c for c in closed.contacts if c.link.startswith("finger2")]
    assert finger2 and all(abs(c.gap) <= TOL for c in finger2)


def test_a_joint_closing_away_from_the_object_stops_at_its_limit(paper):
    q_open = paper.q0.copy()
    q_open[2:] = [0.9, 1.4]
    closed = close_hand(paper.hand, paper.object, q_open, paper.object.pose,
                        joints=["finger2_joint2"], speeds=[1.0], step=0.05)
    assert closed.stopped == {"finger2_joint2": AT_LIMIT}
    assert closed.q[3] == pytest.approx(paper.hand.model.upperPositionLimit[3], abs=1e-12)


def test_bad_closing_options_are_named(paper):
    with pytest.raises(ConfigurationError, match="joints must be joint names of the hand"):
        close_hand(paper.hand, paper.object, paper.q0, paper.object.pose, joints=["elbow"])
    with pytest.raises(ConfigurationError, match="speeds must be non-zero relative speeds"):
        close_hand(paper.hand, paper.object, paper.q0, paper.object.pose,
                   joints=["finger2_joint1"], speeds=[0.0])


@pytest.mark.parametrize("name", ["allegro-box", "allegro-cylinder"])
def test_the_allegro_hand_envelops_a_box_and_a_cylinder(tmp_path, name):
    """At least 6 contacts on at least 3 fingers, proximal phalanges among them; every contact
    within the tolerance and no link inside the object; the written scenario loads, and its
    contacts are the closed grasp's."""
    problem = load_closing_problem(CLOSING / f"{name}.toml")
    closed = close_hand(problem.hand, problem.object, problem.q_open, problem.object.pose,
                        joints=problem.joints, tolerance=problem.tolerance)
    finger_of = {0: "index", 1: "index", 2: "index", 3: "index", 4: "middle", 5: "middle",
                 6: "middle", 7: "middle", 8: "ring", 9: "ring", 10: "ring", 11: "ring",
                 12: "thumb", 13: "thumb", 14: "thumb", 15: "thumb"}
    numbers = [int(float(c.link.split("_")[1].replace("0_tip", "0"))) for c in closed.contacts
               if c.link != "palm_link"]
    assert len(closed.contacts) >= 6
    assert len({finger_of[n] for n in numbers}) >= 3
    assert {"link_1.0", "link_5.0", "link_9.0"} & {c.link for c in closed.contacts}  # proximal
    if name == "allegro-cylinder":  # placed against the palm: the palm touches too
        assert "palm_link" in {c.link for c in closed.contacts}
    assert all(-TOL <= c.gap <= TOL for c in closed.contacts)
    detector = ContactDetector(problem.hand, problem.object)
    assert min(detector.link_gaps(closed.q, problem.object.pose).values()) >= -TOL
    data = closed_scenario(problem, closed.q, closed.contacts)
    assert tomllib.loads(toml_text(data)) == data  # the file says exactly this
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        grasp = parse_scenario(data, source=str(tmp_path / "closed.toml")).grasp()
    np.testing.assert_allclose(grasp.initial_state().points,
                               [c.point for c in closed.contacts], atol=1e-12)
    assert grasp.normal_on == tuple(c.normal_on for c in closed.contacts)


def test_hybrid_grasp_close_writes_a_scenario_that_runs(tmp_path, capsys):
    out = tmp_path / "box-closed.toml"
    assert main(["close", str(CLOSING / "allegro-box.toml"), "--out", str(out), "--html"]) == 0
    text = capsys.readouterr().out
    assert f"wrote {out}; run it with: hybrid-grasp run {out}" in text
    page = out.with_suffix(".html")
    assert f"the closed grasp: {page}" in text and page.stat().st_size > 10_000
    assert main(["run", str(out), "--duration", "0.02", "--out", str(tmp_path / "run"),
                 "--no-progress"]) == 0
    summary = capsys.readouterr().out
    assert "(<= 1e-08: met)" in summary and "m (<= 1e-09: met)" in summary
    assert main(["close", str(CLOSING / "allegro-box.toml"), "--out", str(out)]) == 2
    assert "--out must be a new file (give --force to replace it)" in capsys.readouterr().err


def test_bad_closing_settings_in_a_file_are_named_by_key_path():
    problem = dataclasses.replace(load_closing_problem(CLOSING / "allegro-box.toml"),
                                  speeds=(1.0, 2.0))
    with pytest.raises(ScenarioError) as info:
        problem.close()
    assert str(info.value).startswith("closing.speeds: must be 12 relative speeds")
