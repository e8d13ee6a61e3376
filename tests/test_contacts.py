"""Tests of hybrid_grasp.contacts and of the grasp's kinematic state (hybrid_grasp.grasp): J,
J' q', G_O, contact frames and contact validation.

J and J' q' are checked against central finite differences of the contact points' world positions
computed independently (link placement from HandModel.link_pose times the point in the link frame),
with q advanced on the configuration manifold by ``pin.integrate``. G_O is checked against the
principle of virtual work and against blocks computed by hand.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybrid_grasp import Contact, Grasp, HybridGraspError, RigidObject, load_scenario
from hybrid_grasp.contacts import grasp_matrix_block, tangent_basis
from hybrid_grasp.exceptions import (
    ConfigurationError,
    ContactError,
    ContactGeometryWarning,
    LinkNotFound,
)
from hybrid_grasp.friction import friction_margins
from hybrid_grasp.problems import load_problem, random_configuration
from hybrid_grasp.simulation import Simulator
from hybrid_grasp.spatial import planar_angle
from tests import reference_problems as rp

FD_STEP = 1e-5  # [rad or m] central-difference step along the manifold
J_RTOL = 1e-9  # FD error allowed, relative to max |J|
JDOT_RTOL = 1e-8  # FD error allowed, relative to max |J| |v|^2
EXACT = 1e-12  # hand-derived values (closed form, double precision)

#: name -> (registry key, options) of :func:`hybrid_grasp.problems.load_problem`.
PROBLEMS = {
    "paper": ("paper", {}),
    "allegro-5": ("allegro-links", {"contacts": 5}),
    "allegro-13": ("allegro-links", {"contacts": 13}),
    "mixed-joints": ("mixed-joint", {}),
    "continuous-planar": ("continuous-planar", {}),
    "single-joint-planar": ("single-joint", {"mode": "planar"}),
    "single-joint-spatial": ("single-joint", {"mode": "spatial"}),
}


def problem_grasp(name: str) -> tuple[Grasp, np.ndarray]:
    """A new grasp of one of :data:`PROBLEMS` from the registry, and its q0."""
    key, options = PROBLEMS[name]
    grasp = load_problem(key, **options)
    return grasp, grasp.q0.copy()


def kinematics(grasp: Grasp, q, pose: pin.SE3 | None = None):
    """The grasp's kinematic state at q and an object pose (default: the initial pose)."""
    return grasp.state(q, grasp.object_pose0 if pose is None else pose)


def state_Jdot_qdot(grasp: Grasp, q, v) -> np.ndarray:
    """J' q' (Ld,) from the grasp's state at (q, v) (the object at its initial pose, at rest)."""
    return grasp.state(q, grasp.object_pose0, v, np.zeros(grasp.D)).Jdot_qdot


# ---------------------------------------------------------------------- independent references
def contact_positions(grasp: Grasp, q: np.ndarray) -> np.ndarray:
    """(L * d,) world positions of the points fixed to the links, from link placements only."""
    d = grasp.d
    return np.concatenate([
        grasp.hand.link_pose(q, link).act(point)[:d]
        for link, point in zip(grasp.links, grasp.points_in_link, strict=True)
    ])


def finite_difference_J(grasp: Grasp, q: np.ndarray, h: float = FD_STEP) -> np.ndarray:
    """(Ld, M): column k = (p(q (+) h e_k) - p(q (-) h e_k)) / 2h, q advanced by pin.integrate."""
    model = grasp.hand.model
    columns = []
    for k in range(grasp.M):
        step = np.zeros(grasp.M)
        step[k] = h
        plus = contact_positions(grasp, pin.integrate(model, q, step))
        minus = contact_positions(grasp, pin.integrate(model, q, -step))
        columns.append((plus - minus) / (2.0 * h))
    return np.column_stack(columns)


def finite_difference_Jdot_qdot(grasp: Grasp, q: np.ndarray, v: np.ndarray,
                                h: float = FD_STEP) -> np.ndarray:
    """(Ld,): d/dt [J(q(t)) v] at t = 0 along q(t) = integrate(q, t v), by central differences."""
    model = grasp.hand.model
    plus = kinematics(grasp, pin.integrate(model, q, h * v)).J @ v
    minus = kinematics(grasp, pin.integrate(model, q, -h * v)).J @ v
    return (plus - minus) / (2.0 * h)


def material_point_velocities(points: np.ndarray, p_O: np.ndarray, v_O: np.ndarray,
                              D: int) -> list[np.ndarray]:
    """v + omega x (p_i - p_O) (3,) for each point: the rigid-body velocity field, in 3-D."""
    if D == 3:
        v, omega = np.array([v_O[0], v_O[1], 0.0]), np.array([0.0, 0.0, v_O[2]])
    else:
        v, omega = v_O[:3], v_O[3:]
    return [v + np.cross(omega, p - p_O) for p in points]


def configuration(grasp: Grasp, q0: np.ndarray, seed: int | None) -> np.ndarray:
    return q0 if seed is None else random_configuration(grasp.hand, seed)


# ---------------------------------------------------------------------- the paper's grasp (VIII)
@pytest.mark.parametrize(("name", "shape"), [("J", (6, 4)), ("G_O", (3, 6))])
def test_paper_matrices_match_the_hand_derivation(paper_grasp, name, shape):
    matrix = getattr(kinematics(paper_grasp, paper_grasp.q0.copy()), name)
    assert matrix.shape == shape
    np.testing.assert_allclose(matrix, getattr(rp.paper_known_answers(), name), rtol=0.0,
                               atol=EXACT)


def test_paper_ranks(paper_grasp):
    grasp, q0 = paper_grasp, paper_grasp.q0.copy()
    kin = kinematics(grasp, q0)
    s_J = np.linalg.svd(kin.J, compute_uv=False)
    s_G = np.linalg.svd(kin.G_O, compute_uv=False)
    # rank J = 4 (= M), rank G_O = 3 (= D): every singular value is far from zero.
    assert s_J.size == 4 and s_J[-1] > 1e-3 * s_J[0]
    assert s_G.size == 3 and s_G[-1] > 1e-3 * s_G[0]
    assert np.linalg.matrix_rank(kin.J, tol=1e-9) == 4
    assert np.linalg.matrix_rank(kin.G_O, tol=1e-9) == 3


def test_paper_contact_geometry_at_q0(paper_grasp):
    grasp, q0 = paper_grasp, paper_grasp.q0.copy()
    answers = rp.paper_known_answers()
    kin = kinematics(grasp, q0)
    np.testing.assert_allclose(kin.points[:, :2], answers.points, rtol=0.0, atol=EXACT)
    np.testing.assert_allclose(kin.object_points[:, :2], answers.points, rtol=0.0, atol=EXACT)
    np.testing.assert_allclose(kin.normals[:, :2], answers.normals, rtol=0.0, atol=EXACT)
    assert np.all(kin.points[:, 2] == 0.0) and np.all(kin.normals[:, 2] == 0.0)
    assert np.all(kin.separation() < EXACT)


def test_paper_finger2_tip_on_C21_and_q0_is_elbow_out_ik(paper_grasp):
    grasp, q0 = paper_grasp, paper_grasp.q0.copy()
    c21 = rp.paper_known_answers().points[2]
    tip = grasp.hand.link_pose(q0, "finger2_tip").translation
    np.testing.assert_allclose(tip[:2], c21, rtol=0.0, atol=EXACT)
    assert tip[2] == 0.0
    q3, q4 = rp.paper_finger2_ik(c21)
    np.testing.assert_allclose(q0[2:], [q3, q4], rtol=0.0, atol=EXACT)
    assert q4 > 0.0  # elbow out
    np.testing.assert_allclose(q0[:2], np.radians([135.0, -90.0]), rtol=0.0, atol=EXACT)


def test_paper_contacts_declared_in_link_frames_give_the_same_grasp(paper_grasp):
    """C11 is 0.025 m and C12 0.075 m along their links' x axes, C21 at finger 2's tip frame; every
    normal is -y of its link, except C21's, at 180 deg - (q3 + q4) in the tip frame."""
    grasp, q0 = paper_grasp, paper_grasp.q0.copy()
    tip_angle = math.pi - (q0[2] + q0[3])
    contacts = [
        Contact("finger1_link1", [0.025, 0.0], [0.0, -1.0], 0.3, frame="link"),
        Contact("finger1_link2", [0.075, 0.0], [0.0, -1.0], 0.3, frame="link"),
        Contact("finger2_tip", [0.0, 0.0], [math.cos(tip_angle), math.sin(tip_angle)], 0.3,
                frame="link", normal_on="object"),  # declared in the link, fixed to the face
    ]
    in_links = Grasp(grasp.hand, grasp.object, contacts, q0)
    np.testing.assert_allclose(in_links.points_in_link, grasp.points_in_link, rtol=0.0, atol=EXACT)
    np.testing.assert_allclose(in_links.normals_local, grasp.normals_local, rtol=0.0,
                               atol=EXACT)
    for seed in (None, 3):
        q = configuration(grasp, q0, seed)
        a, b = kinematics(in_links, q), kinematics(grasp, q)
        np.testing.assert_allclose(a.J, b.J, rtol=0.0, atol=EXACT)
        np.testing.assert_allclose(a.G_O, b.G_O, rtol=0.0, atol=EXACT)


def test_paper_contact_table(paper_grasp):
    grasp = paper_grasp
    answers = rp.paper_known_answers()
    table = grasp.contact_table()
    assert [row["name"] for row in table] == ["C11", "C12", "C21"]
    assert [row["link"] for row in table] == ["finger1_link1", "finger1_link2", "finger2_tip"]
    assert [row["mu"] for row in table] == [0.3, 0.3, 0.3]
    np.testing.assert_allclose([row["point"] for row in table], answers.points, atol=EXACT, rtol=0)
    np.testing.assert_allclose([row["normal"] for row in table], answers.normals, atol=EXACT,
                               rtol=0)


# ----------------------------------------------------------------- J, J' q' by finite differences
FD_CASES = [
    # (problem, seed of a random configuration; None = the problem's q0)
    ("paper", None),
    ("paper", 0),
    ("paper", 1),
    ("paper", 2),
    ("allegro-5", None),
    ("allegro-13", None),
    ("allegro-13", 0),
    ("allegro-13", 1),
    ("allegro-13", 2),
    ("mixed-joints", None),
    ("mixed-joints", 7),
    ("continuous-planar", None),
    ("continuous-planar", 8),
    ("single-joint-planar", None),
    ("single-joint-spatial", None),
]


@pytest.mark.parametrize(("problem", "seed"), FD_CASES)
def test_J_matches_finite_differences(problem, seed):
    grasp, q0 = problem_grasp(problem)
    q = configuration(grasp, q0, seed)
    J = kinematics(grasp, q).J
    assert J.shape == (grasp.Ld, grasp.M)
    scale = np.abs(J).max()
    assert scale > 1e-3  # the test would be vacuous with J = 0
    np.testing.assert_allclose(J, finite_difference_J(grasp, q), rtol=0.0, atol=J_RTOL * scale)


@pytest.mark.parametrize(("problem", "seed"), FD_CASES)
def test_Jdot_qdot_matches_finite_differences(problem, seed):
    grasp, q0 = problem_grasp(problem)
    q = configuration(grasp, q0, seed)
    v = np.random.default_rng(1000 if seed is None else seed).normal(size=grasp.M)
    Jdot_qdot = state_Jdot_qdot(grasp, q, v)
    assert Jdot_qdot.shape == (grasp.Ld,)
    scale = np.abs(kinematics(grasp, q).J).max() * np.abs(v).max() ** 2
    fd = finite_difference_Jdot_qdot(grasp, q, v)
    assert np.abs(fd).max() > 1e-2 * scale  # a non-trivial acceleration
    np.testing.assert_allclose(Jdot_qdot, fd, rtol=0.0, atol=JDOT_RTOL * scale)


def test_Jdot_qdot_is_zero_at_rest_and_quadratic_in_v():
    grasp, q0 = problem_grasp("allegro-13")
    v = np.random.default_rng(5).normal(size=grasp.M)
    assert np.all(state_Jdot_qdot(grasp, q0, np.zeros(grasp.M)) == 0.0)
    np.testing.assert_allclose(state_Jdot_qdot(grasp, q0, -2.0 * v),
                               4.0 * state_Jdot_qdot(grasp, q0, v), rtol=1e-12, atol=1e-15)


# ---------------------------------------------------------------------- structure of J
@pytest.mark.parametrize("seed", [None, 0, 1])
def test_allegro_palm_rows_are_exactly_zero(seed):
    grasp, q0 = problem_grasp("allegro-13")
    q = configuration(grasp, q0, seed)
    J = kinematics(grasp, q).J
    v = np.random.default_rng(2).normal(size=grasp.M)
    Jdot_qdot = state_Jdot_qdot(grasp, q, v)
    palm = [i for i, link in enumerate(grasp.links) if link == rp.ALLEGRO_PALM]
    assert palm == [3, 11]
    assert grasp.hand.is_base_link(rp.ALLEGRO_PALM)
    for i in range(grasp.L):
        rows = slice(3 * i, 3 * i + 3)
        if i in palm:
            assert np.all(J[rows] == 0.0) and np.all(Jdot_qdot[rows] == 0.0)
        else:
            assert not grasp.hand.is_base_link(grasp.links[i])
            assert np.abs(J[rows]).max() > 1e-3


def _supporting_velocity_indices(model: pin.Model, joint: int) -> set[int]:
    """Velocity indices of the joint and its ancestors: the only columns a contact can move."""
    columns: set[int] = set()
    while joint > 0:
        columns.update(range(model.idx_vs[joint], model.idx_vs[joint] + model.nvs[joint]))
        joint = model.parents[joint]
    return columns


def test_allegro_contacts_move_only_with_their_finger_joints():
    """J is block structured (eq. (2)): a contact's rows vanish in the columns of other chains."""
    grasp, q0 = problem_grasp("allegro-13")
    model = grasp.hand.model
    J = kinematics(grasp, random_configuration(grasp.hand, 4)).J
    for i, link in enumerate(grasp.links):
        joint = model.frames[grasp.hand.link_frame_id(link)].parentJoint
        others = sorted(set(range(grasp.M)) - _supporting_velocity_indices(model, joint))
        assert np.all(J[3 * i : 3 * i + 3, others] == 0.0)
    # the index distal phalanx is moved by the four joints of the index finger
    distal = _supporting_velocity_indices(model, model.getJointId("joint_3.0"))
    assert len(distal) == 4


# ---------------------------------------------------------------------- G_O
GO_CASES = [
    # (problem, seed of the configuration, seed of the object pose; None = the grasp's own)
    ("paper", None, None),
    ("paper", 1, 11),
    ("allegro-13", None, None),
    ("allegro-13", 2, 12),
    ("mixed-joints", None, 13),
    ("continuous-planar", 3, 14),
]


def _random_pose(mode: str, seed: int | None) -> pin.SE3 | None:
    if seed is None:
        return None
    rng = np.random.default_rng(seed)
    if mode == "planar":
        return pin.SE3(pin.utils.rotate("z", rng.uniform(-3, 3)), np.append(rng.normal(size=2), 0))
    return pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))


def _grasp_at(problem: str, seed: int | None, pose_seed: int | None):
    """A registry grasp, its kinematic state at a random configuration and object pose, and
    p_O (3,) [m]."""
    grasp, q0 = problem_grasp(problem)
    pose = _random_pose(grasp.mode, pose_seed)
    kin = kinematics(grasp, configuration(grasp, q0, seed), pose)
    return grasp, kin, (grasp.object.pose if pose is None else pose).translation


@pytest.mark.parametrize(("problem", "seed", "pose_seed"), GO_CASES)
def test_G_O_satisfies_virtual_work(problem, seed, pose_seed):
    """f^T G_O^T v_O = sum_i f_i . (v + omega x (p_i - p_O)) for random forces and twists."""
    grasp, kin, p_O = _grasp_at(problem, seed, pose_seed)
    rng = np.random.default_rng(99)
    d, D = grasp.d, grasp.D
    for _ in range(5):
        f = rng.normal(size=grasp.Ld)
        v_O = rng.normal(size=D)
        velocities = material_point_velocities(kin.points, p_O, v_O, D)
        power = sum(f[d * i : d * i + d] @ velocities[i][:d] for i in range(grasp.L))
        assert f @ kin.G_O.T @ v_O == pytest.approx(power, rel=1e-12, abs=1e-14)


@pytest.mark.parametrize(("problem", "seed", "pose_seed"), GO_CASES)
def test_G_O_f_is_the_resultant_wrench_about_O(problem, seed, pose_seed):
    grasp, kin, p_O = _grasp_at(problem, seed, pose_seed)
    d = grasp.d
    f = np.random.default_rng(98).normal(size=grasp.Ld)
    forces = [np.append(f[d * i : d * i + d], [0.0] * (3 - d)) for i in range(grasp.L)]
    force = sum(forces)
    moment = sum(np.cross(p - p_O, fi) for p, fi in zip(kin.points, forces, strict=True))
    expected = np.array([force[0], force[1], moment[2]]) if d == 2 else np.r_[force, moment]
    np.testing.assert_allclose(kin.G_O @ f, expected, rtol=0.0, atol=1e-12)


@pytest.mark.parametrize(
    ("r", "d", "block"),
    [
        ([0.3, -0.2, 0.0], 2, [[1, 0], [0, 1], [0.2, 0.3]]),
        ([-0.0177, 0.1237, 0.0], 2, [[1, 0], [0, 1], [-0.1237, -0.0177]]),
        ([1.0, 2.0, 3.0], 3, [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, -3, 2], [3, 0, -1], [-2, 1, 0]]),
        ([0.0, 0.0, 0.5], 3,
         [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, -0.5, 0], [0.5, 0, 0], [0, 0, 0]]),
    ],
)
def test_grasp_matrix_block_by_hand(r, d, block):
    np.testing.assert_array_equal(grasp_matrix_block(np.array(r), d), np.array(block, float))


def test_single_joint_spatial_grasp_by_hand():
    """Revolute z joint at (0.02, 0.01, 0); contact 0.05 m along the rod and 0.01 m up; Sigma_O at
    (0.03, 0, 0.12) (see reference_problems). J = z x (p_C - p_joint); G_O = [I; [r x]]."""
    grasp, _ = problem_grasp("single-joint-spatial")
    joint = np.array([0.02, 0.01, 0.0])
    for angle in (0.0, math.pi / 2, 0.3):
        kin = kinematics(grasp, np.array([angle]))
        p = joint + np.array([0.05 * math.cos(angle), 0.05 * math.sin(angle), 0.01])
        np.testing.assert_allclose(kin.points[0], p, rtol=0.0, atol=1e-15)
        np.testing.assert_allclose(kin.J[:, 0], np.cross([0.0, 0.0, 1.0], p - joint), atol=1e-15)
        rx, ry, rz = p - np.array([0.03, 0.0, 0.12])
        expected = [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, -rz, ry], [rz, 0, -rx], [-ry, rx, 0]]
        np.testing.assert_allclose(kin.G_O, expected, rtol=0.0, atol=1e-15)
        np.testing.assert_allclose(kin.normals[0], [-math.sin(angle), math.cos(angle), 0],
                                   atol=1e-15)


def test_A_O_is_J_beside_minus_G_O_transpose():
    grasp, q0 = problem_grasp("paper")
    kin = kinematics(grasp, q0)
    assert kin.A_O.shape == (6, 4 + 3)
    np.testing.assert_array_equal(kin.A_O[:, :4], kin.J)
    np.testing.assert_array_equal(kin.A_O[:, 4:], -kin.G_O.T)


# ---------------------------------------------------------------------- contact frames
@pytest.mark.parametrize(("problem", "seed"),
                         [("paper", 5), ("allegro-13", 5), ("mixed-joints", 5)])
def test_normals_are_fixed_to_their_bodies_and_tangents_complete_a_frame(problem, seed):
    """(The paper's C21 is fixed to the object's face, the other contacts to their links.)"""
    grasp, q0 = problem_grasp(problem)
    q = configuration(grasp, q0, seed)
    kin = kinematics(grasp, q)
    for i, link in enumerate(grasp.links):
        rotation = (kin.object_pose.rotation if grasp.normal_on[i] == "object"
                    else grasp.hand.link_pose(q, link).rotation)
        n = kin.normals[i]
        np.testing.assert_allclose(n, rotation @ grasp.normals_local[i], rtol=0.0, atol=1e-14)
        frame = np.vstack([n, kin.tangents[i]])  # rows n, t (planar) or n, t1, t2 (spatial)
        if grasp.d == 2:
            np.testing.assert_allclose(kin.tangents[i][0], np.cross([0, 0, 1.0], n), atol=1e-15)
            np.testing.assert_allclose(frame @ frame.T, np.eye(2), rtol=0.0, atol=1e-14)
        else:
            np.testing.assert_allclose(frame @ frame.T, np.eye(3), rtol=0.0, atol=1e-14)
            assert np.linalg.det(frame) == pytest.approx(1.0, abs=1e-14)


@pytest.mark.parametrize(
    "normal",
    [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [0.6, 0.0, -0.8], [0.48, 0.6, 0.64]],
)
def test_tangent_basis_spatial_is_right_handed_orthonormal(normal):
    n = np.array(normal)
    t1, t2 = tangent_basis(n, 3)
    frame = np.array([n, t1, t2])
    np.testing.assert_allclose(frame @ frame.T, np.eye(3), rtol=0.0, atol=1e-15)
    np.testing.assert_allclose(np.cross(n, t1), t2, rtol=0.0, atol=1e-15)


def test_object_points_follow_the_object_pose():
    grasp, q0 = problem_grasp("allegro-13")
    displacement = pin.SE3(pin.utils.rotate("y", 0.7), np.array([0.01, -0.02, 0.03]))
    pose = grasp.object.pose * displacement
    kin = kinematics(grasp, q0, pose)
    expected = [pose.act(p) for p in grasp.points_in_object]
    np.testing.assert_allclose(kin.object_points, expected, rtol=0.0, atol=1e-15)
    at_q0 = kinematics(grasp, q0)
    np.testing.assert_allclose(at_q0.object_points, at_q0.points, rtol=0.0, atol=1e-15)
    assert np.all(at_q0.separation() < 1e-15)


def test_world_declared_points_are_read_at_q0():
    grasp, q0 = problem_grasp("paper")
    for i, contact in enumerate(grasp.contacts):
        pose = grasp.hand.link_pose(q0, contact.link)
        np.testing.assert_allclose(pose.act(grasp.points_in_link[i])[:2], contact.point, atol=1e-15)
        np.testing.assert_allclose(grasp.object.pose.act(grasp.points_in_object[i])[:2],
                                   contact.point, atol=1e-15)


def test_nearly_unit_normal_is_accepted_and_normalised():
    grasp, q0 = problem_grasp("paper")
    contact = Contact("finger1_link1", [-0.0177, 0.0177], [0.6, 0.8 + 5e-7], 0.3)
    g = Grasp(grasp.hand, grasp.object, [contact], q0)
    assert np.linalg.norm(g.normals_local[0]) == pytest.approx(1.0, abs=1e-15)


def test_stored_arrays_are_read_only():
    grasp, _ = problem_grasp("paper")
    for array in (grasp.mu, grasp.points_in_link, grasp.normals_local, grasp.points_in_object):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1.0


# ---------------------------------------------------------------------- validation
PLANAR_OK = Contact("finger1_link1", [-0.0177, 0.0177], [1.0, 0.0], 0.3)
SPATIAL_OK = Contact("link_3.0", [0.0, 0.0, 0.02], [1.0, 0.0, 0.0], 0.3, frame="link")


# A Contact validates itself on construction (its index in a grasp is not known yet): the error
# names the field. What depends on the grasp (the mode's sizes, z = 0 in planar mode, the link) is
# checked by the grasp, whose errors name the contact and its index.
def _grasp_with_a_good_contact(mode: str):
    """A grasp of the mode, its q0 and a valid contact to declare before a bad one."""
    if mode == "planar":
        grasp, q0 = problem_grasp("paper")
        return grasp, q0, PLANAR_OK
    grasp = load_problem("allegro-links", contacts=1)
    return grasp, grasp.q0, SPATIAL_OK


@pytest.mark.parametrize(
    ("mode", "link", "point", "normal", "mu", "frame", "field", "fragment"),
    [
        ("planar", "finger1_link1", [0.0, 0.1], [0.0, 0.0], 0.3, "world", "normal",
         "normal must be a non-zero"),
        ("planar", "finger1_link1", [0.0, 0.1], [1.0, 1.0], 0.3, "world", "normal",
         "normal must be a unit vector (to 0.0001), got [1.0, 1.0] (norm 1.41421356)"),
        ("planar", "finger1_link1", [0.0, 0.1], [0.6, 0.7], 0.3, "world", "normal",
         "normal must be a unit"),
        ("planar", "finger1_link1", [0.0, 0.1], [0.0, 1.0], 0.0, "world", "mu",
         "mu must be a finite number > 0, got 0.0"),
        ("planar", "finger1_link1", [0.0, 0.1], [0.0, 1.0], -0.3, "world", "mu",
         "mu must be a finite number > 0, got -0.3"),
        ("planar", "finger1_link1", [0.0, 0.1], [0.0, 1.0], math.nan, "world", "mu",
         "mu must be a finite number > 0, got nan"),
        ("planar", "finger1_link1", [0.0, 0.1], [0.0, 1.0], "0.3", "world", "mu",
         "mu must be a finite number > 0, got '0.3'"),
        ("planar", "finger1_link1", [1.0, 2.0, 0.0, 3.0], [0.0, 1.0], 0.3, "world", "point",
         "point must be a finite 2- or 3-vector [m], got [1.0, 2.0, 0.0, 3.0]"),
        ("planar", "finger1_link1", [1.0], [0.0, 1.0], 0.3, "world", "point",
         "point must be a finite 2- or 3-vector [m], got [1.0]"),
        ("planar", "finger1_link1", [math.inf, 0.0], [0.0, 1.0], 0.3, "world", "point",
         "point must be a finite 2- or 3-vector"),
        ("planar", "finger1_link1", [0.0, 0.1], [0.0, 1.0, 0.0, 0.0], 0.3, "world", "normal",
         "normal must be a finite 2-vector like the point, got [0.0, 1.0, 0.0, 0.0]"),
        ("planar", "finger1_link1", [0.0, 0.1, 0.01], [0.0, 1.0], 0.3, "world", "normal",
         "normal must be a finite 3-vector like the point, got [0.0, 1.0]"),
        ("planar", "finger1_link1", [0.0, 0.1], [0.0, 0.6, 0.8], 0.3, "world", "normal",
         "normal must be a finite 2-vector like the point, got [0.0, 0.6, 0.8]"),
        ("planar", "finger1_link1", [0.0, 0.1], [0.0, 1.0], 0.3, "body", "frame",
         "frame must be one of 'world', 'link', got 'body'"),
        ("spatial", "link_3.0", [0.01, 0.02], [1.0, 0.0, 0.0], 0.3, "link", "normal",
         "normal must be a finite 2-vector like the point, got [1.0, 0.0, 0.0]"),
        ("spatial", "link_3.0", [0.01, 0.02, 0.0], [1.0, 0.0], 0.3, "link", "normal",
         "normal must be a finite 3-vector like the point, got [1.0, 0.0]"),
        ("spatial", "link_3.0", [0.01, 0.02, 0.0], [0.0, 0.0, 0.0], 0.3, "link", "normal",
         "normal must be a non-zero"),
        ("spatial", "link_3.0", [0.01, 0.02, 0.0], [0.0, 0.0, 2.0], 0.3, "link", "normal",
         "normal must be a unit vector"),
        ("spatial", "link_3.0", [0.01, 0.02, 0.0], [0.0, 0.0, 1.0], 0.0, "link", "mu",
         "mu must be a finite number > 0"),
    ],
)
def test_invalid_contact_raises_contact_error(mode, link, point, normal, mu, frame, field,
                                              fragment):
    grasp, q0, good = _grasp_with_a_good_contact(mode)
    with pytest.raises(ContactError) as info:
        bad = Contact(link, point, normal, mu, frame=frame)
        Grasp(grasp.hand, grasp.object, [good, bad], q0)
    assert info.value.index is None
    assert info.value.field == field
    assert str(info.value).startswith(f"{field} ")
    assert fragment in str(info.value)
    assert isinstance(info.value, HybridGraspError)


@pytest.mark.parametrize(
    ("mode", "link", "point", "normal", "fragment"),
    [
        ("planar", "finger1_link1", [0.0, 0.1, 0.01], [0.0, 1.0, 0.0],
         "point and normal need z = 0 in planar mode"),
        ("planar", "finger1_link1", [0.0, 0.1, 0.0], [0.0, 0.6, 0.8],
         "point and normal need z = 0 in planar mode"),
        ("spatial", "link_3.0", [0.01, 0.02], [1.0, 0.0],
         "point must be a finite 3-vector, got [0.01, 0.02]"),
    ],
)
def test_contact_invalid_for_the_grasp_raises_contact_error_with_its_index(mode, link, point,
                                                                            normal, fragment):
    grasp, q0, good = _grasp_with_a_good_contact(mode)
    bad = Contact(link, point, normal, 0.3, frame="world" if mode == "planar" else "link")
    with pytest.raises(ContactError) as info:
        Grasp(grasp.hand, grasp.object, [good, bad], q0)
    assert info.value.index == 1
    assert str(info.value).startswith("contact C1 (index 1): ")
    assert fragment in str(info.value)
    assert isinstance(info.value, HybridGraspError)


def test_contact_on_unknown_link_lists_the_links():
    grasp, q0 = problem_grasp("paper")
    bad = Contact("finger3_link1", [0.0, 0.1], [0.0, 1.0], 0.3)
    with pytest.raises(ContactError) as info:
        Grasp(grasp.hand, grasp.object, [PLANAR_OK, bad], q0)
    assert (info.value.index, info.value.field) == (1, "link")
    cause = info.value.__cause__
    assert isinstance(cause, LinkNotFound)
    assert cause.name == "finger3_link1"
    assert cause.links == grasp.hand.link_names
    assert "link 'finger3_link1' is not in the hand; its links are: palm, finger1_link1, " \
        "finger1_link2, finger1_tip" in str(info.value)


def test_empty_contact_list_raises():
    grasp, q0 = problem_grasp("paper")
    with pytest.raises(ContactError, match="a grasp needs at least one contact") as info:
        Grasp(grasp.hand, grasp.object, [], q0)
    assert info.value.index is None


def test_non_contact_declaration_raises():
    grasp, q0 = problem_grasp("paper")
    declaration = {"link": "finger1_link1", "point": [0, 0.1], "normal": [0, 1], "mu": 0.3}
    with pytest.raises(ContactError, match="contact 0: expected a Contact, got dict"):
        Grasp(grasp.hand, grasp.object, [declaration], q0)


@pytest.mark.parametrize("q", [np.zeros(3), np.zeros(5), np.array([0.0, 0.0, math.nan, 0.0])])
def test_wrong_configuration_raises_configuration_error(q):
    grasp, _ = problem_grasp("paper")
    with pytest.raises(ConfigurationError, match="q must be a finite vector of 4 joint values"):
        Grasp(grasp.hand, grasp.object, [PLANAR_OK], q)
    with pytest.raises(ConfigurationError, match="q must be a finite vector of 4 joint values"):
        kinematics(grasp, q)


# ---------------------------------------------------------------------- property test
@settings(max_examples=40, deadline=None)
@given(
    angles=st.lists(st.floats(-3.0, 3.0), min_size=4, max_size=4),
    along=st.lists(st.floats(0.0, 0.1), min_size=3, max_size=3),
    normal_angle=st.floats(-math.pi, math.pi),
    pose=st.tuples(st.floats(-3.0, 3.0), st.floats(-0.2, 0.2), st.floats(-0.2, 0.2)),
    twist=st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3),
)
def test_random_planar_grasps_J_and_G_O(angles, along, normal_angle, pose, twist):
    """Random contacts along the paper hand's links at random q: J matches finite differences,
    and G_O satisfies virtual work for a random object pose and twist."""
    grasp, _ = problem_grasp("paper")
    hand = grasp.hand
    normal = [math.cos(normal_angle), math.sin(normal_angle)]
    links = ["finger1_link1", "finger1_link2", "finger2_link2"]
    contacts = [Contact(link, [s, 0.0], normal, 0.5, frame="link")
                for link, s in zip(links, along, strict=True)]
    obj = RigidObject.create(0.3, center_of_gravity=[0.05, 0.07], size=[0.1, 0.1])
    q = np.array(angles)
    random_grasp = Grasp(hand, obj, contacts, q)
    object_pose = pin.SE3(pin.utils.rotate("z", pose[0]), np.array([pose[1], pose[2], 0.0]))
    kin = kinematics(random_grasp, q, object_pose)
    np.testing.assert_allclose(kin.J, finite_difference_J(random_grasp, q), rtol=0.0,
                               atol=J_RTOL * max(np.abs(kin.J).max(), 1e-2))
    f = np.random.default_rng(0).normal(size=random_grasp.Ld)
    v_O = np.array(twist)
    velocities = material_point_velocities(kin.points, object_pose.translation, v_O, 3)
    power = sum(f[2 * i : 2 * i + 2] @ velocities[i][:2] for i in range(3))
    assert f @ kin.G_O.T @ v_O == pytest.approx(power, rel=1e-12, abs=1e-13)


# ---------------------------------------------------------------------- geometry sanity warnings
def _paper_contacts(**changes):
    scenario = load_scenario()
    contacts = list(scenario.contacts)
    for index, fields in changes.items():
        i = int(index[1:])
        data = {**contacts[i].__dict__, **fields}
        contacts[i] = Contact(**data)
    return scenario, contacts


@pytest.mark.parametrize(
    ("changes", "fragment"),
    [
        ({"c2": {"normal": (1.0, 0.0)}}, "points away from the object's centre of gravity"),
        ({"c2": {"point": (0.0823 + 0.01, 0.1)}}, "mm from the surface of the box object"),
    ],
)
def test_mistyped_contacts_draw_a_geometry_warning(changes, fragment):
    scenario, contacts = _paper_contacts(**changes)
    with pytest.warns(ContactGeometryWarning, match=fragment):
        Grasp(scenario.hand, scenario.object, contacts, scenario.q0)


@pytest.mark.parametrize("name", ["paper-sec8", "allegro-envelope"])
def test_builtin_scenarios_have_believable_contacts(name):
    scenario = load_scenario(name)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ContactGeometryWarning)
        scenario.grasp()


# ---------------------------------------------------------------------- normal_on
def _with_normals_on(grasp: Grasp, on: dict[int, str]) -> Grasp:
    """The same grasp with some contacts' normals fixed to another body."""
    contacts = [Contact(c.link, c.point, c.normal, c.mu, c.frame, c.name,
                        on.get(i, c.normal_on)) for i, c in enumerate(grasp.contacts)]
    return Grasp(grasp.hand, grasp.object, contacts, grasp.q0)


def _random_state(grasp: Grasp, seed: int):
    rng = np.random.default_rng(seed)
    q = grasp.q0 + 0.2 * rng.normal(size=grasp.hand.nq)
    if grasp.mode == "planar":
        R = pin.utils.rotate("z", rng.uniform(-1, 1))
    else:
        R = pin.exp3(rng.normal(size=3))
    pose = pin.SE3(R @ grasp.object_pose0.rotation,
                   grasp.object_pose0.translation + 0.01 * rng.normal(size=3) * (
                       [1, 1, 0] if grasp.mode == "planar" else 1))
    return grasp.state(q, pose)


@pytest.mark.parametrize(("problem", "on"), [("paper", {2: "object"}),
                                             ("allegro-4", {1: "object", 3: "object"})])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_normals_follow_the_body_they_are_fixed_to(problem, on, seed):
    """At q0 nothing changes; at any other state an object-fixed normal and its tangents are
    the initial ones turned by the object's rotation, a link-fixed one by its link's."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        base = load_problem(problem)
        grasp = _with_normals_on(base, on)
    assert grasp.normal_on == tuple(on.get(i, "link") for i in range(grasp.L))
    s0, b0 = grasp.initial_state(), base.initial_state()
    for name in ("J", "G_O", "normals", "tangents"):
        np.testing.assert_allclose(getattr(s0, name), getattr(b0, name), rtol=0, atol=1e-15)
    s = _random_state(grasp, seed)
    link_state = base.state(s.q, s.object_pose)
    R_rel = s.object_pose.rotation @ grasp.object_pose0.rotation.T  # the object's turn since q0
    for i in range(grasp.L):
        if i in on:
            np.testing.assert_allclose(s.normals[i], R_rel @ s0.normals[i], rtol=0, atol=1e-14)
            np.testing.assert_allclose(s.tangents[i], s0.tangents[i] @ R_rel.T, rtol=0,
                                       atol=1e-14)
        else:
            np.testing.assert_array_equal(s.normals[i], link_state.normals[i])
            np.testing.assert_array_equal(s.tangents[i], link_state.tangents[i])
        frame = np.vstack([s.tangents[i], s.normals[i]])
        np.testing.assert_allclose(frame @ frame.T, np.eye(grasp.d), rtol=0, atol=1e-14)
    np.testing.assert_array_equal(s.J, link_state.J)  # J and G_O do not depend on the normals
    np.testing.assert_array_equal(s.G_O, link_state.G_O)
    assert [row["normal_on"] for row in grasp.contact_table()] == list(grasp.normal_on)


def test_the_simulator_checks_object_fixed_normals_in_its_constraint_frames():
    """The simulator's margins (from lambda in the link-fixed constraint frames) equal the
    records' (from the grasp state's world normals) along a run where the object turns."""
    grasp = _with_normals_on(load_problem("paper"), {2: "object"})
    sim = Simulator(grasp)
    state = sim.initial_state(object_twist=[0.0, 0.0, 2.0])
    contacts = sim.contacts
    for _ in range(3):
        for _ in range(100):
            state = sim.step(state, np.zeros(grasp.M))
        contacts.accelerations(state.q, state.v, np.zeros(grasp.nv))
        lam = contacts.dynamics.lambda_c.copy()
        world = grasp.state(state.hand_q, state.object_pose)
        f = contacts.forces(lam)
        expected = friction_margins(world.normals, world.tangents, f, grasp.mu)
        np.testing.assert_allclose(contacts.friction_margins(lam), expected, rtol=0, atol=1e-12)
        assert contacts.may_slip(lam) == bool(expected.min() < 0.0)
    assert planar_angle(state.object_pose) > 0.04  # the object did turn (2.6 deg)


@pytest.mark.parametrize("key", ["paper", "allegro-4"])
def test_the_cores_friction_margins_are_the_references(key):
    """The compiled dynamics' margins of the latest lambda (the simulator's per-step check)
    against the reference's from the same lambda, with normals fixed to links and to the object,
    along a run where the object turns."""
    grasp = _with_normals_on(load_problem(key), {1: "object", 2: "object"})
    sim = Simulator(grasp)
    twist = np.zeros(grasp.D)
    twist[-1] = 2.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the twist projected onto what the grasp allows
        state = sim.initial_state(object_twist=twist)
    contacts = sim.contacts
    assert contacts.backend == "compiled"
    tau = np.zeros(grasp.M)
    for _ in range(3):
        for _ in range(50):
            state = sim.step(state, tau)
        expected = contacts.friction_margins(contacts.dynamics.latest_lambda)
        np.testing.assert_allclose(contacts.latest_margins(), expected, rtol=0,
                                   atol=1e-12 * max(1.0, float(np.abs(expected).max())))
    assert np.ptp(expected) > 1e-3  # the margins differ between contacts: a real check


def test_a_bad_normal_on_is_named():
    with pytest.raises(ContactError) as info:
        Contact("palm", [0.0, 0.0], [1.0, 0.0], 0.3, normal_on="face")
    assert str(info.value) == "normal_on must be one of 'link', 'object', got 'face'"
