"""Tests of hybrid_grasp.spatial: rigid-body algebra, against numpy and finite differences."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hybrid_grasp.spatial import (
    body_velocity,
    cross,
    joint_configuration,
    joint_pose,
    planar_angle,
    planar_coordinates,
    planar_pose,
    pose_coordinates,
    pose_error,
    skew,
    world_acceleration,
    world_twist,
)


def test_cross_and_skew_match_numpy():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(2, 5, 3))
    np.testing.assert_allclose(cross(a, b), np.cross(a, b), atol=1e-15)
    np.testing.assert_allclose(skew(a[0]) @ b[0], np.cross(a[0], b[0]), atol=1e-15)


def test_planar_poses_keep_their_height_and_angle():
    pose = planar_pose(0.1, -0.2, 2.5, z=0.03)
    assert pose.translation[2] == 0.03
    assert planar_angle(pose) == pytest.approx(2.5)
    np.testing.assert_allclose(planar_coordinates(pose), [0.1, -0.2, 2.5])
    q = joint_configuration(pose, "planar")
    np.testing.assert_allclose(joint_pose(q, "planar", 0.03).homogeneous, pose.homogeneous,
                               atol=1e-15)


def test_spatial_joint_configuration_round_trips():
    pose = pin.SE3(pin.exp3(np.array([0.3, -0.2, 0.9])), np.array([0.1, 0.2, 0.3]))
    back = joint_pose(joint_configuration(pose, "spatial"), "spatial")
    np.testing.assert_allclose(back.homogeneous, pose.homogeneous, atol=1e-15)


@pytest.mark.parametrize("mode", ["planar", "spatial"])
def test_pose_error_is_the_displacement_that_maps_actual_to_desired(mode):
    rng = np.random.default_rng(1)
    if mode == "planar":
        actual, desired = planar_pose(0.1, 0.2, 0.3), planar_pose(0.15, 0.1, 0.7)
        e = pose_error(desired, actual, mode)
        np.testing.assert_allclose(e, [0.05, -0.1, 0.4], atol=1e-15)
        np.testing.assert_allclose(pose_coordinates(desired, mode), [0.15, 0.1, 0.7])
        return
    actual = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))
    omega = 0.3 * rng.normal(size=3)
    desired = pin.SE3(pin.exp3(omega) @ actual.rotation, actual.translation + [0.1, 0, 0])
    np.testing.assert_allclose(pose_error(desired, actual, mode), [0.1, 0, 0, *omega],
                               atol=1e-12)


@pytest.mark.parametrize("mode", ["planar", "spatial"])
def test_twists_and_accelerations_by_finite_differences(mode):
    """world_twist / body_velocity invert each other, and world_acceleration is d/dt of the world
    twist when the body velocity changes at rate b and the pose moves with it (pin.integrate)."""
    rng = np.random.default_rng(2)
    model = pin.Model()
    joint = pin.JointModelPlanar() if mode == "planar" else pin.JointModelFreeFlyer()
    model.addJoint(0, joint, pin.SE3.Identity(), "body")
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    D = model.nv
    w, b = rng.normal(size=D), rng.normal(size=D)
    R = joint_pose(q, mode).rotation
    twist = world_twist(R, w, mode)
    np.testing.assert_allclose(body_velocity(R, twist, mode), w, atol=1e-14)
    h = 1e-6
    plus = world_twist(joint_pose(pin.integrate(model, q, h * w), mode).rotation, w + h * b, mode)
    minus = world_twist(joint_pose(pin.integrate(model, q, -h * w), mode).rotation, w - h * b,
                        mode)
    np.testing.assert_allclose(world_acceleration(R, w, b, mode), (plus - minus) / (2 * h),
                               atol=1e-8)
