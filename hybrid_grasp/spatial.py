"""Rigid-body algebra used across the library: cross products, planar poses, pose errors, twists.

Conventions:
    * A pose is a ``pin.SE3``: the world placement of a frame (rotation R, translation p).
    * A planar pose is an SE(3) whose rotation is about world z; its height z is kept (planar
      objects need not lie at z = 0). Its coordinates are (x [m], y [m], theta [rad]).
    * A twist v (D,) is world-aligned: the velocity of the frame's origin [m/s], then the angular
      velocity [rad/s]; planar: (v_x, v_y, omega_z), D = 3; spatial: D = 6. Pinocchio's joint
      velocities of a planar or free-flyer joint are expressed in the body frame instead
      (:func:`body_velocity`, :func:`world_twist` convert).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import pinocchio as pin

Mode = Literal["planar", "spatial"]
MODES: tuple[Mode, ...] = ("planar", "spatial")


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors or stacks of them (..., 3); several times faster than np.cross here."""
    a1, a2, a3 = a[..., 0], a[..., 1], a[..., 2]
    b1, b2, b3 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1], axis=-1)


def skew(a: np.ndarray) -> np.ndarray:
    """[a x] (3, 3): the matrix with [a x] b = a x b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def rotation_about_z(theta: float) -> np.ndarray:
    """The rotation (3, 3) by theta [rad] about world z."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def is_planar_rotation(R: np.ndarray, tol: float = 1e-12) -> bool:
    """Whether a rotation (3, 3) is about world z."""
    return abs(R[2, 2] - 1.0) <= tol and float(np.abs(R[2, :2]).max()) <= tol


def planar_angle(pose: pin.SE3) -> float:
    """Rotation angle about z [rad] of a planar pose, in (-pi, pi]."""
    R = pose.rotation
    return math.atan2(R[1, 0], R[0, 0])


def planar_pose(x: float, y: float, theta: float, z: float = 0.0) -> pin.SE3:
    """The planar pose with coordinates (x, y, theta) [m, m, rad] at height z [m]."""
    return pin.SE3(rotation_about_z(theta), np.array([x, y, z], float))


def planar_coordinates(pose: pin.SE3) -> np.ndarray:
    """(x, y, theta) (3,) [m, m, rad] of a planar pose (its height is not included)."""
    return np.array([pose.translation[0], pose.translation[1], planar_angle(pose)])


def pose_error(desired: pin.SE3, actual: pin.SE3, mode: Mode) -> np.ndarray:
    """Pose error (D,) world-aligned: (p_d - p, log3(R_d R^T)) (planar: (dx, dy, dtheta))."""
    dp = desired.translation - actual.translation
    relative = desired.rotation @ actual.rotation.T
    if mode == "planar":
        return np.array([dp[0], dp[1], math.atan2(relative[1, 0], relative[0, 0])])
    return np.concatenate([dp, pin.log3(relative)])


def pose_coordinates(pose: pin.SE3, mode: Mode) -> np.ndarray:
    """Coordinates (D,) of a pose: (x, y, theta) planar, (p, log3(R)) spatial [m, rad]."""
    if mode == "planar":
        return planar_coordinates(pose)
    return np.concatenate([pose.translation, pin.log3(pose.rotation)])


def twist_dimension(mode: Mode) -> int:
    """D: 3 (planar) or 6 (spatial)."""
    return 3 if mode == "planar" else 6


def world_twist(rotation: np.ndarray, body_velocity: np.ndarray, mode: Mode) -> np.ndarray:
    """World-aligned twist (D,) from a planar / free-flyer joint's body-frame velocity (D,)."""
    w = body_velocity
    if mode == "planar":
        c, s = rotation[0, 0], rotation[1, 0]
        return np.array([c * w[0] - s * w[1], s * w[0] + c * w[1], w[2]])
    return np.concatenate([rotation @ w[:3], rotation @ w[3:]])


def body_velocity(rotation: np.ndarray, twist: np.ndarray, mode: Mode) -> np.ndarray:
    """Inverse of :func:`world_twist`: the body-frame joint velocity (D,) of a world twist."""
    if mode == "planar":  # rotate (v_x, v_y) by -theta
        c, s = float(rotation[0, 0]), float(rotation[1, 0])
        vx, vy, w = twist.tolist()
        return np.array([c * vx + s * vy, -s * vx + c * vy, w])
    return np.concatenate([rotation.T @ twist[:3], rotation.T @ twist[3:]])


def world_acceleration(rotation: np.ndarray, body_velocity: np.ndarray,
                       body_acceleration: np.ndarray, mode: Mode) -> np.ndarray:
    """v' (D,): time derivative of the world-aligned twist, from a planar / free-flyer joint's
    body-frame velocity w and its derivative w' (both (D,)).

    The origin's velocity is R w_lin, so its derivative is R (w_lin' + w_ang x w_lin)."""
    w, b = body_velocity, body_acceleration
    if mode == "planar":
        lin = np.array([b[0] - w[2] * w[1], b[1] + w[2] * w[0]])
        return np.array([*(rotation[:2, :2] @ lin), b[2]])
    return np.concatenate([rotation @ (b[:3] + cross(w[3:], w[:3])), rotation @ b[3:]])


def joint_configuration(pose: pin.SE3, mode: Mode) -> np.ndarray:
    """The configuration of a free body's joint for a world pose: planar (x, y, cos, sin) of a
    ``JointModelPlanar`` (its height is the joint's placement), spatial Pinocchio XYZQUAT (7,)."""
    if mode == "planar":  # (cos, sin) of a rotation about z are its first column's x and y
        R, p = pose.rotation, pose.translation
        return np.array([p[0], p[1], R[0, 0], R[1, 0]])
    return pin.SE3ToXYZQUAT(pose)


def joint_pose(q_joint: np.ndarray, mode: Mode, height: float = 0.0) -> pin.SE3:
    """Inverse of :func:`joint_configuration` (planar: at height ``height`` [m])."""
    if mode == "planar":
        c, s = q_joint[2], q_joint[3]
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return pin.SE3(R, np.array([q_joint[0], q_joint[1], height]))
    return pin.XYZQUATToSE3(q_joint)
