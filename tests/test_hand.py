"""Tests of hybrid_grasp.hand (HandModel, URDF validation) and hybrid_grasp.descriptions.

Physics validation is exercised with small URDFs written into tmp_path, one defect each. M_q and
h_q (eq. (12)) are checked against the closed-form dynamics of the paper's two-link fingers and,
for the Allegro hand, against RNEA and the gradient of the potential energy.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from hybrid_grasp import Grasp, HandModel, HybridGraspError
from hybrid_grasp.descriptions import (
    PROJECT_HANDS,
    available_hands,
    example_robot_data_root,
    example_robot_urdf,
    package_dirs_for,
    project_urdf,
    resolve_hand,
)
from hybrid_grasp.exceptions import (
    ConfigurationError,
    LinkNotFound,
    ModelError,
    RobotNotFound,
)
from hybrid_grasp.inertia import check_inertia
from hybrid_grasp.problems import random_configuration
from tests import reference_problems as rp

PAPER_LINKS = ["palm", "finger1_link1", "finger1_link2", "finger1_tip",
               "finger2_link1", "finger2_link2", "finger2_tip"]


def hand_dynamics(grasp: Grasp, q, v) -> tuple[np.ndarray, np.ndarray]:
    """M_q (M, M) and h_q (M,) of eq. (12) from the grasp's state at (q, v), the object at rest at
    its initial pose (the object's branch of the grasp's model does not couple with the hand's)."""
    state = grasp.state(q, grasp.object_pose0, v, np.zeros(grasp.D))
    return state.M_q, state.h_q


def one_joint_urdf(tmp_path: Path, *, mass="0.1", inertia=("1e-4", "1e-4", "1e-4"),
                   axis="0 0 1", joint_type="revolute", name="defect") -> Path:
    """A URDF with a fixed base ``base`` and one joint ``j1`` moving the link ``arm``."""
    ixx, iyy, izz = inertia
    text = f"""<?xml version="1.0"?>
<robot name="{name}">
  <link name="base"/>
  <link name="arm">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <mass value="{mass}"/>
      <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/>
    </inertial>
  </link>
  <joint name="j1" type="{joint_type}">
    <parent link="base"/><child link="arm"/>
    <origin xyz="0.01 0.02 0" rpy="0 0 0"/><axis xyz="{axis}"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
</robot>
"""
    path = tmp_path / f"{name}.urdf"
    path.write_text(text)
    return path


# ---------------------------------------------------------------------- loading
def test_project_hand_loads_in_planar_mode():
    hand = HandModel.from_urdf("two_finger_planar", "planar")
    assert (hand.mode, hand.D, hand.d, hand.nq, hand.nv) == ("planar", 3, 2, 4, 4)
    assert hand.joint_names == ["finger1_joint1", "finger1_joint2",
                                "finger2_joint1", "finger2_joint2"]
    assert hand.link_names == PAPER_LINKS
    assert hand.urdf_path == project_urdf("two_finger_planar")
    np.testing.assert_array_equal(hand.gravity, [0.0, -9.81, 0.0])
    np.testing.assert_array_equal(hand.model.gravity.linear, [0.0, -9.81, 0.0])
    np.testing.assert_array_equal(hand.neutral(), np.zeros(4))


@pytest.mark.parametrize(
    ("name", "nq", "some_links", "palm"),
    [
        ("finger_edu", 3, ["finger_upper_link", "finger_middle_link", "finger_lower_link",
                           "finger_tip_link"], "finger_base_link"),
        ("allegro_right_hand", 16, ["link_1.0", "link_2.0", "link_3.0", "link_3.0_tip",
                                    "link_15.0_tip"], "palm_link"),
    ],
)
def test_example_robot_data_hand_loads_by_name(name, nq, some_links, palm):
    hand = HandModel.from_urdf(name)
    assert (hand.mode, hand.D, hand.d, hand.nq, hand.nv) == ("spatial", 6, 3, nq, nq)
    assert set(some_links) <= set(hand.link_names)
    assert hand.urdf_path == example_robot_urdf(name)
    assert hand.urdf_path.is_file() and hand.urdf_path.name == f"{name}.urdf"
    assert hand.is_base_link(palm)
    assert not hand.is_base_link(some_links[-1])
    np.testing.assert_array_equal(hand.gravity, [0.0, 0.0, -9.81])
    np.testing.assert_array_equal(hand.model.gravity.linear, [0.0, 0.0, -9.81])


@pytest.mark.parametrize(
    ("name", "link", "defect"),
    [
        ("allegro_right_hand", "link_3.0", "triangle"),  # its moments violate I3 <= I1 + I2
        ("finger_edu", "finger_lower_link", "singular"),  # Izz = 0
    ],
)
def test_links_merged_by_fixed_joints_are_checked_as_one_body(name, link, defect):
    """A URDF link alone may be unphysical while the body Pinocchio builds from it and the links
    fixed to it (the fingertip) is physical; HandModel checks that body and accepts the hand."""
    robot = yourdfpy.URDF.load(str(example_robot_urdf(name)), build_scene_graph=False,
                               load_meshes=False, build_collision_scene_graph=False)
    inertia = next(item.inertial.inertia for item in robot.robot.links if item.name == link)
    moments = np.linalg.eigvalsh(inertia)
    if defect == "triangle":
        assert moments[2] > 1.1 * (moments[0] + moments[1])
    else:
        assert moments[0] == 0.0
    hand = HandModel.from_urdf(name)
    joint = hand.model.frames[hand.link_frame_id(link)].parentJoint
    merged = np.linalg.eigvalsh(hand.model.inertias[joint].inertia)
    assert merged[0] > 0.0 and merged[2] <= merged[0] + merged[1]


def test_load_from_a_path(tmp_path):
    path = one_joint_urdf(tmp_path, name="good")
    for source in (path, str(path)):
        hand = HandModel.from_urdf(source, "planar")
        assert hand.urdf_path == Path(source)
        assert hand.link_names == ["base", "arm"]
        assert hand.joint_names == ["j1"]


def test_a_misspelled_hand_name_gets_the_closest_names():
    with pytest.raises(RobotNotFound) as info:
        HandModel.from_urdf("allegro_rigth_hand")
    error = info.value
    assert error.name == "allegro_rigth_hand"
    assert error.suggestions[0] == "allegro_right_hand"
    assert len(error.suggestions) <= 3
    assert str(error).startswith("no hand 'allegro_rigth_hand': not a URDF file, a project "
                                 "hand or an example-robot-data robot; did you mean "
                                 "'allegro_right_hand'")
    assert isinstance(error, HybridGraspError)
    with pytest.raises(RobotNotFound) as info:
        HandModel.from_urdf("zzzz")
    assert info.value.suggestions == []
    assert "did you mean" not in str(info.value)
    assert {"two_finger_planar", "allegro_right_hand", "finger_edu"} <= set(available_hands())


def test_missing_urdf_file_is_named(tmp_path):
    missing = tmp_path / "missing.urdf"
    with pytest.raises(ModelError) as info:
        HandModel.from_urdf(missing)
    assert str(info.value) == f"no URDF file {missing} (looked for {missing.resolve()})"
    with pytest.raises(ModelError, match="no URDF file hands/mine"):
        HandModel.from_urdf("hands/mine")


# ---------------------------------------------------------------------- descriptions
def test_example_robot_data_root_holds_the_models():
    root = example_robot_data_root()
    assert root.is_dir() and root.name == "robots"
    assert (root / "allegro_hand_description" / "urdf" / "allegro_right_hand.urdf").is_file()
    assert (root / "finger_edu_description" / "robots" / "finger_edu.urdf").is_file()
    assert str(root) in package_dirs_for(example_robot_urdf("finger_edu"))


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("two_finger_planar", ("two_finger_planar.urdf", "urdf")),
        ("allegro_right_hand", ("allegro_right_hand.urdf", "urdf")),
        ("finger_edu", ("finger_edu.urdf", "robots")),
    ],
)
def test_resolve_hand_by_name(source, expected):
    path = resolve_hand(source)
    assert path.is_file()
    assert (path.name, path.parent.name) == expected


def test_unknown_project_and_example_names():
    assert PROJECT_HANDS == ("two_finger_planar", "three_link_planar")
    with pytest.raises(RobotNotFound) as info:
        project_urdf("three_lnk_planar")
    assert info.value.suggestions[0] == "three_link_planar"
    with pytest.raises(RobotNotFound) as info:
        example_robot_urdf("allegro_hand")
    assert "allegro_right_hand" in info.value.suggestions
    assert "two_finger_planar" not in info.value.suggestions  # not an example-robot-data name


# ---------------------------------------------------------------------- physics validation of URDFs
@pytest.mark.parametrize(
    ("defect", "fragment", "element"),
    [
        (dict(mass="-0.1"), "link 'arm': mass must be > 0 kg, got -0.1", "arm"),
        (dict(mass="0"), "link 'arm': mass must be > 0 kg, got 0.0", "arm"),
        (dict(mass="0", inertia=("0", "0", "0")), "mass must be > 0 kg, got 0.0",
         "arm (body of joint j1)"),
        (dict(mass="nan"), "link 'arm': <mass value=\"nan\"> must be 1 finite number", "arm"),
        (dict(inertia=("-1e-4", "1e-4", "1e-4")), "inertia is not positive definite",
         "arm (body of joint j1)"),
        (dict(inertia=("1e-4", "1e-4", "0")), "inertia is not positive definite",
         "arm (body of joint j1)"),
        (dict(inertia=("1e-4", "1e-4", "3e-4")), "violate the triangle inequality (I3 <= I1 + I2)",
         "arm (body of joint j1)"),
        (dict(axis="0 0 0"), "joint 'j1': axis must be a unit vector, got [0.0, 0.0, 0.0] (norm 0)",
         "j1"),
        (dict(axis="0 0 2"), "joint 'j1': axis must be a unit vector, got [0.0, 0.0, 2.0] (norm 2)",
         "j1"),
        (dict(axis="0 0 1.00001"), "joint 'j1': axis must be a unit vector", "j1"),
        (dict(axis="1 1 0", joint_type="prismatic"),
         "axis must be a unit vector, got [1.0, 1.0, 0.0]", "j1"),
        (dict(axis="0 0 0", joint_type="continuous"), "axis must be a unit vector", "j1"),
    ],
)
def test_physically_invalid_urdf_raises_model_error(tmp_path, defect, fragment, element):
    path = one_joint_urdf(tmp_path, **defect)
    with pytest.raises(ModelError) as info:
        HandModel.from_urdf(path)
    assert fragment in str(info.value)
    assert info.value.element == element


@pytest.mark.parametrize(
    "inertia",
    [
        ("1e-4", "2e-4", "3e-4"),  # a flat plate: I3 = I1 + I2 exactly
        ("1e-4", "1e-4", "1e-4"),
        ("3.125e-07", "2.0833333333333336e-05", "2.0833333333333336e-05"),  # the paper's rods
    ],
)
def test_physical_inertias_are_accepted(tmp_path, inertia):
    hand = HandModel.from_urdf(one_joint_urdf(tmp_path, inertia=inertia))
    assert hand.nv == 1


def test_unreadable_urdf_raises_model_error(tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text("<robot name='broken'><link name='a'>")
    with pytest.raises(ModelError) as info:
        HandModel.from_urdf(path)
    assert str(info.value).startswith(f"{path}: not well-formed XML (no element found: line 1")


@pytest.mark.parametrize(
    ("mass", "inertia", "fragment"),
    [
        (math.inf, np.eye(3), "mass or inertia is not finite"),
        (1.0, np.diag([1.0, 1.0, math.nan]), "mass or inertia is not finite"),
        (-1.0, np.eye(3), "mass must be > 0 kg, got -1.0"),
        (0.0, np.eye(3), "mass must be > 0 kg, got 0.0"),
        (0.0, np.zeros((3, 3)), "mass must be > 0 kg, got 0.0"),  # massless only when allowed
        (1.0, np.array([[1.0, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), "not symmetric"),
        (1.0, np.diag([1.0, 1.0, -1.0]), "inertia is not positive definite"),
        (1.0, np.diag([1.0, 1.0, 0.0]), "inertia is not positive definite"),
        (1.0, np.diag([1.0, 1.0, 2.1]), "violate the triangle inequality"),
    ],
)
def test_check_inertia_rejects(mass, inertia, fragment):
    with pytest.raises(ModelError, match="^link 'body': ") as info:
        check_inertia("body", mass, inertia)
    assert fragment in str(info.value)
    assert info.value.element == "body"


def test_check_inertia_accepts():
    check_inertia("plate", 1.0, np.diag([1.0, 2.0, 3.0]))  # triangle inequality at equality
    check_inertia("tip", 0.0, np.zeros((3, 3)), allow_massless=True)
    rotation = pin.rpy.rpyToMatrix(0.3, -0.5, 1.2)
    check_inertia("rotated", 2.0, rotation @ np.diag([1.0, 1.5, 2.0]) @ rotation.T)


# ---------------------------------------------------------------------- planar mode
@pytest.mark.parametrize(
    ("axis", "joint_type"),
    [("0 1 0", "revolute"), ("1 0 0", "revolute"), ("0 0.6 0.8", "revolute"),
     ("0 0 1", "prismatic"), ("0.6 0 0.8", "prismatic"), ("0 1 0", "continuous")],
)
def test_planar_mode_rejects_out_of_plane_joints(tmp_path, axis, joint_type):
    path = one_joint_urdf(tmp_path, axis=axis, joint_type=joint_type)
    HandModel.from_urdf(path, "spatial")  # a valid spatial hand
    with pytest.raises(ModelError, match="joint 'j1' moves out of the x-y plane") as info:
        HandModel.from_urdf(path, "planar")
    assert info.value.element == "j1"


@pytest.mark.parametrize(
    ("axis", "joint_type"),
    [("0 0 1", "revolute"), ("0 0 -1", "revolute"), ("0 0 1", "continuous"),
     ("1 0 0", "prismatic"), ("0.6 0.8 0", "prismatic")],
)
def test_planar_mode_accepts_in_plane_joints(tmp_path, axis, joint_type):
    hand = HandModel.from_urdf(one_joint_urdf(tmp_path, axis=axis, joint_type=joint_type), "planar")
    assert (hand.D, hand.d, hand.nv) == (3, 2, 1)


def test_planar_mode_rejects_the_allegro_hand():
    with pytest.raises(ModelError, match="moves out of the x-y plane"):
        HandModel.from_urdf("allegro_right_hand", "planar")


# ---------------------------------------------------------------------- constructor arguments
def test_invalid_mode():
    with pytest.raises(ModelError, match="mode must be 'planar' or 'spatial', got '3d'"):
        HandModel.from_urdf("two_finger_planar", "3d")


@pytest.mark.parametrize(
    ("mode", "gravity", "error", "fragment"),
    [
        ("spatial", [0.0, -9.81], ConfigurationError, "gravity must be a finite 3-vector"),
        ("spatial", [0.0, math.nan, 0.0], ConfigurationError, "gravity must be a finite 3-vector"),
        ("planar", [0.0, -9.81, -1.0], ModelError,
         "planar hands need gravity in the x-y plane, got [0.0, -9.81, -1.0]"),
    ],
)
def test_invalid_gravity(mode, gravity, error, fragment):
    with pytest.raises(error) as info:
        HandModel.from_urdf("two_finger_planar", mode, gravity=gravity)
    assert fragment in str(info.value)


def test_custom_gravity_and_model_copy():
    source = pin.buildModelFromUrdf(str(project_urdf("two_finger_planar")))
    hand = HandModel(source, "planar", gravity=np.array([1.0, -2.0, 0.0]))
    np.testing.assert_array_equal(hand.model.gravity.linear, [1.0, -2.0, 0.0])
    np.testing.assert_array_equal(source.gravity.linear, [0.0, 0.0, -9.81])  # input untouched
    assert hand.model is not source


def test_unknown_link_lists_the_links():
    hand = HandModel.from_urdf("two_finger_planar", "planar")
    with pytest.raises(LinkNotFound) as info:
        hand.link_frame_id("finger3_link1")
    assert info.value.name == "finger3_link1"
    assert info.value.links == PAPER_LINKS
    assert str(info.value) == ("link 'finger3_link1' is not in the hand; its links are: "
                               + ", ".join(PAPER_LINKS))
    with pytest.raises(LinkNotFound):
        hand.link_pose(np.zeros(4), "thumb")
    with pytest.raises(LinkNotFound):
        hand.is_base_link("thumb")


@pytest.mark.parametrize(
    ("link", "is_base"),
    [("palm", True), ("finger1_link1", False), ("finger1_tip", False), ("finger2_tip", False)],
)
def test_is_base_link(link, is_base):
    assert HandModel.from_urdf("two_finger_planar", "planar").is_base_link(link) is is_base


@pytest.mark.parametrize("q", [[0.0, 0.0, 0.0], [0.0] * 5, [0.0, math.nan, 0.0, 0.0],
                               [[0.0, 0.0], [0.0, math.inf]]])
def test_invalid_configuration(q):
    hand = HandModel.from_urdf("two_finger_planar", "planar")
    with pytest.raises(ConfigurationError, match="q must be a finite vector of 4 joint values"):
        hand.configuration(q)


def test_configuration_returns_a_float_copy():
    hand = HandModel.from_urdf("two_finger_planar", "planar")
    joints = [1, 2, 3, 4]
    q = hand.configuration(joints)
    assert q.dtype == float
    q[0] = 10.0
    assert joints[0] == 1


# ---------------------------------------------------------------------- kinematics and dynamics
def test_paper_link_poses_by_hand():
    hand = HandModel.from_urdf("two_finger_planar", "planar")
    answers = rp.paper_known_answers()
    q0 = answers.q0
    l = rp.PAPER_LINK
    expected = {
        "finger1_link1": (answers.joints[0], q0[0]),
        "finger1_link2": (answers.joints[1], q0[0] + q0[1]),
        "finger1_tip": (answers.joints[1] + l * np.array([math.cos(q0[0] + q0[1]),
                                                          math.sin(q0[0] + q0[1])]), q0[0] + q0[1]),
        "finger2_link2": (answers.joints[3], q0[2] + q0[3]),
        "finger2_tip": (answers.points[2], q0[2] + q0[3]),
    }
    for link, (position, angle) in expected.items():
        pose = hand.link_pose(q0, link)
        np.testing.assert_allclose(pose.translation, [*position, 0.0], rtol=0.0, atol=1e-15)
        np.testing.assert_allclose(pose.rotation, pin.utils.rotate("z", angle), rtol=0, atol=1e-15)


def _two_link_dynamics(q1, q2, v1, v2, gravity=9.81):
    """Closed-form M (2, 2) and h (2,) of one paper finger: rods of m = 0.025 kg, l = 0.1 m, COM at
    l/2, I = m l^2 / 12 about the COM, gravity -y."""
    m, l = 0.025, 0.1
    c = l / 2
    inertia = m * l * l / 12
    M11 = 2 * inertia + m * c * c + m * (l * l + c * c + 2 * l * c * math.cos(q2))
    M12 = inertia + m * (c * c + l * c * math.cos(q2))
    M22 = inertia + m * c * c
    coriolis = m * l * c * math.sin(q2) * np.array([-(2 * v1 * v2 + v2 * v2), v1 * v1])
    potential_gradient = gravity * np.array([
        m * c * math.cos(q1) + m * (l * math.cos(q1) + c * math.cos(q1 + q2)),
        m * c * math.cos(q1 + q2),
    ])
    return np.array([[M11, M12], [M12, M22]]), coriolis + potential_gradient


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_paper_hand_dynamics_closed_form(seed, paper_grasp):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-math.pi, math.pi, size=4)
    v = rng.normal(size=4)
    M, h = hand_dynamics(paper_grasp, q, v)
    expected_M = np.zeros((4, 4))
    expected_h = np.zeros(4)
    for finger in (slice(0, 2), slice(2, 4)):
        M_f, h_f = _two_link_dynamics(*q[finger], *v[finger])
        expected_M[finger, finger] = M_f
        expected_h[finger] = h_f
    np.testing.assert_allclose(M, expected_M, rtol=0.0, atol=1e-15)
    np.testing.assert_allclose(h, expected_h, rtol=0.0, atol=1e-13)


@pytest.mark.parametrize("seed", [0, 1])
def test_allegro_mass_matrix_and_nonlinear_effects_against_rnea(seed, allegro_links):
    hand = allegro_links.hand
    q = random_configuration(hand, seed)
    v = np.random.default_rng(seed).normal(size=hand.nv)
    model, data = hand.model, hand.model.createData()
    M, h = hand_dynamics(allegro_links, q, v)
    assert np.array_equal(M, M.T)
    assert np.linalg.eigvalsh(M)[0] > 0.0
    bias = pin.rnea(model, data, q, np.zeros(hand.nv), np.zeros(hand.nv)).copy()
    columns = [pin.rnea(model, data, q, np.zeros(hand.nv), e) - bias for e in np.eye(hand.nv)]
    np.testing.assert_allclose(M, np.column_stack(columns), rtol=0.0, atol=1e-12 * np.abs(M).max())
    expected = pin.rnea(model, data, q, v, np.zeros(hand.nv))
    np.testing.assert_allclose(h, expected, rtol=0.0, atol=1e-12 * np.abs(expected).max())


def test_allegro_gravity_torques_are_the_potential_energy_gradient(allegro_links):
    """h_q(q, 0) = dV/dq with V = -sum_b m_b g . c_b(q), centres of mass from body placements."""
    hand = allegro_links.hand
    model, data = hand.model, hand.model.createData()

    def potential(q):
        pin.forwardKinematics(model, data, q)
        return -sum(model.inertias[j].mass * hand.gravity @ data.oMi[j].act(model.inertias[j].lever)
                    for j in range(1, model.njoints))

    q = random_configuration(hand, 3)
    h = 1e-6
    gradient = np.array([(potential(q + h * e) - potential(q - h * e)) / (2 * h)
                         for e in np.eye(hand.nv)])
    tau = hand_dynamics(allegro_links, q, np.zeros(hand.nv))[1]
    assert np.abs(tau).max() > 1e-3
    np.testing.assert_allclose(tau, gradient, rtol=0.0, atol=1e-8 * np.abs(tau).max())


def test_nonlinear_effects_rejects_wrong_velocity(paper_grasp):
    with pytest.raises(ConfigurationError, match=r"v must be a 4-vector of numbers, got "):
        hand_dynamics(paper_grasp, np.zeros(4), np.zeros(3))
