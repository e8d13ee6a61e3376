"""The grasped object: a rigid body with its frames Sigma_O and Sigma_G, eqs. (1), (11) and (13).

Conventions (planar and spatial alike):
    * The object pose is the world placement of Sigma_O, a ``pin.SE3`` (planar: a rotation about z
      and a translation in the x-y plane). Sigma_O's axes are the object's body axes.
    * v_O (D,) is the twist of Sigma_O in world-aligned axes: the velocity of Sigma_O's origin
      [m/s] then the angular velocity [rad/s] (planar: (v_x, v_y, omega_z)).
    * w_O (D,) is the resultant force [N] and moment about Sigma_O's origin [N m], world axes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .exceptions import ModelError, ShapeError
from .hand import Mode, check_inertia


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors or stacks of them (..., 3); several times faster than np.cross here."""
    a1, a2, a3 = a[..., 0], a[..., 1], a[..., 2]
    b1, b2, b3 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1], axis=-1)


def skew(a: np.ndarray) -> np.ndarray:
    """[a x] (3, 3): the matrix with [a x] b = a x b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _vec3(value, name: str) -> np.ndarray:
    v = np.asarray(value, float).reshape(-1)
    if v.shape == (2,):
        v = np.append(v, 0.0)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ShapeError(f"{name} must be a finite 2- or 3-vector [m], got {value!r}")
    return v


def _rotation(value) -> np.ndarray:
    if value is None:
        return np.eye(3)
    R = np.asarray(value, float)
    if R.shape == () or R.shape == (1,):
        return pin.utils.rotate("z", float(R.reshape(-1)[0]))
    if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
        raise ShapeError(f"rotation must be an angle [rad] or a 3x3 rotation matrix, got {value!r}")
    return R


def box_inertia(mass: float, size) -> np.ndarray:
    """Rotational inertia (3, 3) [kg m^2] of a uniform box of sides ``size`` [m] about its centre.

    A 2-vector ``(width, height)`` is a thin plate in the x-y plane.
    """
    a, b, c = _vec3(size, "size")
    if min(a, b) <= 0 or c < 0:
        raise ModelError(f"box sides must be positive, got {size!r}")
    return mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])


@dataclass(frozen=True)
class RigidObject:
    """A rigid object, its centre of gravity G and its frame Sigma_O.

    Attributes:
        mass: [kg], > 0.
        inertia: (3, 3) rotational inertia about G in the object's body axes [kg m^2].
        com: (3,) position of G in Sigma_O coordinates, p_G - p_O in body axes [m].
        pose: world placement of Sigma_O at the initial configuration.
        size: (3,) box sides [m] if the object is a box (used for drawing), else ``None``.
    """

    mass: float
    inertia: np.ndarray
    com: np.ndarray
    pose: pin.SE3
    size: np.ndarray | None = field(default=None)

    @classmethod
    def create(
        cls,
        mass: float,
        *,
        center_of_gravity,
        inertia=None,
        size=None,
        rotation=None,
        frame_origin=None,
    ) -> RigidObject:
        """Build an object from world data at the initial configuration.

        Args:
            mass: [kg].
            center_of_gravity: world position of G [m] (2- or 3-vector).
            inertia: (3, 3) inertia about G in body axes [kg m^2];
                or give ``size`` for a uniform box.
            size: box sides [m] (2-vector: a thin plate in the x-y plane).
            rotation: body axes in the world: an angle about z [rad] or a 3x3 rotation matrix.
            frame_origin: world position of Sigma_O's origin [m]; defaults to G.
        """
        mass = float(mass)
        p_G = _vec3(center_of_gravity, "center_of_gravity")
        p_O = p_G if frame_origin is None else _vec3(frame_origin, "frame_origin")
        R = _rotation(rotation)
        if (inertia is None) == (size is None):
            raise ModelError("give exactly one of inertia and size for the object")
        if not np.isfinite(mass) or mass <= 0.0:
            raise ModelError(f"object: mass must be > 0 kg, got {mass}", element="object")
        I = box_inertia(mass, size) if inertia is None else np.asarray(inertia, float)
        if I.shape != (3, 3):
            raise ShapeError(f"object inertia must be 3x3, got shape {I.shape}")
        check_inertia("object", mass, I)
        I = 0.5 * (I + I.T)
        I.setflags(write=False)
        com = R.T @ (p_G - p_O)
        com.setflags(write=False)
        box = None if size is None else _vec3(size, "size")
        if box is not None:
            box.setflags(write=False)
        return cls(mass, I, com, pin.SE3(R, p_O), box)

    # ------------------------------------------------------------------ Pinocchio
    def spatial_inertia(self) -> pin.Inertia:
        """The object's spatial inertia expressed in Sigma_O (for a Pinocchio body at Sigma_O)."""
        return pin.Inertia(self.mass, self.com, self.inertia)

    # ------------------------------------------------------------------ eq. (1), (11), (13)
    def com_offset(self, pose: pin.SE3) -> np.ndarray:
        """p_G - p_O in world axes (3,) [m] at the given pose of Sigma_O."""
        return pose.rotation @ self.com

    def D_GO(self, pose: pin.SE3, mode: Mode) -> np.ndarray:
        """D_GO (D, D) of eq. (1): v_G = D_GO v_O."""
        r = self.com_offset(pose)
        if mode == "planar":
            return np.array([[1.0, 0.0, -r[1]], [0.0, 1.0, r[0]], [0.0, 0.0, 1.0]])
        D = np.eye(6)
        D[:3, 3:] = -skew(r)
        return D

    def M_r(self, pose: pin.SE3, mode: Mode) -> np.ndarray:
        """M_r (D, D) of eq. (11): diag(m I, I_G) with I_G in world axes [kg, kg m^2]."""
        I_world = pose.rotation @ self.inertia @ pose.rotation.T
        if mode == "planar":
            return np.diag([self.mass, self.mass, I_world[2, 2]])
        M = np.zeros((6, 6))
        M[:3, :3] = self.mass * np.eye(3)
        M[3:, 3:] = I_world
        return M

    def h_r(self, pose: pin.SE3, omega: np.ndarray, gravity: np.ndarray, mode: Mode) -> np.ndarray:
        """h_r (D,) of eq. (11) at G: (-m g, omega x I_G omega) [N, N m]
        (planar: no gyroscopic term)."""
        if mode == "planar":
            return np.array([-self.mass * gravity[0], -self.mass * gravity[1], 0.0])
        I_world = pose.rotation @ self.inertia @ pose.rotation.T
        return np.concatenate([-self.mass * gravity, cross(omega, I_world @ omega)])

    def M_Or(self, pose: pin.SE3, mode: Mode) -> np.ndarray:
        """M_Or = D_GO^T M_r D_GO (D, D) of eq. (13): the inertia about Sigma_O's origin."""
        D = self.D_GO(pose, mode)
        return D.T @ self.M_r(pose, mode) @ D

    def h_Or(self, pose: pin.SE3, v_O: np.ndarray, gravity: np.ndarray, mode: Mode) -> np.ndarray:
        """h_Or = D_GO^T (M_r D_GO' v_O + h_r) (D,) of eq. (13) [N, N m].

        D_GO' v_O is the centripetal acceleration of G relative to Sigma_O's origin,
        omega x (omega x r_G) (planar: -omega^2 r_G), padded with zeros for the angular rows.
        """
        r = self.com_offset(pose)
        D = self.D_GO(pose, mode)
        if mode == "planar":
            w = v_O[2]
            centripetal = np.array([-w * w * r[0], -w * w * r[1], 0.0])
            omega = np.array([0.0, 0.0, w])
        else:
            omega = v_O[3:]
            centripetal = np.concatenate([cross(omega, cross(omega, r)), np.zeros(3)])
        return D.T @ (self.M_r(pose, mode) @ centripetal + self.h_r(pose, omega, gravity, mode))
