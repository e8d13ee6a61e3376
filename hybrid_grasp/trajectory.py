"""Desired object motions, pose errors, and the hand configurations that follow a motion.

A desired motion is a trajectory of Sigma_O: pose T_d(t), twist v_d(t) and acceleration v_d'(t),
world-aligned (velocity of Sigma_O's origin, angular velocity), as in
:mod:`hybrid_grasp.rigid_object`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

from .contacts import Grasp
from .exceptions import ConfigurationError, UnreachablePose
from .hand import Mode


def quintic(s: float) -> tuple[float, float, float]:
    """The time law 10 s^3 - 15 s^4 + 6 s^5 on [0, 1] and its first two derivatives in s
    (held outside)."""
    if s <= 0.0:
        return 0.0, 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0, 0.0
    return (
        s**3 * (10.0 - 15.0 * s + 6.0 * s * s),
        30.0 * s * s * (1.0 - s) ** 2,
        60.0 * s * (1.0 - s) * (1.0 - 2.0 * s),
    )


@dataclass(frozen=True)
class MotionSettings:
    """Desired motion of Sigma_O: a quintic displacement about and along world axes through Sigma_O.

    The desired pose at time t is the initial pose of Sigma_O rotated by angle(t) about ``axis``
    (through Sigma_O's origin) then translated by translation(t); both go from their ``start`` to
    their ``end`` values with the quintic time law 10 s^3 - 15 s^4 + 6 s^5, s = t / duration, and
    hold the end value afterwards.
    """

    duration: float = 1.0
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    start_angle_deg: float = 0.0
    end_angle_deg: float = 0.0
    start_translation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    end_translation: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise ConfigurationError("motion.duration", self.duration, "a finite number > 0 [s]")
        axis = np.asarray(self.axis, float)
        if axis.shape != (3,) or abs(float(np.linalg.norm(axis)) - 1.0) > 1e-4:
            raise ConfigurationError("motion.axis", self.axis, "a unit 3-vector (to 1e-4)")
        object.__setattr__(self, "axis", tuple((axis / np.linalg.norm(axis)).tolist()))
        for name in ("start_angle_deg", "end_angle_deg", "start_translation", "end_translation"):
            value = np.asarray(getattr(self, name), float)
            if not np.all(np.isfinite(value)) or value.size not in (1, 3):
                raise ConfigurationError(f"motion.{name}", getattr(self, name),
                                         "finite (an angle [deg] or a 3-vector [m])")


@dataclass(frozen=True)
class DesiredState:
    """Desired pose, twist (D,) and acceleration (D,) of Sigma_O at one instant (world-aligned)."""

    pose: pin.SE3
    twist: np.ndarray
    acceleration: np.ndarray


class Motion(Protocol):
    """What the controller needs of a desired motion: any trajectory of Sigma_O.

    ``at(t)`` returns the desired pose, twist (D,) and acceleration (D,) of Sigma_O at time t [s]
    (world-aligned, see the module docstring); ``duration`` [s] is the span over which it is checked
    against the SAFC and designed offline.
    """

    @property
    def duration(self) -> float: ...

    def at(self, t: float) -> DesiredState: ...


@dataclass(frozen=True)
class DesiredMotion:
    """A quintic displacement of Sigma_O from its initial pose (see :class:`MotionSettings`).

    pose(t): rotate the initial pose by angle(t) about ``axis`` through Sigma_O's origin, then
    translate it by translation(t); both interpolate start -> end with :func:`quintic`.
    """

    initial_pose: pin.SE3
    settings: MotionSettings
    mode: Mode

    @property
    def duration(self) -> float:
        """Length of the motion [s] (it holds its end pose afterwards)."""
        return self.settings.duration

    def at(self, t: float) -> DesiredState:
        st = self.settings
        T = st.duration
        sigma, dsigma, ddsigma = quintic(t / T)
        axis = np.array(st.axis)
        a0, a1 = np.radians(st.start_angle_deg), np.radians(st.end_angle_deg)
        p0, p1 = np.array(st.start_translation), np.array(st.end_translation)
        angle = a0 + (a1 - a0) * sigma
        rate = (a1 - a0) * dsigma / T
        angular_acc = (a1 - a0) * ddsigma / T**2
        shift = p0 + (p1 - p0) * sigma
        pose = pin.SE3(pin.exp3(axis * angle) @ self.initial_pose.rotation,
                       self.initial_pose.translation + shift)
        linear_v = (p1 - p0) * dsigma / T
        linear_a = (p1 - p0) * ddsigma / T**2
        if self.mode == "planar":
            twist = np.array([linear_v[0], linear_v[1], rate * axis[2]])
            acc = np.array([linear_a[0], linear_a[1], angular_acc * axis[2]])
        else:
            twist = np.concatenate([linear_v, rate * axis])
            acc = np.concatenate([linear_a, angular_acc * axis])
        return DesiredState(pose, twist, acc)


def planar_angle(pose: pin.SE3) -> float:
    """Rotation angle about z [rad] of a planar pose."""
    return float(np.arctan2(pose.rotation[1, 0], pose.rotation[0, 0]))


def pose_error(desired: pin.SE3, actual: pin.SE3, mode: Mode) -> np.ndarray:
    """Pose error (D,) of Sigma_O, world-aligned: (p_d - p, log3(R_d R^T))
    (planar: (dx, dy, dtheta))."""
    dp = desired.translation - actual.translation
    if mode == "planar":
        dtheta = planar_angle(pin.SE3(desired.rotation @ actual.rotation.T, np.zeros(3)))
        return np.array([dp[0], dp[1], dtheta])
    return np.concatenate([dp, pin.log3(desired.rotation @ actual.rotation.T)])


def pose_coordinates(pose: pin.SE3, mode: Mode) -> np.ndarray:
    """Coordinates (D,) of a pose: (x, y, theta) planar, (p, log3(R)) spatial [m, rad]."""
    if mode == "planar":
        return np.array([pose.translation[0], pose.translation[1], planar_angle(pose)])
    return np.concatenate([pose.translation, pin.log3(pose.rotation)])


def solve_hand_configuration(grasp: Grasp, q_guess: np.ndarray, object_pose: pin.SE3, *,
                             tol: float = 1e-13, max_iter: int = 50) -> np.ndarray:
    """Hand configuration (nq,) that keeps every contact at the object's material point.

    Gauss-Newton on the stacked separations p_finger(q) - p_object(pose) (Ld,) with the hand
    Jacobian, from ``q_guess``. Raises when the object pose cannot be reached.
    """
    q = grasp.hand.configuration(q_guess)
    d = grasp.d
    separation = np.inf
    for _ in range(max(1, max_iter)):
        kin = grasp.kinematics(q, object_pose)
        residual = (kin.points - kin.object_points)[:, :d].reshape(-1)
        separation = float(np.linalg.norm(residual, np.inf))
        if separation <= tol:
            return q
        step = np.linalg.lstsq(kin.J, -residual, rcond=None)[0]
        q = pin.integrate(grasp.hand.model, q, step)
    raise UnreachablePose(separation, max_iter)
