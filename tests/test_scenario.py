"""Tests of hybrid_grasp.scenario: the TOML loader, the built-in paper-sec8 scenario and errors.

Errors are provoked by copying the paper's TOML (tomllib) and mutating one key; each must be a
ScenarioError whose message starts with the key path and names the bad value.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from hybrid_grasp import Scenario, load_scenario
from hybrid_grasp.controller import ControllerSettings
from hybrid_grasp.descriptions import project_urdf
from hybrid_grasp.exceptions import ConfigurationError, HybridGraspError, ScenarioError
from hybrid_grasp.experiment import build_controller
from hybrid_grasp.problems import load_problem
from hybrid_grasp.scenario import (
    DEFAULT_SCENARIO,
    builtin_scenarios,
    parse_scenario,
)
from tests import reference_problems as rp

DELETE = object()  # marker: remove the key instead of setting it
#: An Allegro configuration within the joint limits (the registry's ``allegro-links`` q0: 30 % of
#: the way from each lower to upper limit).
ALLEGRO_LINKS_Q0 = load_problem("allegro-links", contacts=1).q0


def paper_dict() -> dict:
    """A fresh copy of the built-in paper-sec8 scenario as parsed TOML."""
    return tomllib.loads(builtin_scenarios()["paper-sec8"].read_text())


def mutate(data: dict, path: tuple, value) -> dict:
    table = data
    for key in path[:-1]:
        table = table[key]
    if value is DELETE:
        del table[path[-1]]
    else:
        table[path[-1]] = value
    return data


# ---------------------------------------------------------------------- the built-in scenario
def test_builtin_scenarios():
    scenarios = builtin_scenarios()
    assert DEFAULT_SCENARIO == "paper-sec8"
    assert "paper-sec8" in scenarios
    assert scenarios["paper-sec8"].name == "paper-sec8.toml" and scenarios["paper-sec8"].is_file()


@pytest.mark.parametrize("source", [None, "paper-sec8", "path", "str-path"])
def test_load_paper_scenario(source):
    path = builtin_scenarios()["paper-sec8"]
    argument = {"path": path, "str-path": str(path)}.get(source, source)
    scenario = load_scenario(argument)
    assert isinstance(scenario, Scenario)
    assert scenario.name == "paper-sec8"
    assert scenario.source == str(path)
    assert scenario.description.startswith("Paper Sec. VIII")


def test_paper_scenario_content():
    scenario = load_scenario("paper-sec8")
    answers = rp.paper_known_answers()
    assert scenario.hand.mode == "planar"
    assert scenario.hand.urdf_path.name == "two_finger_planar.urdf"
    np.testing.assert_array_equal(scenario.hand.gravity, [0.0, -9.81, 0.0])
    np.testing.assert_allclose(scenario.q0, answers.q0, rtol=0.0, atol=1e-12)
    obj = scenario.object
    assert obj.mass == 0.408
    np.testing.assert_array_equal(obj.pose.translation, np.zeros(3))
    np.testing.assert_array_equal(obj.pose.rotation, np.eye(3))
    np.testing.assert_allclose(obj.com[:2], answers.center_of_gravity, rtol=0.0, atol=1e-15)
    assert [c.name for c in scenario.contacts] == ["C11", "C12", "C21"]
    assert [c.link for c in scenario.contacts] == ["finger1_link1", "finger1_link2", "finger2_tip"]
    assert all(c.mu == 0.3 and c.frame == "world" for c in scenario.contacts)
    np.testing.assert_allclose([c.point for c in scenario.contacts], answers.points, atol=1e-15)
    np.testing.assert_allclose([c.normal for c in scenario.contacts], answers.normals, atol=1e-15)


def test_paper_scenario_settings():
    scenario = load_scenario("paper-sec8")
    c, f, m, s = scenario.controller, scenario.internal_forces, scenario.motion, scenario.simulation
    assert (c.K_P, c.K_V, c.K_I, c.period, c.lambda_choice) == (1e4, 100.0, 100.0, 1e-3, "ext")
    assert (c.posture_stiffness, c.posture_damping) == (0.0, 0.0)
    assert (c.design_mode, c.external_wrench) == ("online", None)  # from [internal_forces]
    assert (f.criterion, f.safety, f.min_normal_force) == ("force", 0.8, 0.5)
    assert (f.max_normal_force, f.facets, f.fallback) == (50.0, 8, True)
    assert (m.duration, m.axis, m.start_angle_deg, m.end_angle_deg) == (1.0, (0.0, 0.0, 1.0),
                                                                        -1.0, 10.0)
    assert m.start_translation == m.end_translation == (0.0, 0.0, 0.0)
    assert (s.dt, s.duration, s.integrator, s.gravity, s.stop_on_slip) == (1e-3, 1.0, "rk4", True,
                                                                          False)
    assert s.frictional.dt == 1e-4 and s.time_steps() == {"simulation.dt": 1e-3}
    frictional = dataclasses.replace(s, contacts="frictional")
    assert frictional.time_steps() == {"simulation.dt": 1e-3, "simulation.frictional.dt": 1e-4}


def test_paper_scenario_grasp():
    scenario = load_scenario("paper-sec8")
    grasp = scenario.grasp()
    kin = grasp.state(scenario.q0, grasp.object_pose0)
    answers = rp.paper_known_answers()
    np.testing.assert_allclose(kin.J, answers.J, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(kin.G_O, answers.G_O, rtol=0.0, atol=1e-12)
    assert grasp.names == ("C11", "C12", "C21")


def test_parse_scenario_leaves_its_input_untouched():
    data = paper_dict()
    before = copy.deepcopy(data)
    scenario = parse_scenario(data, source="copy.toml")
    assert data == before
    assert scenario.name == "paper-sec8" and scenario.source == "copy.toml"


def test_name_defaults_to_the_file_stem(tmp_path):
    text = builtin_scenarios()["paper-sec8"].read_text().replace('name = "paper-sec8"\n', "")
    path = tmp_path / "my-grasp.toml"
    path.write_text(text)
    assert load_scenario(path).name == "my-grasp"


def test_defaults_when_optional_tables_are_absent():
    data = paper_dict()
    for table in ("controller", "internal_forces", "motion", "simulation"):
        del data[table]
    scenario = parse_scenario(data)
    assert scenario.controller == ControllerSettings()
    assert scenario.motion.axis == (0.0, 0.0, 1.0) and scenario.motion.end_angle_deg == 0.0
    assert scenario.simulation.dt == 1e-4 and scenario.internal_forces.safety == 0.8


def test_q0_in_radians_and_gain_matrices():
    data = paper_dict()
    del data["hand"]["q0_deg"]
    data["hand"]["q0"] = [0.1, 0.2, 0.3, 0.4]
    data["controller"]["K_P"] = [1.0, 2.0]
    data["controller"]["K_V"] = [[1.0, 0.0], [0.0, 2.0]]
    data["controller"]["period"] = 1e-3  # equal to simulation.dt: allowed
    data["contacts"] = data["contacts"][:1]
    scenario = parse_scenario(data)
    np.testing.assert_array_equal(scenario.q0, [0.1, 0.2, 0.3, 0.4])
    np.testing.assert_array_equal(scenario.controller.K_P, [1.0, 2.0])
    np.testing.assert_array_equal(scenario.controller.K_V, np.diag([1.0, 2.0]))
    assert scenario.controller.period == 1e-3


def test_simulation_without_gravity_zeroes_the_hand_gravity():
    data = mutate(paper_dict(), ("simulation", "gravity"), False)
    scenario = parse_scenario(data)
    np.testing.assert_array_equal(scenario.hand.gravity, np.zeros(3))
    np.testing.assert_array_equal(scenario.hand.model.gravity.linear, np.zeros(3))


def test_spatial_allegro_scenario():
    q0 = ALLEGRO_LINKS_Q0
    data = {
        "name": "allegro-test",
        "hand": {"urdf": "allegro_right_hand", "q0": q0.tolist(),
                 "gravity": [0.0, 0.0, -1.0]},
        "object": {"mass": 0.1, "size": [0.05, 0.06, 0.07], "center_of_gravity": [0.05, 0.0, 0.08],
                   "rotation_deg": [10.0, 20.0, 30.0]},
        "contacts": [
            {"link": "link_3.0_tip", "point": [0.003, 0.0, 0.004], "normal": [0.0, 0.0, 1.0],
             "mu": 0.5, "frame": "link"},
            {"link": "palm_link", "point": [0.01, 0.02, -0.03], "normal": [1.0, 0.0, 0.0],
             "mu": 0.5, "frame": "link", "name": "palm"},
        ],
        "motion": {"axis": [1.0, 1.0, 0.0], "end": {"rotation_deg": 5.0,
                                                  "translation": [0.01, 0.0, 0.0]}},
        "internal_forces": {"external_wrench": [0.0, 0.0, -1.0, 0.0, 0.0, 0.0]},
    }
    scenario = parse_scenario(data)
    assert scenario.hand.mode == "spatial" and scenario.hand.nv == 16
    np.testing.assert_array_equal(scenario.hand.gravity, [0.0, 0.0, -1.0])
    expected = pin.rpy.rpyToMatrix(*np.radians([10.0, 20.0, 30.0]))
    np.testing.assert_allclose(scenario.object.pose.rotation, expected, rtol=0.0, atol=1e-15)
    assert [c.name for c in scenario.contacts] == ["C0", "palm"]
    s = 1.0 / math.sqrt(2.0)
    assert scenario.motion.axis == pytest.approx((s, s, 0.0), abs=1e-15)
    assert scenario.motion.end_translation == (0.01, 0.0, 0.0)
    assert scenario.controller.external_wrench == (0.0, 0.0, -1.0, 0.0, 0.0, 0.0)
    grasp = scenario.grasp()
    J = grasp.state(scenario.q0, grasp.object_pose0).J
    assert J.shape == (6, 16) and np.all(J[3:] == 0.0)  # the palm contact's rows


# ---------------------------------------------------------------------- errors
ERRORS = [
    # (key path, new value or DELETE, the exception's path, the message's start)
    (("contacts", 2, "normal"), [0, 0], "contacts[2].normal",
     "contacts[2].normal: must be a non-zero 2"),
    (("contacts", 0, "mu"), 0, "contacts[0].mu",
     "contacts[0].mu: must be a finite number > 0, got 0"),
    (("contacts", 0, "mu"), -0.3, "contacts[0].mu",
     "contacts[0].mu: must be a finite number > 0, got -0.3"),
    (("contacts", 0, "mu"), "high", "contacts[0].mu",
     "contacts[0].mu: must be a finite number > 0, got 'high'"),
    (("contacts", 0, "mu"), math.nan, "contacts[0].mu",
     "contacts[0].mu: must be a finite number > 0, got nan"),
    (("contacts", 1, "link"), "finger3_link1", "contacts[1].link",
     "contacts[1].link: 'finger3_link1' is not in the hand; its links are: palm, "
     "finger1_link1, finger1_link2, "
     "finger1_tip, finger2_link1, finger2_link2, finger2_tip"),
    (("contacts", 0, "point"), [1, 2, 3, 4], "contacts[0].point",
     "contacts[0].point: must be a finite 2- or 3-vector [m], got [1, 2, 3, 4]"),
    (("contacts", 0, "point"), [0.0, "a"], "contacts[0].point",
     "contacts[0].point: must be a finite 2- or 3-vector [m], got [0.0, 'a']"),
    # a 3-vector point with the scenario's 2-vector normal: the contact itself is inconsistent
    (("contacts", 0, "point"), [0, 0, 1], "contacts[0].normal",
     "contacts[0].normal: must be a finite 3-vector like the point, got "),
    (("contacts", 0, "normal"), [1, 1], "contacts[0].normal",
     "contacts[0].normal: must be a unit vector (to 0.0001), got [1.0, 1.0]"),
    (("contacts", 0, "normal"), [0, 0], "contacts[0].normal",
     "contacts[0].normal: must be a non-zero 2-vector, got [0, 0]"),
    (("contacts", 0, "frame"), "body", "contacts[0].frame",
     "contacts[0].frame: must be one of 'world', 'link', got 'body'"),
    (("contacts", 0, "mu"), DELETE, "contacts[0].mu", "contacts[0].mu: is required"),
    (("contacts", 2, "link"), DELETE, "contacts[2].link", "contacts[2].link: is required"),
    (("contacts", 0, "colour"), "red", "contacts[0]", "contacts[0]: unknown key 'colour' "
     "(known keys: name, link, point, normal, mu, frame, normal_on, near)"),
    (("contacts", 1), 3, "contacts[1]", "contacts[1]: must be a table, got 3"),
    (("contacts",), [], "contacts",
     "contacts: must be \"auto\" or a non-empty array of tables"),
    (("contacts",), {"link": "palm"}, "contacts",
     "contacts: must be \"auto\" or a non-empty array of tables"),
    (("contacts",), DELETE, "contacts", "contacts: is required"),
    (("hand",), DELETE, "hand", "hand: is required"),
    (("hand",), "two_finger_planar", "hand", "hand: must be a table, got 'two_finger_planar'"),
    (("hand", "urdf"), DELETE, "hand.urdf", "hand.urdf: is required"),
    (("hand", "urdf"), "shadow_hand", "hand.urdf",
     "hand.urdf: no hand 'shadow_hand': not a URDF file, a project hand or an "
     "example-robot-data robot (hybrid_grasp.descriptions.available_hands() lists them all)"),
    (("hand", "urdf"), 3, "hand.urdf", "hand.urdf: must be a string, got 3"),
    (("hand", "mode"), "3d", "hand.mode", "hand.mode: must be 'planar' or 'spatial', got '3d'"),
    (("hand", "q0_deg"), [1, 2], "hand.q0_deg",
     "hand.q0_deg: must be a finite vector of the hand's 4 joint values, got [1, 2]"),
    (("hand", "q0_deg"), DELETE, "hand.q0", "hand.q0: give exactly one of q0 and q0_deg"),
    (("hand", "q0"), [0, 0, 0, 0], "hand.q0", "hand.q0: give exactly one of q0 and q0_deg"),
    (("hand", "gravity"), [0, 0, -9.81], "hand.gravity",
     "hand.gravity: a planar hand needs gravity in the x-y plane, got [0.0, 0.0, -9.81]"),
    (("hand", "gravity"), [0, -9.81], "hand.gravity",
     "hand.gravity: must be a finite 3-vector [m/s^2], got [0, -9.81]"),
    (("hand", "colour"), 1, "hand",
     "hand: unknown key 'colour' (known keys: urdf, mode, gravity, q0, q0_deg)"),
    (("object",), DELETE, "object", "object: is required"),
    (("object", "mass"), 0, "object.mass",
     "object.mass: must be a finite number in (0, 1e+06] [kg], got 0"),
    (("object", "mass"), -0.4, "object.mass",
     "object.mass: must be a finite number in (0, 1e+06] [kg], got -0.4"),
    (("object", "mass"), "heavy", "object.mass",
     "object.mass: must be a finite number in (0, 1e+06] [kg], got 'heavy'"),
    (("object", "mass"), True, "object.mass",
     "object.mass: must be a finite number in (0, 1e+06] [kg], got True"),
    (("object", "mass"), DELETE, "object.mass", "object.mass: is required"),
    (("object", "size"), [0.1, -1], "object.size",
     "object.size: must be positive box sides [m] (the third may be 0: a thin plate), got "
     "[0.1, -1]"),
    (("object", "size"), DELETE, "object", "object: give the object's size (a box), shape or "
     "inertia"),
    (("object", "inertia"), "abc", "object.inertia",
     "object.inertia: must be a 3x3 matrix [kg m^2], got 'abc'"),
    (("object", "shape"), "cone", "object.shape",
     "object.shape: must be one of 'box', 'cylinder', 'sphere', 'capsule', 'mesh', got 'cone'"),
    (("object", "shape"), "cylinder", "object.shape",
     "object.shape: must be given with exactly its dimensions (a cylinder needs length, radius; "
     "got size), got 'cylinder'"),
    (("object", "radius"), 0.03, "object.radius",
     "object.radius: belongs to a shape: give object.shape too"),
    (("object", "center_of_gravity"), DELETE, "object.center_of_gravity",
     "object.center_of_gravity: is required"),
    (("object", "rotation_deg"), [1, 2, 3], "object.rotation_deg",
     "object.rotation_deg: must be an angle about z [deg], got [1, 2, 3]"),
    (("object", "density"), 1000, "object", "object: unknown key 'density' (known keys: mass, "
     "shape, size, radius, length, mesh, mesh_scale, inertia, center_of_gravity, rotation_deg, "
     "frame_origin)"),
    (("controller", "period"), 1e-5, "controller.period",
     "controller.period: must be a whole multiple of simulation.dt = 0.001, got 1e-05"),
    (("simulation", "frictional"), {"dt": -1.0}, "simulation.frictional.dt",
     "simulation.frictional.dt: must be a finite number in [1e-09, 1] [s], got -1.0"),
    (("controller", "K_P"), -1, "controller.K_P",
     "controller.K_P: must be a finite number >= 0, got -1"),
    (("controller", "K_P"), "big", "controller.K_P",
     "controller.K_P: must be a number, a vector (diagonal) or a square matrix, finite, with a "
     "non-negative diagonal, got 'big'"),
    (("controller", "lambda"), "x", "controller.lambda",
     "controller.lambda: must be one of 'ext', 'paper', got 'x'"),
    (("controller", "K_D"), 1, "controller", "controller: unknown key 'K_D'; did you mean 'K_V'? "
     "(known keys: K_P, K_V, K_I, period, lambda, posture_stiffness, posture_damping, "
     "least_norm)"),
    (("internal_forces", "safety"), 1.5, "internal_forces.safety",
     "internal_forces.safety: must be a finite number in (0, 1], got 1.5"),
    (("internal_forces", "criterion"), "cost", "internal_forces.criterion",
     "internal_forces.criterion: must be one of 'force', 'torque', 'margin', got 'cost'"),
    (("internal_forces", "external_wrench"), [1, 2], "internal_forces.external_wrench",
     "internal_forces.external_wrench: must be a finite D-vector [N, N m] (D = 3 or 6), "
     "got [1, 2]"),
    (("internal_forces", "mode"), "batch", "internal_forces.mode",
     "internal_forces.mode: must be one of 'online', 'offline', got 'batch'"),
    (("internal_forces", "facets"), 2, "internal_forces.facets",
     "internal_forces.facets: must be an integer in [3, 1024], got 2"),
    (("internal_forces", "facets"), 4.5, "internal_forces.facets",
     "internal_forces.facets: must be an integer in [3, 1024], got 4.5"),
    (("internal_forces", "max_normal_force"), 0.5, "internal_forces.max_normal_force",
     "internal_forces.max_normal_force: must be > min_normal_force = 0.5 [N], got 0.5"),
    (("internal_forces", "min_normal_force"), -1, "internal_forces.min_normal_force",
     "internal_forces.min_normal_force: must be a finite number >= 0 [N], got -1"),
    (("internal_forces", "colour"), 1, "internal_forces",
     "internal_forces: unknown key 'colour' (known keys: mode, criterion, safety, "
     "min_normal_force, max_normal_force, facets, cones, fallback, external_wrench)"),
    (("internal_forces", "fallback"), "yes", "internal_forces.fallback",
     "internal_forces.fallback: must be true or false, got 'yes'"),
    (("motion", "axis"), [1, 0, 0], "motion.axis",
     "motion.axis: must be [0, 0, 1] or [0, 0, -1] in planar mode, got [1.0, 0.0, 0.0]"),
    (("motion", "axis"), [0, 0, 0], "motion.axis",
     "motion.axis: must be a non-zero 3-vector, got [0.0, 0.0, 0.0]"),
    (("motion", "start"), 5, "motion.start", "motion.start: must be a table, got 5"),
    (("motion", "start", "angle"), 5, "motion.start",
     "motion.start: unknown key 'angle' (known keys: rotation_deg, translation)"),
    (("motion", "duration"), 0, "motion.duration",
     "motion.duration: must be a finite number in (0, 1e+06] [s], got 0"),
    (("simulation", "integrator"), "rk45", "simulation.integrator",
     "simulation.integrator: must be one of 'rk4', 'euler', got 'rk45'"),
    (("simulation", "gravity"), "yes", "simulation.gravity",
     "simulation.gravity: must be true or false, got 'yes'"),
    (("simulation", "dt"), -1, "simulation.dt",
     "simulation.dt: must be a finite number in [1e-09, 1] [s], got -1"),
    (("simulation", "steps"), 10, "simulation", "simulation: unknown key 'steps' (known keys: "
     "dt, duration, integrator, gravity, stop_on_slip, contacts, frictional)"),
    (("simulation", "contacts"), "soft", "simulation.contacts",
     "simulation.contacts: must be one of 'bilateral', 'frictional', 'mujoco', got 'soft'"),
    (("simulation", "frictional"), {"solver": "lcp"}, "simulation.frictional.solver",
     "simulation.frictional.solver: must be one of 'admm', 'pgs', got 'lcp'"),
    (("simulation", "frictional"), {"baumgarte": 2}, "simulation.frictional.baumgarte",
     "simulation.frictional.baumgarte: must be a finite number in [0, 1], got 2"),
    (("simulation", "frictional"), {"lost_slip": -1}, "simulation.frictional.lost_slip",
     "simulation.frictional.lost_slip: must be a finite number"),
    (("colour",), "red", "<top level>", "<top level>: unknown key 'colour' (known keys: name, "
     "description, hand, object, contacts, geometry, closing, controller, internal_forces, "
     "motion, simulation)"),
    (("name",), 3, "name", "name: must be a string, got 3"),
]


@pytest.mark.parametrize(("key", "value", "path", "message"), ERRORS,
                         ids=[".".join(map(str, e[0])) + f"={e[1]!r}"[:30] for e in ERRORS])
def test_invalid_scenario_names_the_key_path_and_value(key, value, path, message):
    data = mutate(paper_dict(), key, value)
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data)
    assert info.value.path == path
    assert str(info.value).startswith(message)
    assert isinstance(info.value, HybridGraspError)


def test_the_period_is_checked_against_the_steps_a_run_uses():
    """A frictional step the period is no multiple of is refused for a frictional run, and
    ignored by a bilateral one, which does not use it."""
    data = mutate(paper_dict(), ("simulation", "frictional", "dt"), 3e-4)
    assert parse_scenario(data).simulation.frictional.dt == 3e-4  # bilateral: not used
    data["simulation"]["contacts"] = "frictional"
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data)
    assert str(info.value) == ("controller.period: must be a whole multiple of "
                               "simulation.frictional.dt = 0.0003, got 0.001")


def test_zero_normal_message_names_the_value():
    """The documented form: ``contacts[2].normal: must be a non-zero 2-vector, got [0, 0]``."""
    data = mutate(paper_dict(), ("contacts", 2, "normal"), [0, 0])
    pattern = r"^contacts\[2\]\.normal: must be a non-zero 2"
    with pytest.raises(ScenarioError, match=pattern) as info:
        parse_scenario(data)
    assert str(info.value).endswith("-vector, got [0, 0]")


def test_spatial_zero_normal_message():
    data = {
        "hand": {"urdf": "allegro_right_hand", "q0": ALLEGRO_LINKS_Q0.tolist()},
        "object": {"mass": 0.1, "size": [0.05, 0.06, 0.07], "center_of_gravity": [0.05, 0.0, 0.08]},
        "contacts": [
            {"link": "link_3.0_tip", "point": [0.0, 0.0, 0.0], "normal": [0, 0, 1], "mu": 0.5},
            {"link": "link_7.0_tip", "point": [0.0, 0.0, 0.0], "normal": [0, 0], "mu": 0.5},
        ],
    }
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data)
    assert str(info.value) == ("contacts[1].normal: must be a finite 3-vector like the point, "
                               "got [0, 0]")


def test_unknown_scenario_lists_the_builtin_ones():
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper-sec9")
    assert info.value.path == ""
    assert str(info.value) == ("no scenario 'paper-sec9': not a file, and the built-in ones are "
                               + ", ".join(builtin_scenarios()) + " (did you mean paper-sec8?)")
    assert "paper-sec8" in str(info.value)


def test_invalid_toml(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[hand\nurdf = 'two_finger_planar'\n")
    with pytest.raises(ScenarioError, match="invalid TOML") as info:
        load_scenario(path)
    assert str(path) in str(info.value)


def test_missing_file(tmp_path):
    missing = tmp_path / "missing.toml"
    with pytest.raises(ScenarioError, match=r"^no scenario '.*missing\.toml': not a file"):
        load_scenario(missing)
    with pytest.raises(ScenarioError, match="not a file"):
        load_scenario(Path(tmp_path))  # a directory


# The gains' sizes depend on the grasp's a~ and b, known once the controller is reset on the grasp
# (ControllerSettings are validated without a grasp): errors of the controller, naming the gain.
@pytest.mark.parametrize(
    ("path", "value", "key", "message"),
    [
        (("controller", "K_P"), [[1e4, 0.0], [0.0, 1e4]], "K_P",
         "K_P must be a number, a 1-vector or a 1x1 matrix for this grasp"),
        (("controller", "K_I"), [100.0, 100.0], "K_I",
         "K_I must be a number, a 3-vector or a 3x3 matrix for this grasp"),
    ],
)
def test_gains_that_do_not_fit_the_grasp_are_controller_errors(path, value, key, message):
    data = tomllib.loads(builtin_scenarios()["paper-sec8"].read_text())
    target = data
    for part in path[:-1]:
        target = target[part]
    target[path[-1]] = value
    scenario = parse_scenario(data)
    controller = build_controller(scenario, scenario.grasp())
    with pytest.raises(ConfigurationError) as info:
        controller.reset()
    assert info.value.name == key
    assert str(info.value).startswith(message)


@pytest.mark.parametrize(
    ("path", "value", "key", "message"),
    [
        (("controller", "period"), 1.5e-4, "controller.period",
         "controller.period: must be a whole multiple of simulation.dt"),
        (("contacts", 1, "name"), "C11", "contacts[1].name",
         "contacts[1].name: must be unique, 'C11' is used twice"),
    ],
)
def test_settings_that_do_not_fit_the_grasp_are_load_errors(path, value, key, message):
    data = tomllib.loads(builtin_scenarios()["paper-sec8"].read_text())
    target = data
    for part in path[:-1]:
        target = target[part]
    target[path[-1]] = value
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data)
    assert info.value.path == key
    assert str(info.value).startswith(message)


def test_relative_urdf_path_is_read_next_to_the_scenario_file(tmp_path):
    folder = tmp_path / "my_hand"
    folder.mkdir()
    shutil.copy(project_urdf("two_finger_planar"), folder / "hand.urdf")
    text = builtin_scenarios()["paper-sec8"].read_text().replace(
        'urdf = "two_finger_planar"', 'urdf = "hand.urdf"')
    (folder / "scenario.toml").write_text(text)
    scenario = load_scenario(folder / "scenario.toml")
    assert scenario.hand.urdf_path == folder / "hand.urdf"


def test_hand_typed_normals_are_accepted_and_normalised():
    data = tomllib.loads(builtin_scenarios()["paper-sec8"].read_text())
    data["contacts"][0]["normal"] = [0.7071, 0.7071]  # norm 0.99999
    grasp = parse_scenario(data).grasp()
    assert np.linalg.norm(grasp.normals_local[0]) == pytest.approx(1.0, abs=1e-15)
