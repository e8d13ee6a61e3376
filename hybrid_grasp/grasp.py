"""The grasp: hand, object and contacts as one Pinocchio model and one data, updated once per state.

A :class:`Grasp` owns **one** Pinocchio model: the hand, the object as a free body on its own
joint (``JointModelPlanar`` in planar mode, ``JointModelFreeFlyer`` in spatial mode; its frame is
Sigma_O), and one operational frame ``contact_<i>`` per contact at the contact point on its link.
The simulator integrates this same model. :meth:`Grasp.state` runs Pinocchio's passes once at a
state (hand q, q', object pose, object twist) and returns a :class:`GraspState` from which every
term of the paper is read, as pink's and mink's ``Configuration`` do for their tasks:

* J (Ld, M) of eq. (2)-(4): contact-point velocities fixed to the links, from Pinocchio frame
  Jacobians in ``LOCAL_WORLD_ALIGNED`` (linear rows); palm contacts have zero rows;
* G_O (D, Ld) about Sigma_O (:func:`~hybrid_grasp.contacts.grasp_matrix`), A_O = [J, -G_O^T];
* the contact frames (points, inward normals, tangents) and the object's material points;
* M_q (M, M) and h_q (M,) of eq. (12), from ``computeAllTerms`` on the whole model (the object's
  branch does not couple with the hand's, so the hand's block is the paper's M_q);
* M_Or (D, D) and h_Or (D,) of eq. (13) (:class:`~hybrid_grasp.rigid_object.RigidObject`);
* J' q' (Ld,) (Pinocchio's classical accelerations of the contact frames at zero joint
  acceleration) and the constraint term c = J' q' - (G_O^T)' v_O of the differentiated eq. (3).

State layout of the whole model: q = (hand q (nq_hand,), object joint q), v = (hand q' (M,),
object joint velocity (D,) in the body frame); :meth:`Grasp.configuration`,
:meth:`Grasp.velocity` and :meth:`Grasp.split` convert. Planar objects keep their height z (the
object joint's placement).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from . import validation
from .contacts import Contact, grasp_matrix, tangent_basis
from .exceptions import (
    ContactError,
    ContactGeometryWarning,
    LinkNotFound,
    ModelError,
    ShapeError,
)
from .hand import HandModel
from .rigid_object import RigidObject
from .spatial import (
    body_velocity,
    cross,
    is_planar_rotation,
    joint_configuration,
    joint_pose,
    world_twist,
)

#: Distance [m] from a box object's surface beyond which a contact point draws a warning.
GEOMETRY_TOL = 2e-3
#: Name of the object's joint and body frame in the grasp's model.
OBJECT_NAME = "object"


@dataclass(frozen=True, eq=False)
class GraspState:
    """Everything the paper reads at one state of a grasp (world-aligned axes, SI units).

    Built by :meth:`Grasp.state`; arrays are read-only.

    Attributes:
        q: (nq_hand,) hand configuration.
        v: (M,) joint velocities [rad/s or m/s] (``None`` for a kinematic state).
        object_pose: world placement of Sigma_O.
        object_twist: v_O (D,) [m/s, rad/s] (``None`` for a kinematic state).
        J: (Ld, M) hand Jacobian [m/rad or 1].
        G_O: (D, Ld) grasp matrix [1 and m].
        points: (L, 3) contact points on the finger links [m].
        object_points: (L, 3) the object's material points that were at the contacts initially [m].
        normals: (L, 3) inward unit normals.
        tangents: (L, d - 1, 3) unit tangents.
        Jdot_qdot: (Ld,) J' q' [m/s^2] (``None`` for a kinematic state, as the fields below).
        c: (Ld,) J' q' - (G_O^T)' v_O [m/s^2].
        M_q: (M, M) [kg m^2].
        h_q: (M,) [N m].
        M_Or: (D, D) [kg, kg m, kg m^2].
        h_Or: (D,) [N, N m].
    """

    q: np.ndarray
    v: np.ndarray | None
    object_pose: pin.SE3
    object_twist: np.ndarray | None
    J: np.ndarray
    G_O: np.ndarray
    points: np.ndarray
    object_points: np.ndarray
    normals: np.ndarray
    tangents: np.ndarray
    Jdot_qdot: np.ndarray | None = None
    c: np.ndarray | None = None
    M_q: np.ndarray | None = None
    h_q: np.ndarray | None = None
    M_Or: np.ndarray | None = None
    h_Or: np.ndarray | None = None

    @property
    def A_O(self) -> np.ndarray:
        """A_O = [J, -G_O^T] (Ld, M + D) of eq. (3)."""
        return np.hstack([self.J, -self.G_O.T])

    @property
    def has_dynamics(self) -> bool:
        """Whether the state was updated with velocities (M_q, h_q, c, ... available)."""
        return self.M_q is not None

    def separation(self) -> np.ndarray:
        """(L,) distance between each finger point and its object point [m] (0 on the grasp)."""
        return np.linalg.norm(self.points - self.object_points, axis=1)


class Grasp:
    """A hand, an object and point contacts declared at an initial configuration.

    Contact points are stored in their link's frame, the object's contact points in Sigma_O, and
    each normal and its tangents in the axes of the body they are fixed to (the link, or the
    object for ``normal_on = "object"``), so the grasp can be evaluated at any later state
    (:meth:`state`).

    Args:
        hand: the hand model (its mode fixes D and d, its gravity the model's).
        obj: the object, at its initial pose (planar mode: rotated about z only).
        contacts: the contact declarations, in the order of f.
        q0: (nq_hand,) the hand's initial configuration (at which world declarations are read).

    Attributes:
        model: the one Pinocchio model (hand + object joint + contact frames); do not modify.
        data: its data, updated by :meth:`state`.
        object_joint: index of the object's joint in ``model``.
        frame_ids: (L,) indices of the contact frames.
        q0: (nq_hand,) initial hand configuration.
        object_pose0: initial pose of Sigma_O.
        L: number of contacts.
        d: dimension of a contact force, 2 (planar) or 3 (spatial).
        D: dimension of an object twist or wrench, 3 or 6.
        M: number of hand joint velocities.
        Ld: number of contact-force components, L d.
        nq: size of the whole model's configuration (hand, then the object's joint).
        nv: size of the whole model's velocity, M + D.
        points_in_link: (L, 3) contact points in their link's frame [m].
        points_in_object: (L, 3) the object's material points at the contacts, in Sigma_O [m].
        normal_on: (L,) ``"link"`` or ``"object"`` per contact; ``normal_on_object`` the same as
            a boolean array.
        normals_local: (L, 3) unit normals in the axes of the body each is fixed to.
        tangents_local: (L, d - 1, 3) unit tangents in the same axes.
    """

    def __init__(self, hand: HandModel, obj: RigidObject, contacts: Sequence[Contact], q0):
        if not isinstance(hand, HandModel):
            raise ModelError(f"hand must be a HandModel, got {type(hand).__name__}")
        if not isinstance(obj, RigidObject):
            raise ModelError(f"obj must be a RigidObject, got {type(obj).__name__}")
        contacts = tuple(contacts)
        if len(contacts) == 0:
            raise ContactError("a grasp needs at least one contact")
        self.hand = hand
        self.object = obj
        self.mode = hand.mode
        self.q0 = hand.configuration(q0)
        self.object_pose0 = obj.pose.copy()
        self.d, self.D, self.M = hand.d, hand.D, hand.nv
        self._build_model()
        self._declare_contacts(contacts)
        self.L = len(self.links)
        self.Ld = self.L * self.d
        self._any_on_object = bool(self.normal_on_object.any())
        self.nq, self.nv = self.model.nq, self.model.nv
        self._check_geometry()

    # ------------------------------------------------------------------ construction
    def _build_model(self) -> None:
        hand, obj = self.hand, self.object
        model = hand.model.copy()
        pose = obj.pose
        if self.mode == "planar":
            if not is_planar_rotation(pose.rotation):
                raise ModelError("planar mode needs the object's rotation to be about z",
                                 element=OBJECT_NAME)
            self.object_height = float(pose.translation[2])
            joint = pin.JointModelPlanar()
            placement = pin.SE3(np.eye(3), np.array([0.0, 0.0, self.object_height]))
        else:
            self.object_height = 0.0
            joint = pin.JointModelFreeFlyer()
            placement = pin.SE3.Identity()
        self.object_joint = model.addJoint(0, joint, placement, OBJECT_NAME)
        model.appendBodyToJoint(self.object_joint, obj.spatial_inertia(), pin.SE3.Identity())
        joint_frame = model.addJointFrame(self.object_joint)
        model.addBodyFrame(OBJECT_NAME, self.object_joint, pin.SE3.Identity(), joint_frame)
        model.gravity.linear = np.array(hand.gravity, float)
        self.model = model

    def _declare_contacts(self, contacts: tuple[Contact, ...]) -> None:
        model, hand = self.model, self.hand
        data = model.createData()
        pin.framesForwardKinematics(model, data, self.configuration(self.q0, self.object_pose0))
        links, points, normals, tangents, object_points, mus, names, frame_ids, on_object = (
            [] for _ in range(9))
        for i, contact in enumerate(contacts):
            if not isinstance(contact, Contact):
                raise ContactError(f"expected a Contact, got {type(contact).__name__}", index=i)
            name = contact.name or f"C{i}"
            if name in names:
                raise ContactError(f"must be unique, {name!r} is used twice", index=i,
                                   field="name", name=name)
            try:
                frame_id = hand.link_frame_id(contact.link)
            except LinkNotFound as exc:
                raise ContactError(f"{contact.link!r} is not in the hand; its links are: "
                                   f"{', '.join(exc.links)}", index=i, field="link",
                                   name=name) from exc
            link_pose = data.oMf[frame_id]
            point, normal = self._declared_vectors(contact, i, name)
            if contact.frame == "world":
                p_link = link_pose.actInv(point)
                n_link = link_pose.rotation.T @ normal
            else:
                p_link, n_link = point, normal
            parent = model.frames[frame_id]
            placement = parent.placement * pin.SE3(np.eye(3), p_link)
            frame_ids.append(model.addFrame(pin.Frame(
                f"contact_{i}", parent.parentJoint, frame_id, placement, pin.FrameType.OP_FRAME)))
            links.append(contact.link)
            points.append(p_link)
            # the normal and the tangents, chosen once at q0 in the world, then carried by the body
            # the normal is fixed to (its rotation at q0: R_body)
            R_body = (self.object_pose0.rotation if contact.normal_on == "object"
                      else link_pose.rotation)
            n_world = link_pose.rotation @ n_link
            normals.append(R_body.T @ n_world)
            tangents.append(tangent_basis(n_world, hand.d) @ R_body)
            on_object.append(contact.normal_on == "object")
            object_points.append(self.object_pose0.actInv(link_pose.act(p_link)))
            mus.append(contact.mu)
            names.append(name)
        self.data = model.createData()
        self.contacts = contacts
        self.links = tuple(links)
        self.names = tuple(names)
        self.frame_ids = tuple(frame_ids)
        self.mu = _readonly(np.array(mus))
        self.points_in_link = _readonly(np.array(points))
        self.normal_on = tuple("object" if o else "link" for o in on_object)
        self.normal_on_object = np.array(on_object, dtype=bool)
        self.normal_on_object.setflags(write=False)
        self.normals_local = _readonly(np.array(normals))  # (L, 3) in the normal's body axes
        self.tangents_local = _readonly(np.array(tangents))  # (L, d - 1, 3), the same axes
        self.points_in_object = _readonly(np.array(object_points))

    def _declared_vectors(self, contact: Contact, i: int, name: str
                          ) -> tuple[np.ndarray, np.ndarray]:
        """The declared point and normal as 3-vectors, checked against the grasp's mode."""
        point, normal = np.array(contact.point, float), np.array(contact.normal, float)
        if self.mode == "spatial" and point.size != 3:
            raise ContactError(f"must be a finite 3-vector, got {point.tolist()}", index=i,
                               field="point", name=name)
        if point.size == 2:
            point, normal = np.append(point, 0.0), np.append(normal, 0.0)
        if self.mode == "planar" and (point[2] != 0.0 or normal[2] != 0.0):
            raise ContactError("and normal need z = 0 in planar mode", index=i, field="point",
                               name=name)
        return point, normal

    def _check_geometry(self) -> None:
        """Warn about contacts that look mistyped: an inward normal pointing away from the object's
        centre of gravity (meaningful for convex objects), or (box objects) a point more than
        GEOMETRY_TOL off the box surface."""
        obj = self.object
        s = self.state(self.q0, self.object_pose0)
        centre = obj.pose.act(obj.com)
        for i in range(self.L):
            toward = centre - s.points[i]
            # (a contact on a thin plate has n . toward = 0 up to round-off: not a mistake)
            if s.normals[i] @ toward < -1e-6 * float(np.linalg.norm(toward)):
                warnings.warn(
                    f"contact {self.names[i]} (index {i}): its inward normal "
                    f"{np.round(s.normals[i][:self.d], 4).tolist()} points away from the "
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

    # ------------------------------------------------------------------ state layout
    def configuration(self, q, object_pose: pin.SE3) -> np.ndarray:
        """The whole model's configuration (nq,) from the hand's q and the pose of Sigma_O."""
        return np.concatenate([q, joint_configuration(object_pose, self.mode)])

    def velocity(self, object_pose: pin.SE3, v, object_twist) -> np.ndarray:
        """The whole model's velocity (nv,) from the hand's q' and the world-aligned v_O."""
        return np.concatenate([v, body_velocity(object_pose.rotation, object_twist, self.mode)])

    def split(self, q_full: np.ndarray, v_full: np.ndarray | None = None):
        """(hand q, object pose) or (hand q, hand v, object pose, v_O) of a whole-model state."""
        nq, M = self.hand.nq, self.M
        pose = joint_pose(q_full[nq:], self.mode, self.object_height)
        if v_full is None:
            return q_full[:nq], pose
        return q_full[:nq], v_full[:M], pose, world_twist(pose.rotation, v_full[M:], self.mode)

    def initial_configuration(self) -> np.ndarray:
        """The whole model's configuration at q0 and the object's initial pose."""
        return self.configuration(self.q0, self.object_pose0)

    # ------------------------------------------------------------------ the update
    def state(self, q, object_pose: pin.SE3, v=None, object_twist=None) -> GraspState:
        """Update the grasp's data at a state and read every term from it (one set of passes).

        Args:
            q: (nq_hand,) hand configuration.
            object_pose: world placement of Sigma_O (required: G_O depends on it).
            v: (M,) joint velocities, and object_twist: v_O (D,) world-aligned; give both for the
                dynamics terms (M_q, h_q, M_Or, h_Or, J' q', c), or neither for kinematics only.
        """
        q, pose, v, object_twist = self.checked_state(q, object_pose, v, object_twist)
        R_O, p_O = pose[:3, :3], pose[:3, 3]
        model, data, d, M, L, mode = self.model, self.data, self.d, self.M, self.L, self.mode
        q_full = np.concatenate([q, joint_configuration(object_pose, mode)])
        dynamics = v is not None
        if dynamics:
            v_full = np.concatenate([v, body_velocity(R_O, object_twist, mode)])
            pin.computeAllTerms(model, data, q_full, v_full)
        else:
            pin.computeJointJacobians(model, data, q_full)
        pin.updateFramePlacements(model, data)
        J = np.empty((L * d, M))
        frames = np.empty((L, 4, 4))
        Jdot_qdot = np.empty(L * d) if dynamics else None
        world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for i, frame_id in enumerate(self.frame_ids):
            frames[i] = data.oMf[frame_id].homogeneous
            J[i * d:(i + 1) * d] = pin.getFrameJacobian(model, data, frame_id, world)[:d, :M]
            if dynamics:
                Jdot_qdot[i * d:(i + 1) * d] = pin.getFrameClassicalAcceleration(
                    model, data, frame_id, world).linear[:d]
        rotations, points = frames[:, :3, :3], np.ascontiguousarray(frames[:, :3, 3])
        r = points - p_O
        if self._any_on_object:  # normals fixed to the object turn with it
            rotations = rotations.copy()
            rotations[self.normal_on_object] = R_O
        arrays = dict(J=J, G_O=grasp_matrix(r, d), points=points,
                      object_points=self.points_in_object @ R_O.T + p_O,
                      normals=(rotations @ self.normals_local[:, :, None])[:, :, 0],
                      tangents=self.tangents_local @ rotations.transpose(0, 2, 1))
        if dynamics:
            M_Or, h_Or = self.object.inertia_terms(R_O, object_twist, self.hand.gravity, mode)
            arrays.update(Jdot_qdot=Jdot_qdot,
                          c=Jdot_qdot - self._object_point_centripetal(r, object_twist),
                          M_q=data.M[:M, :M].copy(), h_q=data.nle[:M].copy(), M_Or=M_Or,
                          h_Or=h_Or)
            v.setflags(write=False)
            object_twist.setflags(write=False)
        for a in arrays.values():
            a.setflags(write=False)
        q.setflags(write=False)
        return GraspState(q=q, v=v, object_pose=object_pose.copy(), object_twist=object_twist,
                          **arrays)

    def checked_state(self, q, object_pose: pin.SE3, v=None, object_twist=None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
        """The state's arguments of :meth:`state`, checked: (q (nq_hand,), the pose's
        homogeneous matrix (4, 4), v (M,) or None, object_twist (D,) or None)."""
        q = self.hand.configuration(q)
        if not isinstance(object_pose, pin.SE3):
            raise ShapeError(f"object_pose must be a pin.SE3 (the pose of Sigma_O), got "
                             f"{type(object_pose).__name__}")
        pose = object_pose.homogeneous  # one conversion, then views
        flat = pose.reshape(-1)
        if not math.isfinite(flat.dot(flat)) and not np.isfinite(flat).all():  # (a dot can
            raise ShapeError("object_pose holds non-finite values")         # overflow)
        if (v is None) != (object_twist is None):
            raise ShapeError("give both v and object_twist (dynamics) or neither (kinematics)")
        if v is not None:
            v = validation.vector(v, "v", self.M)
            object_twist = validation.vector(object_twist, "object_twist", self.D)
        return q, pose, v, object_twist

    def _object_point_centripetal(self, r: np.ndarray, v_O: np.ndarray) -> np.ndarray:
        """(G_O^T)' v_O (Ld,): centripetal accelerations of the object's material points at the
        contacts, r (L, 3) = p_C - p_O: omega x (omega x r) (planar: -omega^2 r)."""
        if self.d == 2:
            return (-(v_O[2] ** 2) * r[:, :2]).reshape(-1)
        omega = v_O[3:]
        return cross(omega, cross(omega, r)).reshape(-1)

    def initial_state(self) -> GraspState:
        """The kinematic state at q0 and the object's initial pose."""
        return self.state(self.q0, self.object_pose0)

    # ------------------------------------------------------------------ reports
    def contact_table(self, state: GraspState | None = None) -> list[dict]:
        """The contacts as plain data: name, link, point and normal in world axes, the body the
        normal is fixed to, mu (at a state; default the initial one)."""
        s = self.initial_state() if state is None else state
        d = self.d
        return [
            {
                "name": self.names[i],
                "link": self.links[i],
                "point": s.points[i, :d].tolist(),
                "normal": s.normals[i, :d].tolist(),
                "normal_on": self.normal_on[i],
                "mu": float(self.mu[i]),
            }
            for i in range(self.L)
        ]


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a

