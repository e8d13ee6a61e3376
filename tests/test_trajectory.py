"""Tests of hybrid_grasp.trajectory (quintic law, desired motions), hybrid_grasp.spatial (pose
errors) and hybrid_grasp.inverse_kinematics (hand following)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hybrid_grasp.exceptions import ConfigurationError, HybridGraspError, UnreachablePose
from hybrid_grasp.inverse_kinematics import solve_hand_configuration
from hybrid_grasp.spatial import planar_angle, pose_coordinates, pose_error
from hybrid_grasp.trajectory import (
    DesiredMotion,
    MotionSettings,
    quintic,
)

FD_STEP = 1e-5


# ---------------------------------------------------------------------- quintic
@pytest.mark.parametrize(
    ("s", "value", "first", "second"),
    [
        (-0.5, 0.0, 0.0, 0.0),  # held before the start
        (0.0, 0.0, 0.0, 0.0),
        (0.5, 0.5, 1.875, 0.0),  # 30 s^2 (1 - s)^2 = 1.875, inflection at the middle
        # 10/64 - 15/256 + 6/1024; 30/16 * 9/16; 15 * 0.75 * 0.5
        (0.25, 0.103515625, 1.0546875, 5.625),
        (1.0, 1.0, 0.0, 0.0),
        (1.5, 1.0, 0.0, 0.0),  # held after the end
    ],
)
def test_quintic_values(s, value, first, second):
    np.testing.assert_allclose(quintic(s), (value, first, second), atol=1e-15)


@pytest.mark.parametrize("s", [0.05, 0.2, 0.37, 0.5, 0.81, 0.95])
def test_quintic_derivatives_are_finite_differences(s):
    h = FD_STEP
    value, first, second = quintic(s)
    np.testing.assert_allclose(first, (quintic(s + h)[0] - quintic(s - h)[0]) / (2 * h), rtol=1e-8,
                               atol=1e-9)
    np.testing.assert_allclose(second, (quintic(s + h)[1] - quintic(s - h)[1]) / (2 * h), rtol=1e-7,
                               atol=1e-8)
    assert 0.0 < value < 1.0 and first > 0.0


# ---------------------------------------------------------------------- desired motion
PLANAR_MOTION = MotionSettings(duration=1.0, start_angle_deg=-1.0, end_angle_deg=10.0,
                               start_translation=(0.0, 0.0, 0.0),
                               end_translation=(0.02, -0.01, 0.0))
SPATIAL_AXIS = tuple((np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])).tolist())
SPATIAL_MOTION = MotionSettings(duration=0.8, axis=SPATIAL_AXIS, start_angle_deg=5.0,
                                end_angle_deg=-30.0, start_translation=(0.01, 0.0, -0.02),
                                end_translation=(-0.03, 0.04, 0.05))
INITIAL_POSE = pin.SE3(pin.rpy.rpyToMatrix(0.2, -0.4, 1.1), np.array([0.1, -0.2, 0.3]))
PLANAR_INITIAL = pin.SE3(pin.utils.rotate("z", 0.7), np.array([0.05, 0.02, 0.0]))


def _pose_rate(motion: DesiredMotion, t: float, h: float) -> np.ndarray:
    """Central difference of the pose: (dp/dt, log3(R(t+h) R(t-h)^T) / 2h), world-aligned."""
    plus, minus = motion.at(t + h).pose, motion.at(t - h).pose
    linear = (plus.translation - minus.translation) / (2 * h)
    angular = pin.log3(plus.rotation @ minus.rotation.T) / (2 * h)
    if motion.mode == "planar":
        return np.array([linear[0], linear[1], angular[2]])
    return np.concatenate([linear, angular])


@pytest.mark.parametrize(
    ("mode", "initial", "settings"),
    [("planar", PLANAR_INITIAL, PLANAR_MOTION), ("spatial", INITIAL_POSE, SPATIAL_MOTION)],
)
@pytest.mark.parametrize("fraction", [0.1, 0.33, 0.5, 0.77, 0.93])
def test_twist_and_acceleration_are_derivatives_of_the_pose(mode, initial, settings, fraction):
    motion = DesiredMotion(initial, settings, mode)
    t = fraction * settings.duration
    desired = motion.at(t)
    np.testing.assert_allclose(desired.twist, _pose_rate(motion, t, FD_STEP), rtol=1e-7, atol=1e-9)
    acc_fd = (motion.at(t + FD_STEP).twist - motion.at(t - FD_STEP).twist) / (2 * FD_STEP)
    np.testing.assert_allclose(desired.acceleration, acc_fd, rtol=1e-7, atol=1e-8)
    assert np.linalg.norm(desired.twist) > 1e-3  # the check is not vacuous


@pytest.mark.parametrize(
    ("mode", "initial", "settings"),
    [("planar", PLANAR_INITIAL, PLANAR_MOTION), ("spatial", INITIAL_POSE, SPATIAL_MOTION)],
)
def test_motion_end_points_and_hold(mode, initial, settings):
    motion = DesiredMotion(initial, settings, mode)
    axis = np.array(settings.axis)
    for t, angle, shift in ((0.0, settings.start_angle_deg, settings.start_translation),
                            (settings.duration, settings.end_angle_deg, settings.end_translation),
                            (2.0 * settings.duration, settings.end_angle_deg,
                             settings.end_translation)):
        desired = motion.at(t)
        R = pin.exp3(axis * np.radians(angle)) @ initial.rotation
        np.testing.assert_allclose(desired.pose.rotation, R, atol=1e-14)
        np.testing.assert_allclose(desired.pose.translation, initial.translation + np.array(shift),
                                   atol=1e-15)
        np.testing.assert_allclose(desired.twist, 0.0, atol=1e-15)
        np.testing.assert_allclose(desired.acceleration, 0.0, atol=1e-15)


# ---------------------------------------------------------------------- pose error
@pytest.mark.parametrize(
    ("rotation_vector", "shift"),
    [
        ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
        ([0.1, -0.2, 0.3], [0.01, 0.02, -0.03]),
        ([0.0, 2.5, -1.0], [-0.5, 0.0, 0.2]),  # a large rotation (angle < pi)
    ],
)
def test_spatial_pose_error(rotation_vector, shift):
    """desired = exp(w) R about world axes, p + dp: error = (dp, w)."""
    w, dp = np.array(rotation_vector), np.array(shift)
    desired = pin.SE3(pin.exp3(w) @ INITIAL_POSE.rotation, INITIAL_POSE.translation + dp)
    np.testing.assert_allclose(pose_error(desired, INITIAL_POSE, "spatial"),
                               np.concatenate([dp, w]), atol=1e-12)


@pytest.mark.parametrize(
    ("angle_deg", "expected_deg"),
    [(0.0, 0.0), (10.0, 10.0), (-35.0, -35.0), (350.0, -10.0), (190.0, -170.0)],
)
def test_planar_pose_error_wraps_the_angle(angle_deg, expected_deg):
    dp = np.array([0.01, -0.02, 0.0])
    desired = pin.SE3(pin.utils.rotate("z", np.radians(angle_deg)) @ PLANAR_INITIAL.rotation,
                      PLANAR_INITIAL.translation + dp)
    np.testing.assert_allclose(pose_error(desired, PLANAR_INITIAL, "planar"),
                               [dp[0], dp[1], np.radians(expected_deg)], atol=1e-12)


@pytest.mark.parametrize(
    ("mode", "initial", "settings"),
    [("planar", PLANAR_INITIAL, PLANAR_MOTION), ("spatial", INITIAL_POSE, SPATIAL_MOTION)],
)
def test_pose_error_over_a_short_time_is_twist_times_time(mode, initial, settings):
    """pose_error(T(t + h), T(t)) = h v(t) + O(h^2): the error is in the twist's coordinates."""
    motion = DesiredMotion(initial, settings, mode)
    t, h = 0.4 * settings.duration, 1e-6
    error = pose_error(motion.at(t + h).pose, motion.at(t).pose, mode)
    np.testing.assert_allclose(error / h, motion.at(t).twist, rtol=1e-5, atol=1e-7)


def test_pose_coordinates():
    np.testing.assert_allclose(pose_coordinates(PLANAR_INITIAL, "planar"), [0.05, 0.02, 0.7],
                               atol=1e-15)
    assert planar_angle(PLANAR_INITIAL) == pytest.approx(0.7, abs=1e-15)
    coords = pose_coordinates(INITIAL_POSE, "spatial")
    np.testing.assert_allclose(coords[:3], INITIAL_POSE.translation, atol=0)
    np.testing.assert_allclose(pin.exp3(coords[3:]), INITIAL_POSE.rotation, atol=1e-14)


# ---------------------------------------------------------------------- hand configuration
@pytest.mark.parametrize("angle_deg", [-1.0, 4.0, 10.0, 15.0])
def test_paper_hand_follows_a_rotated_object(angle_deg, paper_grasp):
    grasp = paper_grasp
    pose = pin.SE3(pin.utils.rotate("z", np.radians(angle_deg)), np.zeros(3)) * grasp.object.pose
    q = solve_hand_configuration(grasp, grasp.q0, pose)
    assert grasp.state(q, pose).separation().max() < 1e-12
    assert np.linalg.norm(q - grasp.q0) > 1e-3  # the hand did move


def test_spatial_hand_follows_a_small_displacement(allegro_active):
    """A purely active Allegro grasp (a~ = 6) reaches a small rotation and translation."""
    grasp = allegro_active
    pose = pin.SE3(pin.exp3(np.array([0.002, -0.003, 0.004])) @ grasp.object.pose.rotation,
                   grasp.object.pose.translation + np.array([0.001, -0.0015, 0.002]))
    q = solve_hand_configuration(grasp, grasp.q0, pose)
    assert grasp.state(q, pose).separation().max() < 1e-12


def test_unreachable_pose_raises(paper_grasp):
    """The paper's object can only rotate about Sigma_O: a 5 cm translation is out of reach."""
    grasp = paper_grasp
    pose = pin.SE3(np.eye(3), np.array([0.05, 0.0, 0.0])) * grasp.object.pose
    with pytest.raises(HybridGraspError, match="cannot follow"):
        solve_hand_configuration(grasp, grasp.q0, pose)


@pytest.mark.parametrize(
    "kwargs",
    [{"duration": 0.0}, {"duration": float("nan")}, {"axis": (0.0, 0.0, 2.0)},
     {"axis": (1.0, 0.0)}, {"end_angle_deg": float("inf")}],
)
def test_motion_settings_reject_bad_values(kwargs):
    with pytest.raises(ConfigurationError):
        MotionSettings(**kwargs)


def test_unreachable_object_pose_is_a_specific_error(paper_grasp):
    grasp = paper_grasp
    far = pin.SE3(np.eye(3), np.array([1.0, 1.0, 0.0]))  # 1.4 m away: out of the fingers' reach
    with pytest.raises(UnreachablePose) as info:
        solve_hand_configuration(grasp, grasp.q0, far, max_iter=10)
    assert info.value.separation > 0.1
