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

from . import validation
from .exceptions import ConfigurationError, ModelError
from .inertia import check_inertia
from .shapes import Box, Shape
from .spatial import Mode, cross, rotation_about_z, skew, twist_dimension


def _point(value, name: str) -> np.ndarray:
    """A 2- or 3-vector [m] as (3,) (a 2-vector lies in the x-y plane)."""
    v = validation.vector(value, name, (2, 3), bound=validation.MAX_LENGTH,
                          what="a finite 2- or 3-vector [m]")
    return np.append(v, 0.0) if v.size == 2 else v


def _rotation(value) -> np.ndarray:
    """An angle about z [rad] or a 3x3 rotation matrix, as (3, 3)."""
    if value is None:
        return np.eye(3)
    if validation.is_real(value):
        return rotation_about_z(validation.real(value, "rotation", unit="[rad]"))
    R = validation.array(value, "rotation", shapes=[(3, 3), (1,)],
                         what="an angle [rad] or a 3x3 rotation matrix")
    if R.shape == (1,):
        return rotation_about_z(float(R[0]))
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
        raise ConfigurationError("rotation", value, "an angle [rad] or a 3x3 rotation matrix "
                                 "(orthonormal, determinant +1)")
    return R


@dataclass(frozen=True)
class RigidObject:
    """A rigid object, its centre of gravity G and its frame Sigma_O.

    Attributes:
        mass: [kg], > 0.
        inertia: (3, 3) rotational inertia about G in the object's body axes [kg m^2].
        com: (3,) position of G in Sigma_O coordinates, p_G - p_O in body axes [m].
        pose: world placement of Sigma_O at the initial configuration.
        size: (3,) box sides [m] if the object is a box (used for drawing), else ``None``.
        shape: its :class:`~hybrid_grasp.shapes.Shape`, centred on G in the body axes, if known
            (``None`` for an object given by its inertia alone).
    """

    mass: float
    inertia: np.ndarray
    com: np.ndarray
    pose: pin.SE3
    size: np.ndarray | None = field(default=None)
    shape: Shape | None = field(default=None)

    @classmethod
    def create(
        cls,
        mass: float,
        *,
        center_of_gravity,
        inertia=None,
        size=None,
        shape: Shape | None = None,
        rotation=None,
        frame_origin=None,
    ) -> RigidObject:
        """Build an object from world data at the initial configuration.

        Args:
            mass: [kg].
            center_of_gravity: world position of G [m] (2- or 3-vector).
            inertia: (3, 3) inertia about G in body axes [kg m^2]; by default the shape's at
                uniform density.
            size: box sides [m] (2-vector: a thin plate in the x-y plane): short for
                ``shape=Box(size)``.
            shape: the object's :class:`~hybrid_grasp.shapes.Shape`, its centroid at G, its axes
                the body axes.
            rotation: body axes in the world: an angle about z [rad] or a 3x3 rotation matrix.
            frame_origin: world position of Sigma_O's origin [m]; defaults to G.
        """
        mass = validation.real(mass, "mass", positive=True, high=validation.MAX_MASS,
                               unit="[kg]")
        p_G = _point(center_of_gravity, "center_of_gravity")
        p_O = p_G if frame_origin is None else _point(frame_origin, "frame_origin")
        R = _rotation(rotation)
        if size is not None and shape is not None:
            raise ModelError("give size (a box) or shape for the object, not both")
        if size is not None:
            try:
                shape = Box(_point(size, "size"))
            except ConfigurationError as exc:  # named with the value as given
                raise ConfigurationError("size", size, exc.allowed) from None
        if shape is not None and not isinstance(shape, Shape):
            raise ConfigurationError("shape", shape, "a hybrid_grasp.shapes.Shape")
        if inertia is None and shape is None:
            raise ModelError("give the object's inertia, its size (a box) or its shape")
        I = shape.inertia(mass) if inertia is None else validation.array(
            inertia, "inertia", shape=(3, 3), bound=validation.MAX_MASS,
            what="a 3x3 matrix [kg m^2]")
        check_inertia("object", mass, I)
        I = 0.5 * (I + I.T)
        I.setflags(write=False)
        com = R.T @ (p_G - p_O)
        com.setflags(write=False)
        box = np.array(shape.size) if isinstance(shape, Box) else None
        if box is not None:
            box.setflags(write=False)
        return cls(mass, I, com, pin.SE3(R, p_O), box, shape)

    # ------------------------------------------------------------------ Pinocchio
    def spatial_inertia(self) -> pin.Inertia:
        """The object's spatial inertia expressed in Sigma_O (for a Pinocchio body at Sigma_O)."""
        return pin.Inertia(self.mass, self.com, self.inertia)

    @property
    def shape_frame(self) -> pin.SE3:
        """The placement of the shape's frame (at G, in the body axes) in Sigma_O."""
        return pin.SE3(np.eye(3), np.array(self.com))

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
        return self.inertia_terms(pose.rotation, np.zeros(twist_dimension(mode)), np.zeros(3),
                                  mode)[0]

    def h_Or(self, pose: pin.SE3, v_O: np.ndarray, gravity: np.ndarray, mode: Mode) -> np.ndarray:
        """h_Or = D_GO^T (M_r D_GO' v_O + h_r) (D,) of eq. (13) [N, N m]."""
        return self.inertia_terms(pose.rotation, v_O, gravity, mode)[1]

    def inertia_terms(self, rotation: np.ndarray, v_O: np.ndarray, gravity: np.ndarray,
                      mode: Mode) -> tuple[np.ndarray, np.ndarray]:
        """M_Or (D, D) and h_Or (D,) of eq. (13) at Sigma_O's orientation ``rotation`` (3, 3).

        In closed form, with r = p_G - p_O in world axes and omega the angular velocity:
        M_Or = D_GO^T M_r D_GO = [[m I, -m [r x]], [m [r x], I_G - m [r x]^2]] (planar:
        [[m, 0, -m r_y], [0, m, m r_x], [-m r_y, m r_x, I_zz + m |r|^2]]), and
        h_Or = D_GO^T (M_r D_GO' v_O + h_r): D_GO' v_O is the centripetal acceleration of G
        relative to Sigma_O's origin, omega x (omega x r) (planar: -omega^2 r), so h_Or is the
        force f = m (omega x (omega x r) - g) and the moment r x f + omega x I_G omega about
        Sigma_O's origin (planar: no gyroscopic term).
        """
        m = self.mass
        r = rotation @ self.com
        if mode == "planar":  # a rotation about z keeps I_zz; scalars as Python floats
            rx, ry = r[:2].tolist()
            w, gx, gy = float(v_O[2]), float(gravity[0]), float(gravity[1])
            fx, fy = m * (-w * w * rx - gx), m * (-w * w * ry - gy)
            M = np.array([[m, 0.0, -m * ry], [0.0, m, m * rx],
                          [-m * ry, m * rx, float(self.inertia[2, 2]) + m * (rx * rx + ry * ry)]])
            return M, np.array([fx, fy, rx * fy - ry * fx])
        I_world = rotation @ self.inertia @ rotation.T
        S = skew(r)
        M = np.empty((6, 6))
        M[:3, :3] = m * np.eye(3)
        M[:3, 3:] = -m * S
        M[3:, :3] = m * S
        M[3:, 3:] = I_world - m * (S @ S)
        omega = v_O[3:]
        force = m * (cross(omega, cross(omega, r)) - gravity)
        return M, np.concatenate([force, cross(r, force) + cross(omega, I_world @ omega)])
