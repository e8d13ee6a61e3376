"""Tests of hybrid_grasp.grasp: one model and one data per grasp, every term read from one update.

The dynamics terms are checked against second formulations: the hand's M_q and h_q against
Pinocchio's crba / nonLinearEffects on the hand's own model (a different model and data), the
object's closed-form M_Or and h_Or (eq. (13)) against the object body's block of Pinocchio's
whole-model dynamics, moved from its body frame to world-aligned axes.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hybrid_grasp.exceptions import ConfigurationError, HybridGraspError, ShapeError
from hybrid_grasp.problems import load_problem
from hybrid_grasp.simulation import Simulator
from hybrid_grasp.spatial import cross, planar_pose

PROBLEM_KEYS = ("paper", "allegro-hybrid", "mixed-joint", "continuous-planar")


def _random_state(grasp, seed):
    rng = np.random.default_rng(seed)
    q = pin.integrate(grasp.hand.model, grasp.q0, 0.2 * rng.normal(size=grasp.M))
    v = rng.normal(size=grasp.M)
    if grasp.mode == "planar":
        x, y, theta = rng.normal(size=3) * (0.05, 0.05, 0.5)
        pose = planar_pose(x, y, theta, grasp.object_height)
        twist = rng.normal(size=3)
    else:
        pose = pin.SE3(pin.exp3(rng.normal(size=3)), 0.05 * rng.normal(size=3))
        twist = rng.normal(size=6)
    return q, v, pose, twist


def _body_map(rotation, mode):
    """X with v_body = X v_O (the object joint's body-frame velocity from the world twist)."""
    if mode == "planar":
        X = np.eye(3)
        X[:2, :2] = rotation[:2, :2].T
        return X
    X = np.zeros((6, 6))
    X[:3, :3] = X[3:, 3:] = rotation.T
    return X


@pytest.mark.parametrize("key", PROBLEM_KEYS)
@pytest.mark.parametrize("seed", (0, 1, 2))
def test_object_terms_equal_pinocchios_body_dynamics(key, seed):
    """M_Or = X^T M_b X and h_Or = X^T (M_b X' v_O + nle_b), with M_b, nle_b the object body's block
    of crba / nonLinearEffects on the whole model (body frame) and X' v_O = (-R^T (w x v), 0)."""
    grasp = load_problem(key)
    q, v, pose, twist = _random_state(grasp, seed)
    s = grasp.state(q, pose, v, twist)
    model = grasp.model
    data = model.createData()
    q_full = grasp.configuration(q, pose)
    v_full = grasp.velocity(pose, v, twist)
    M = pin.crba(model, data, q_full)
    M = np.triu(M) + np.triu(M, 1).T
    nle = pin.nonLinearEffects(model, data, q_full, v_full)
    block = slice(grasp.M, grasp.nv)
    M_b, nle_b = M[block, block], nle[block]
    R = pose.rotation
    X = _body_map(R, grasp.mode)
    if grasp.mode == "planar":
        w = np.array([0.0, 0.0, twist[2]])
        drift = np.zeros(3)
        drift[:2] = (-R.T @ cross(w, np.array([twist[0], twist[1], 0.0])))[:2]
    else:
        drift = np.concatenate([-R.T @ cross(twist[3:], twist[:3]), np.zeros(3)])
    scale = max(1.0, np.abs(M_b).max())
    np.testing.assert_allclose(s.M_Or, X.T @ M_b @ X, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(s.h_Or, X.T @ (M_b @ drift + nle_b), rtol=0,
                               atol=1e-12 * max(1.0, np.abs(nle_b).max()))


@pytest.mark.parametrize("key", PROBLEM_KEYS)
def test_hand_terms_equal_the_hand_models_own(key):
    grasp = load_problem(key)
    q, v, pose, twist = _random_state(grasp, 7)
    s = grasp.state(q, pose, v, twist)
    hand = grasp.hand.model
    data = hand.createData()
    M = pin.crba(hand, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    np.testing.assert_allclose(s.M_q, M, rtol=0, atol=1e-13 * np.abs(M).max())
    np.testing.assert_allclose(s.h_q, pin.nonLinearEffects(hand, data, q, v), rtol=0,
                               atol=1e-12)


@pytest.mark.parametrize("key", PROBLEM_KEYS)
def test_kinematic_and_dynamic_updates_agree(key):
    grasp = load_problem(key)
    q, v, pose, twist = _random_state(grasp, 3)
    kinematic = grasp.state(q, pose)
    dynamic = grasp.state(q, pose, v, twist)
    for name in ("J", "G_O", "points", "object_points", "normals", "tangents"):
        np.testing.assert_array_equal(getattr(kinematic, name), getattr(dynamic, name), name)
    assert not kinematic.has_dynamics and dynamic.has_dynamics
    assert kinematic.M_q is None and dynamic.M_q.shape == (grasp.M, grasp.M)


def test_state_arrays_are_read_only_copies():
    grasp = load_problem("paper")
    q = grasp.q0.copy()
    s = grasp.state(q, grasp.object_pose0, np.zeros(grasp.M), np.zeros(grasp.D))
    q[0] = 5.0
    assert s.q[0] == grasp.q0[0]
    for name in ("J", "G_O", "points", "normals", "M_q", "h_Or", "c"):
        with pytest.raises(ValueError):
            getattr(s, name)[0] = 1.0


def test_the_object_pose_is_required_and_checked():
    grasp = load_problem("paper")
    with pytest.raises(TypeError):
        grasp.state(grasp.q0)  # no silent default: G_O depends on the pose
    with pytest.raises(ShapeError, match="pin.SE3"):
        grasp.state(grasp.q0, None)
    bad = grasp.object_pose0.copy()
    bad.translation = np.array([np.nan, 0.0, 0.0])
    with pytest.raises(ShapeError, match="non-finite"):
        grasp.state(grasp.q0, bad)
    with pytest.raises(ShapeError, match="both v and object_twist"):
        grasp.state(grasp.q0, grasp.object_pose0, v=np.zeros(grasp.M))
    with pytest.raises(ConfigurationError, match="object_twist"):
        grasp.state(grasp.q0, grasp.object_pose0, np.zeros(grasp.M), [np.nan, 0.0, 0.0])
    with pytest.raises(ConfigurationError, match="^q must be"):
        grasp.state("abc", grasp.object_pose0)


@pytest.mark.parametrize("key", ("paper", "allegro-hybrid"))
def test_whole_model_layout_round_trips(key):
    """configuration / velocity / split invert each other, planar heights included."""
    grasp = load_problem(key)
    q, v, pose, twist = _random_state(grasp, 4)
    q_full = grasp.configuration(q, pose)
    v_full = grasp.velocity(pose, v, twist)
    q_back, v_back, pose_back, twist_back = grasp.split(q_full, v_full)
    np.testing.assert_allclose(q_back, q, atol=1e-15)
    np.testing.assert_allclose(v_back, v, atol=1e-15)
    np.testing.assert_allclose(pose_back.homogeneous, pose.homogeneous, atol=1e-15)
    np.testing.assert_allclose(twist_back, twist, atol=1e-14)


def test_a_planar_object_keeps_its_height():
    from hybrid_grasp import Contact, Grasp, HandModel, RigidObject

    hand = HandModel.from_urdf("two_finger_planar", "planar")
    obj = RigidObject.create(0.1, center_of_gravity=[0.05, 0.1, 0.02], size=[0.05, 0.05])
    grasp = Grasp(hand, obj, [Contact("finger1_link1", [0.05, 0.0], [0.0, 1.0], 0.5,
                                      frame="link")], np.radians([90.0, -90.0, 90.0, 90.0]))
    assert grasp.object_height == 0.02
    pose = grasp.split(grasp.initial_configuration())[1]
    assert pose.translation[2] == 0.02


def test_the_simulator_integrates_the_grasps_model():
    grasp = load_problem("paper")
    sim = Simulator(grasp, backend="python")
    assert sim.model is grasp.model
    # the plant's data, apart from the controller's
    assert sim.contacts.dynamics.data is not grasp.data


def test_contact_errors_name_the_contact():
    from hybrid_grasp import Contact, Grasp

    grasp = load_problem("paper")
    contacts = [*grasp.contacts, Contact("no_such_link", [0.0, 0.0], [1.0, 0.0], 0.3,
                                         name="extra")]
    with pytest.raises(HybridGraspError, match=r"contact extra \(index 3\): link"):
        Grasp(grasp.hand, grasp.object, contacts, grasp.q0)
