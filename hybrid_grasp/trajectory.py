"""Desired object motions: trajectories of Sigma_O for the controller (Sec. VI) to follow.

A desired motion is a trajectory of Sigma_O: pose T_d(t), twist v_d(t) and acceleration v_d'(t),
world-aligned (velocity of Sigma_O's origin, angular velocity), as in
:mod:`hybrid_grasp.rigid_object`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

from . import validation
from .exceptions import ConfigurationError
from .spatial import Mode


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
        duration = validation.duration(self.duration, "duration")
        axis = validation.vector(self.axis, "axis", 3, what="a unit 3-vector")
        if abs(float(np.linalg.norm(axis)) - 1.0) > 1e-4:
            raise ConfigurationError("axis", self.axis, "a unit 3-vector (to 1e-4)")
        object.__setattr__(self, "duration", duration)
        object.__setattr__(self, "axis", tuple((axis / np.linalg.norm(axis)).tolist()))
        for name in ("start_angle_deg", "end_angle_deg"):
            object.__setattr__(self, name, validation.real(getattr(self, name), name,
                                                           unit="[deg]"))
        for name in ("start_translation", "end_translation"):
            value = validation.vector(getattr(self, name), name, 3, bound=validation.MAX_LENGTH,
                                      what="a finite 3-vector [m]")
            object.__setattr__(self, name, tuple(value.tolist()))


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

    def __post_init__(self):
        st = self.settings
        a0, a1 = math.radians(st.start_angle_deg), math.radians(st.end_angle_deg)
        p0, p1 = np.array(st.start_translation), np.array(st.end_translation)
        # the law's constants: axis, angle at s = 0 and its span, the origin at s = 0 and the
        # translation's span (world axes), the initial rotation
        object.__setattr__(self, "_law", (np.array(st.axis), a0, a1 - a0,
                                          self.initial_pose.translation + p0, p1 - p0,
                                          self.initial_pose.rotation))

    def at(self, t: float) -> DesiredState:
        """The desired pose, twist and acceleration of Sigma_O at time t [s]."""
        T = self.settings.duration
        axis, a0, da, start, dp, R0 = self._law
        sigma, dsigma, ddsigma = quintic(t / T)
        speed, acceleration = dsigma / T, ddsigma / (T * T)  # ds/dt [1/s], d2s/dt2 [1/s^2]
        pose = pin.SE3(pin.exp3(axis * (a0 + da * sigma)) @ R0, start + dp * sigma)
        if self.mode == "planar":
            (dx, dy, _), z = dp.tolist(), float(axis[2])
            twist = np.array([dx * speed, dy * speed, da * speed * z])
            acc = np.array([dx * acceleration, dy * acceleration, da * acceleration * z])
        else:
            twist = np.concatenate([dp * speed, (da * speed) * axis])
            acc = np.concatenate([dp * acceleration, (da * acceleration) * axis])
        return DesiredState(pose, twist, acc)
