"""The contact layer: point contacts on any link, the hand Jacobian J and the grasp matrix G_O.

Implements eqs. (2)-(4) of the paper for contacts on arbitrary links (fingertips, middle phalanges,
the palm), several per link allowed.

Conventions:
    * Contacts keep their declared order; each contributes d consecutive rows of J and columns of
      G_O (d = 2 planar: x, y; d = 3 spatial: x, y, z), in world-aligned axes.
    * f (Ld,) stacks the forces applied **by the fingers on the object** [N], world axes.
    * J (Ld, M): velocities of the contact points fixed to the finger links, J q' [m/s], from
      Pinocchio frame Jacobians in ``LOCAL_WORLD_ALIGNED`` (linear rows).
      Palm contacts have zero rows.
    * G_O (D, Ld): w_O = G_O f is the wrench on the object about Sigma_O's origin (world axes), and
      G_O^T v_O stacks the velocities of the object's material points at the contacts.
    * A_O = [J, -G_O^T] (Ld, M + D): A_O (q', v_O) = 0 is the no-sliding constraint, eq. (3).
    * tau_c = J^T f (M,) [N m] are the joint torques equivalent to f, eq. (6).
    * Each contact's normal points from the finger into the object (inward); it is fixed to the
      finger link. The tangents complete a right-handed orthonormal frame (spatial: n, t1, t2),
      chosen at q0 and fixed to the link too.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pinocchio as pin

from .exceptions import ContactError, ContactGeometryWarning
from .hand import HandModel
from .rigid_object import RigidObject, cross

DeclarationFrame = Literal["world", "link"]

#: Distance [m] from a box object's surface beyond which a contact point draws a warning.
GEOMETRY_TOL = 2e-3
#: A declared normal may differ from unit length by this much (it is then normalised), so that
#: hand-typed values such as (0.7071, 0.7071) are accepted.
_UNIT_TOL = 1e-4


@dataclass(frozen=True)
class Contact:
    """A point contact, as the user declares it.

    Attributes:
        link: name of the hand link carrying the contact (any link, the palm included).
        point: contact point [m], in world coordinates at the initial configuration
            (``frame="world"``) or in the link's frame (``frame="link"``). 2-vectors in planar mode.
        normal: unit inward normal (from the finger into the object), same frame as ``point``.
        mu: Coulomb friction coefficient, > 0.
        frame: ``"world"`` or ``"link"``.
        name: a label for reports (default ``"C<index>"``).
    """

    link: str
    point: Sequence[float]
    normal: Sequence[float]
    mu: float
    frame: DeclarationFrame = "world"
    name: str | None = None


@dataclass(frozen=True)
class ContactKinematics:
    """The contact layer evaluated at one configuration (all arrays in world axes).

    Attributes:
        J: (Ld, M) hand Jacobian [m/rad or 1].
        G_O: (D, Ld) grasp matrix about Sigma_O [1 and m].
        points: (L, 3) contact points on the finger links [m].
        object_points: (L, 3) the object's material points that were at the contacts initially [m].
        normals: (L, 3) inward unit normals.
        tangents: (L, d - 1, 3) unit tangents, fixed to the finger link like the normal (chosen by
            :func:`tangent_basis` at q0), so friction pyramids and tangential forces are continuous.
    """

    J: np.ndarray
    G_O: np.ndarray
    points: np.ndarray
    object_points: np.ndarray
    normals: np.ndarray
    tangents: np.ndarray

    @property
    def A_O(self) -> np.ndarray:
        """A_O = [J, -G_O^T] (Ld, M + D) of eq. (3)."""
        return np.hstack([self.J, -self.G_O.T])

    def separation(self) -> np.ndarray:
        """(L,) distance between each finger point and its object point [m]
        (0 when the grasp holds)."""
        return np.linalg.norm(self.points - self.object_points, axis=1)


def tangent_basis(normal: np.ndarray, d: int) -> np.ndarray:
    """Unit tangents completing unit normals to right-handed frames.

    Args:
        normal: (3,) or a stack (L, 3) of unit normals.
        d: 2 (planar) or 3 (spatial).
    Returns:
        (d - 1, 3) or (L, d - 1, 3). Planar: t = z x n. Spatial: t1 is the world axis least aligned
        with n, made orthogonal to n; t2 = n x t1.
    """
    n = np.asarray(normal, float)
    if d == 2:
        t = np.stack([-n[..., 1], n[..., 0], np.zeros_like(n[..., 0])], axis=-1)
        return t[..., None, :]
    axis = np.eye(3)[np.argmin(np.abs(n), axis=-1)]
    t1 = axis - n * np.sum(n * axis, axis=-1, keepdims=True)
    t1 = t1 / np.linalg.norm(t1, axis=-1, keepdims=True)
    return np.stack([t1, cross(n, t1)], axis=-2)


def grasp_matrix(r: np.ndarray, d: int) -> np.ndarray:
    """G_O (D, L d) of eq. (2)-(4) for contacts at r = p_C - p_O (L, 3), world axes.

    Column block i is [I; [r_i x]] (planar: [[1, 0], [0, 1], [-r_y, r_x]]).
    """
    L = r.shape[0]
    rx, ry, rz = r[:, 0], r[:, 1], r[:, 2]
    if d == 2:
        G = np.zeros((3, 2 * L))
        G[0, 0::2] = 1.0
        G[1, 1::2] = 1.0
        G[2, 0::2] = -ry
        G[2, 1::2] = rx
        return G
    G = np.zeros((6, 3 * L))
    for k in range(3):
        G[k, k::3] = 1.0
    G[3, 1::3], G[3, 2::3] = -rz, ry
    G[4, 0::3], G[4, 2::3] = rz, -rx
    G[5, 0::3], G[5, 1::3] = -ry, rx
    return G


def grasp_matrix_block(r: np.ndarray, d: int) -> np.ndarray:
    """G_Oij (D, d) of eq. (2) for one contact at r = p_C - p_O (world axes)."""
    return grasp_matrix(np.asarray(r, float).reshape(1, 3), d)


class Grasp:
    """A hand, an object and point contacts declared at an initial configuration.

    The grasp owns a copy of the hand's Pinocchio model with one operational frame per contact
    (``contact_<i>``) at the contact point on its link. Contact points and normals are stored in
    the link's frame, and the object's contact points in Sigma_O, so the contact layer can be
    evaluated at any later configuration.

    Args:
        hand: the hand model (its mode fixes D and d).
        obj: the object, at its initial pose.
        contacts: the contact declarations, in the order of f.
        q0: (nq,) the hand's initial configuration (at which world declarations are read).
    """

    def __init__(self, hand: HandModel, obj: RigidObject, contacts: Sequence[Contact], q0):
        if len(contacts) == 0:
            raise ContactError("a grasp needs at least one contact")
        self.hand = hand
        self.object = obj
        self.q0 = hand.configuration(q0)
        self.mode = hand.mode
        self.model = hand.model.copy()
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, self.q0)
        links, local_points, local_normals, local_tangents, object_points, mus, names, frame_ids = (
            [] for _ in range(8)
        )
        for i, contact in enumerate(contacts):
            if not isinstance(contact, Contact):
                raise ContactError(f"expected a Contact, got {type(contact).__name__}", index=i)
            frame_id = hand.link_frame_id(contact.link)
            link_pose = data.oMf[frame_id]
            point, normal = self._check_declaration(contact, i)
            if contact.frame == "world":
                p_link = link_pose.actInv(point)
                n_link = link_pose.rotation.T @ normal
            else:
                p_link, n_link = point, normal
            p_world = link_pose.act(p_link)
            parent = self.model.frames[frame_id]
            placement = parent.placement * pin.SE3(np.eye(3), p_link)
            frame_ids.append(
                self.model.addFrame(
                    pin.Frame(f"contact_{i}", parent.parentJoint, frame_id, placement,
                              pin.FrameType.OP_FRAME)
                )
            )
            links.append(contact.link)
            local_points.append(p_link)
            local_normals.append(n_link)
            # tangents chosen once, at q0 in the world, then carried by the link
            local_tangents.append(
                tangent_basis(link_pose.rotation @ n_link, self.hand.d) @ link_pose.rotation)
            object_points.append(obj.pose.actInv(p_world))
            mus.append(float(contact.mu))
            names.append(contact.name or f"C{i}")
        self.data = self.model.createData()
        self.links = tuple(links)
        self.names = tuple(names)
        self.mu = np.array(mus)
        self.frame_ids = tuple(frame_ids)
        self.points_in_link = np.array(local_points)
        self.normals_in_link = np.array(local_normals)
        self.tangents_in_link = np.array(local_tangents)  # (L, d - 1, 3)
        self.points_in_object = np.array(object_points)
        self.contacts = tuple(contacts)
        for array in (self.mu, self.points_in_link, self.normals_in_link, self.points_in_object):
            array.setflags(write=False)
        self._check_geometry()

    def _check_geometry(self) -> None:
        """Warn about contacts that look mistyped: an inward normal pointing away from the object's
        centre of gravity (meaningful for convex objects), or (box objects) a point more than
        GEOMETRY_TOL off the box surface."""
        obj = self.object
        kin = self.kinematics(self.q0)
        centre = obj.pose.act(obj.com)
        for i in range(self.L):
            toward = centre - kin.points[i]
            # (a contact on a thin plate has n . toward = 0 up to round-off: not a mistake)
            if kin.normals[i] @ toward < -1e-6 * float(np.linalg.norm(toward)):
                warnings.warn(
                    f"contact {self.names[i]} (index {i}): its inward normal "
                    f"{np.round(kin.normals[i][:self.d], 4).tolist()} points away from the "
                    "object's centre of gravity; normals point from the finger into the object",
                    ContactGeometryWarning, stacklevel=3)
            if obj.size is not None:
                local = self.points_in_object[i] - obj.com  # box centred on G, body axes
                half = obj.size / 2.0
                if self.mode == "planar":
                    local, half = local[:2], half[:2]
                outside = np.maximum(np.abs(local) - half, 0.0)
                distance = (np.linalg.norm(outside) if np.any(outside > 0)
                            else float(np.min(half - np.abs(local))))
                if distance > GEOMETRY_TOL:
                    warnings.warn(
                        f"contact {self.names[i]} (index {i}) is {distance * 1e3:.1f} mm from the "
                        "surface of the box object", ContactGeometryWarning, stacklevel=3)

    def _check_declaration(self, contact: Contact, i: int) -> tuple[np.ndarray, np.ndarray]:
        if contact.frame not in ("world", "link"):
            raise ContactError(f"must be 'world' or 'link', got {contact.frame!r}", index=i,
                               field="frame")
        dims = (2, 3) if self.mode == "planar" else (3,)
        arrays = []
        for label, value in (("point", contact.point), ("normal", contact.normal)):
            a = np.asarray(value, float).reshape(-1)
            if a.size not in dims or not np.all(np.isfinite(a)):
                want = "a finite 2- or 3-vector" if self.mode == "planar" else "a finite 3-vector"
                got = np.ravel(value).tolist()
                raise ContactError(f"must be {want}, got {got}", index=i, field=label)
            arrays.append(np.append(a, 0.0) if a.size == 2 else a)
        point, normal = arrays
        norm = float(np.linalg.norm(normal))
        if norm == 0.0:
            raise ContactError("must be non-zero", index=i, field="normal")
        if abs(norm - 1.0) > _UNIT_TOL:
            shown = normal[:2] if self.mode == "planar" else normal
            raise ContactError(
                f"must be a unit vector (to {_UNIT_TOL:g}), got {shown.tolist()} "
                f"(norm {norm:.9g})", index=i, field="normal",
            )
        if self.mode == "planar" and (point[2] != 0.0 or normal[2] != 0.0):
            raise ContactError("and normal need z = 0 in planar mode", index=i, field="point")
        mu = contact.mu
        if not isinstance(mu, int | float) or not np.isfinite(mu) or mu <= 0.0:
            raise ContactError(f"must be a finite number > 0, got {mu!r}", index=i, field="mu")
        return point, normal / norm

    # ------------------------------------------------------------------ sizes
    @property
    def L(self) -> int:
        """Number of contacts."""
        return len(self.links)

    @property
    def d(self) -> int:
        return self.hand.d

    @property
    def D(self) -> int:
        return self.hand.D

    @property
    def M(self) -> int:
        return self.hand.nv

    @property
    def Ld(self) -> int:
        return self.L * self.d

    # ------------------------------------------------------------------ evaluation
    def kinematics(self, q, object_pose: pin.SE3 | None = None) -> ContactKinematics:
        """Evaluate J, G_O and the contact frames at hand configuration q and object pose.

        Args:
            q: (nq,) hand configuration.
            object_pose: world placement of Sigma_O; defaults to the initial pose.
        """
        q = self.hand.configuration(q)
        pose = self.object.pose if object_pose is None else object_pose
        model, data, d = self.model, self.data, self.d
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        L, M = self.L, self.M
        J = np.empty((L * d, M))
        points = np.empty((L, 3))
        normals = np.empty((L, 3))
        tangents = np.empty((L, d - 1, 3))
        for i, frame_id in enumerate(self.frame_ids):
            oMc = data.oMf[frame_id]
            J[i * d : (i + 1) * d] = pin.getFrameJacobian(
                model, data, frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            ).reshape(6, M)[:d]  # eigenpy returns (6,) when M = 1
            points[i] = oMc.translation
            normals[i] = oMc.rotation @ self.normals_in_link[i]
            tangents[i] = self.tangents_in_link[i] @ oMc.rotation.T
        p_O = pose.translation
        G_O = grasp_matrix(points - p_O, d)
        object_points = self.points_in_object @ pose.rotation.T + p_O
        return ContactKinematics(J, G_O, points, object_points, normals, tangents)

    def Jdot_qdot(self, q, v) -> np.ndarray:
        """J' q' (Ld,): the contact points' classical accelerations at zero joint acceleration
        [m/s^2]."""
        q = self.hand.configuration(q)
        v = np.asarray(v, float)
        pin.forwardKinematics(self.model, self.data, q, v, np.zeros(self.M))
        d = self.d
        out = np.empty(self.Ld)
        for i, frame_id in enumerate(self.frame_ids):
            out[i * d : (i + 1) * d] = pin.getFrameClassicalAcceleration(
                self.model, self.data, frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            ).linear[:d]
        return out

    def contact_table(self) -> list[dict]:
        """The contacts as plain data: link, point and normal in world axes at q0, mu."""
        kin = self.kinematics(self.q0)
        d = self.d
        return [
            {
                "name": self.names[i],
                "link": self.links[i],
                "point": kin.points[i, :d].tolist(),
                "normal": kin.normals[i, :d].tolist(),
                "mu": float(self.mu[i]),
            }
            for i in range(self.L)
        ]

