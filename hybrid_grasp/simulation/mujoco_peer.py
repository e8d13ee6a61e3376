"""The peer: a grasp of the library rebuilt in MuJoCo, for side-by-side timing and accuracy.

Is the library's simulator competitive with a general-purpose engine on the same model, and do
both say the same about a grasp? The MJCF is generated from the grasp's own Pinocchio model,
object and collision geometry, so that both simulators integrate the same mechanism with no
number retyped:

* the hand: one body per Pinocchio joint, at its joint placement (``model.jointPlacements``), with
  a hinge (revolute) or slide (prismatic) about the joint's axis and the joint's body inertia
  (``model.inertias``, links merged across fixed joints as Pinocchio merges them);
* the object: a body at Sigma_O with the object's mass, centre of gravity and inertia; planar
  grasps move it on slide x, slide y, hinge z (the library's planar joint), spatial ones on a free
  joint;
* contacts, two ways (``PeerSettings.contacts``):

  - ``"connect"``: each point contact a ``connect`` equality between a site on the finger link
    (the grasp's contact frame) and a site on the object (its material point), stiff constraint
    settings, collisions off: the paper's bilateral model, for the timing and accuracy
    benchmarks;
  - ``"frictional"``: MuJoCo's own contact detection between the hand's URDF collision shapes
    (boxes, cylinders, spheres, capsules, convex meshes; the same ones
    :class:`~hybrid_grasp.contact_detection.ContactDetector` reads) and the object's shape
    (a planar plate gets the detector's thickness), only hand-object pairs, elliptic friction
    cones (``condim`` 3), each link's friction coefficient the smallest mu of the designed
    contacts on it, stiff ``solref`` / ``solimp``: the peer of
    :mod:`~hybrid_grasp.simulation.frictional`.

:class:`MujocoPeer` moves states between the two simulators (library (q, v) <-> MuJoCo
qpos / qvel); :class:`MujocoContacts` is the peer as the :class:`~hybrid_grasp.simulation.
Simulator`'s contact model (``contacts = "mujoco"``), driven by the same controller through the
same interface: the hand torques are applied as ``qfrc_applied``, the designed contacts' forces
are read from ``mj_contactForce`` and their states kept by the same
:class:`~hybrid_grasp.simulation.contact_states.ContactStates` rules. MuJoCo is imported when a
peer is built: it is in the ``dev`` extra (``pip install -e ".[dev]"``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import coal
import numpy as np
import pinocchio as pin

from ..contact_detection import collision_model, query_geometry
from ..exceptions import ModelError, SimulationError
from ..grasp import Grasp
from .contact_states import MIN_NORMAL_FORCE, ContactStates, StateRules, designed_contact
from .results import Event
from .state import SimState, check_state

_REVOLUTE_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0),
                  "JointModelRZ": (0.0, 0.0, 1.0)}
_PRISMATIC_AXES = {"JointModelPX": (1.0, 0.0, 0.0), "JointModelPY": (0.0, 1.0, 0.0),
                   "JointModelPZ": (0.0, 0.0, 1.0)}
#: The peer's contact models.
PEER_CONTACTS = ("connect", "frictional")
#: A MuJoCo friction force within this relative distance of its cone's boundary is saturated
#: (MuJoCo's soft cones are met to about this).
SATURATION_RTOL = 1e-3


@dataclass(frozen=True)
class PeerSettings:
    """MuJoCo options of the peer.

    Attributes:
        timestep: [s], the library's default dt.
        integrator: MuJoCo integrator name (``"RK4"``; ``"implicitfast"`` for contacts).
        solref: (timeconst [s], dampratio) of every connect equality or contact; MuJoCo keeps
            timeconst >= 2 timestep.
        solimp: (dmin, dmax, width [m]) impedance of every connect equality or contact.
        gravity: keep the hand's gravity (False: the passive test, gravity off).
        contacts: ``"connect"`` or ``"frictional"`` (see the module docstring).
        impratio: MuJoCo's friction-to-normal impedance ratio (elliptic cones; larger: less
            creep of sticking contacts).
        noslip_iterations: MuJoCo's no-slip post-solver iterations (0: off).
    """

    timestep: float = 1e-4
    integrator: str = "RK4"
    solref: tuple[float, float] = (0.0002, 1.0)
    solimp: tuple[float, float, float] = (0.99, 0.999, 0.0001)
    gravity: bool = False
    contacts: str = "connect"
    impratio: float = 10.0
    noslip_iterations: int = 0


#: The peer of the frictional contact model: MuJoCo's contacts, its recommended integrator for
#: them, gravity on.
FRICTIONAL_PEER = PeerSettings(integrator="implicitfast", gravity=True, contacts="frictional")


def _numbers(values) -> str:
    return " ".join(repr(float(x)) for x in values)


def _quat_wxyz(rotation: np.ndarray) -> np.ndarray:
    x, y, z, w = pin.Quaternion(np.asarray(rotation, float)).coeffs()
    return np.array([w, x, y, z])


def _full_inertia(inertia: np.ndarray) -> str:
    I = np.asarray(inertia, float)
    return _numbers([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])


def _joint_xml(model: pin.Model, j: int) -> str:
    joint = model.joints[j]
    kind = joint.shortname()
    name = quoteattr(model.names[j])
    if kind in _REVOLUTE_AXES:
        return f'<joint name={name} type="hinge" axis="{_numbers(_REVOLUTE_AXES[kind])}"/>'
    if kind == "JointModelRevoluteUnaligned":
        return f'<joint name={name} type="hinge" axis="{_numbers(joint.extract().axis)}"/>'
    if kind in _PRISMATIC_AXES:
        return f'<joint name={name} type="slide" axis="{_numbers(_PRISMATIC_AXES[kind])}"/>'
    if kind == "JointModelPrismaticUnaligned":
        return f'<joint name={name} type="slide" axis="{_numbers(joint.extract().axis)}"/>'
    raise ModelError(f"joint {model.names[j]!r} of type {kind} has no MuJoCo counterpart here")


def _placed(kind_and_size: str, placement: pin.SE3, extra: str) -> str:
    return (f'<geom {kind_and_size} pos="{_numbers(placement.translation)}" '
            f'quat="{_numbers(_quat_wxyz(placement.rotation))}" {extra}/>')


def _coal_geom(geometry, placement: pin.SE3, name: str, extra: str,
               meshes: list[str]) -> str:
    """A MuJoCo geom for a coal shape placed in its body's frame (meshes: their vertices as a
    mesh asset, whose convex hull MuJoCo collides)."""
    if isinstance(geometry, coal.Box):
        return _placed(f'type="box" size="{_numbers(geometry.halfSide)}"', placement, extra)
    if isinstance(geometry, coal.Sphere):
        return _placed(f'type="sphere" size="{geometry.radius!r}"', placement, extra)
    if isinstance(geometry, coal.Cylinder | coal.Capsule):
        kind = "cylinder" if isinstance(geometry, coal.Cylinder) else "capsule"
        return _placed(f'type="{kind}" size="{geometry.radius!r} {geometry.halfLength!r}"',
                       placement, extra)
    if isinstance(geometry, coal.ConvexBase | coal.BVHModelBase):
        vertices = np.array(geometry.points() if isinstance(geometry, coal.ConvexBase)
                            else geometry.vertices())
        meshes.append(f'<mesh name={quoteattr(name)} vertex="{_numbers(vertices.ravel())}"/>')
        return _placed(f'type="mesh" mesh={quoteattr(name)}', placement, extra)
    raise ModelError(f"collision shape {name!r} ({type(geometry).__name__}) has no MuJoCo "
                     "counterpart here")


def grasp_mjcf(grasp: Grasp, settings: PeerSettings = PeerSettings()) -> str:
    """MJCF text of the grasp (see the module docstring)."""
    if settings.contacts not in PEER_CONTACTS:
        raise ModelError(f"PeerSettings.contacts must be one of {', '.join(PEER_CONTACTS)}, got "
                         f"{settings.contacts!r}")
    frictional = settings.contacts == "frictional"
    model = grasp.model  # the hand, its contact frames and the object's joint (skipped here)
    obj = grasp.object
    gravity = np.asarray(grasp.hand.gravity, float) if settings.gravity else np.zeros(3)
    solref, solimp = _numbers(settings.solref), _numbers(settings.solimp)
    children: dict[int, list[int]] = {}
    for j in range(1, model.njoints):
        if j != grasp.object_joint:
            children.setdefault(model.parents[j], []).append(j)
    extras: dict[int, list[str]] = {}  # sites and geoms, per joint (0: the world)
    for i, frame_id in enumerate(grasp.frame_ids):
        frame = model.frames[frame_id]
        extras.setdefault(frame.parentJoint, []).append(
            f'<site name="hand_c{i}" pos="{_numbers(frame.placement.translation)}"/>')
    meshes: list[str] = []
    if frictional:
        if obj.shape is None:
            raise ModelError("the frictional peer needs the object's shape (object.shape)")
        design_joint = np.array([model.frames[f].parentJoint for f in grasp.frame_ids])
        for k, g in enumerate(collision_model(grasp.hand).geometryObjects):
            on_body = np.flatnonzero(design_joint == g.parentJoint)
            mu = float(np.min(np.asarray(grasp.mu)[on_body] if on_body.size else grasp.mu))
            extras.setdefault(g.parentJoint, []).append(_coal_geom(
                g.geometry, g.placement, f"hand_{k}", f'contype="1" conaffinity="2" condim="3" '
                f'friction="{mu!r} 0 0" solref="{solref}" solimp="{solimp}"', meshes))

    def body(j: int, indent: str) -> list[str]:
        placement = model.jointPlacements[j]
        inertia = model.inertias[j]
        lines = [
            f'{indent}<body name={quoteattr("body_" + model.names[j])} '
            f'pos="{_numbers(placement.translation)}" '
            f'quat="{_numbers(_quat_wxyz(placement.rotation))}">',
            f"{indent}  {_joint_xml(model, j)}",
            f'{indent}  <inertial pos="{_numbers(inertia.lever)}" mass="{float(inertia.mass)!r}" '
            f'fullinertia="{_full_inertia(inertia.inertia)}"/>',
        ]
        lines += [f"{indent}  {s}" for s in extras.get(j, [])]
        for child in children.get(j, []):
            lines += body(child, indent + "  ")
        lines.append(f"{indent}</body>")
        return lines

    pose = obj.pose
    if grasp.mode == "planar":
        object_joints = ['<joint name="object_x" type="slide" axis="1 0 0"/>',
                         '<joint name="object_y" type="slide" axis="0 1 0"/>',
                         '<joint name="object_theta" type="hinge" axis="0 0 1"/>']
    else:
        object_joints = ['<freejoint name="object"/>']
    object_items = [f'<site name="object_c{i}" pos="{_numbers(p)}"/>'
                    for i, p in enumerate(grasp.points_in_object)]
    if frictional:
        object_items.append(_coal_geom(
            query_geometry(obj.shape, grasp.mode), obj.shape_frame, "object_shape",
            f'contype="2" conaffinity="1" condim="3" friction="0 0 0" solref="{solref}" '
            f'solimp="{solimp}"', meshes))
    cone = ' cone="elliptic"' if frictional else ""
    lines = [
        f'<mujoco model={quoteattr("hybrid_grasp_peer")}>',
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{settings.timestep!r}" integrator={quoteattr(settings.integrator)} '
        f'gravity="{_numbers(gravity)}"{cone} impratio="{settings.impratio!r}" '
        f'noslip_iterations="{int(settings.noslip_iterations)}">',
        f'    <flag contact="{"enable" if frictional else "disable"}" energy="enable"/>',
        "  </option>",
    ]
    if meshes:
        lines += ["  <asset>", *[f"    {m}" for m in meshes], "  </asset>"]
    lines.append("  <worldbody>")
    lines += [f"    {s}" for s in extras.get(0, [])]  # palm contacts and shapes
    for j in children.get(0, []):
        lines += body(j, "    ")
    lines += [
        f'    <body name="object" pos="{_numbers(pose.translation)}" '
        f'quat="{_numbers(_quat_wxyz(pose.rotation))}">',
        *[f"      {s}" for s in object_joints],
        f'      <inertial pos="{_numbers(obj.com)}" mass="{obj.mass!r}" '
        f'fullinertia="{_full_inertia(obj.inertia)}"/>',
        *[f"      {s}" for s in object_items],
        "    </body>",
        "  </worldbody>",
    ]
    if not frictional:
        lines += ["  <equality>",
                  *[f'    <connect site1="hand_c{i}" site2="object_c{i}" solref="{solref}" '
                    f'solimp="{solimp}"/>' for i in range(grasp.L)],
                  "  </equality>"]
    lines.append("</mujoco>")
    return "\n".join(lines)


def _import_mujoco():
    try:
        import mujoco
    except ImportError as exc:  # an optional dependency
        raise SimulationError("the MuJoCo peer needs the mujoco package: pip install -e "
                              "'.[dev]'") from exc
    return mujoco


class MujocoPeer:
    """The grasp as a MuJoCo model and data, with state transfer and measurements.

    Args:
        grasp: the library's grasp.
        settings: MuJoCo options (:class:`PeerSettings`).

    Attributes:
        model, data: ``mujoco.MjModel`` and ``mujoco.MjData``.
        xml: the generated MJCF.
    """

    def __init__(self, grasp: Grasp, settings: PeerSettings = PeerSettings()):
        mujoco = self._mujoco = _import_mujoco()
        self.grasp = grasp
        self.settings = settings
        self.xml = grasp_mjcf(grasp, settings)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        hand = grasp.hand.model
        self._hand_qpos = np.array([m.jnt_qposadr[m.joint(hand.names[j]).id]
                                    for j in range(1, hand.njoints)])
        self._hand_dof = np.array([m.jnt_dofadr[m.joint(hand.names[j]).id]
                                   for j in range(1, hand.njoints)])
        if grasp.mode == "planar":
            names = ("object_x", "object_y", "object_theta")
            self._object_qpos = np.array([m.jnt_qposadr[m.joint(n).id] for n in names])
            self._object_dof = np.array([m.jnt_dofadr[m.joint(n).id] for n in names])
        else:
            joint = m.joint("object").id
            self._object_qpos = m.jnt_qposadr[joint] + np.arange(7)
            self._object_dof = m.jnt_dofadr[joint] + np.arange(6)
        self._hand_sites = np.array([m.site(f"hand_c{i}").id for i in range(grasp.L)])
        self._object_sites = np.array([m.site(f"object_c{i}").id for i in range(grasp.L)])
        self._pose0 = grasp.object.pose

    @property
    def time(self) -> float:
        return float(self.data.time)

    def set_state(self, state: SimState) -> None:
        """Copy a library state (:meth:`set_qv`) and its time."""
        self.set_qv(state.q, state.v)
        self.data.time = state.t

    def set_qv(self, q: np.ndarray, v: np.ndarray) -> None:
        """Copy the library's whole-model (q (nq,), v (nv,)): hand joints one to one, the
        object's pose and twist mapped to the peer's object joints (planar: displacements along
        Sigma_O's initial axes and the angle from its initial one; spatial: the free joint's
        world position, quaternion, world linear and body angular velocity)."""
        d = self.data
        time = d.time
        self._mujoco.mj_resetData(self.model, d)
        d.time = time
        hand_q, hand_v, pose, twist = self.grasp.split(q, v)
        d.qpos[self._hand_qpos] = hand_q
        d.qvel[self._hand_dof] = hand_v
        if self.grasp.mode == "planar":
            R0 = self._pose0.rotation
            shift = R0.T @ (pose.translation - self._pose0.translation)
            relative = R0.T @ pose.rotation
            d.qpos[self._object_qpos] = (shift[0], shift[1],
                                         math.atan2(relative[1, 0], relative[0, 0]))
            linear = R0[:2, :2].T @ twist[:2]
            d.qvel[self._object_dof] = (linear[0], linear[1], twist[2])
        else:
            d.qpos[self._object_qpos] = np.concatenate([pose.translation,
                                                        _quat_wxyz(pose.rotation)])
            d.qvel[self._object_dof] = np.concatenate([twist[:3], pose.rotation.T @ twist[3:]])
        self._mujoco.mj_forward(self.model, d)

    def qv(self) -> tuple[np.ndarray, np.ndarray]:
        """The library's whole-model (q (nq,), v (nv,)) of the peer's state (the inverse of
        :meth:`set_qv`)."""
        d, grasp = self.data, self.grasp
        hand_q, hand_v = d.qpos[self._hand_qpos].copy(), d.qvel[self._hand_dof].copy()
        qo, vo = d.qpos[self._object_qpos], d.qvel[self._object_dof]
        if grasp.mode == "planar":
            R0, p0 = self._pose0.rotation, self._pose0.translation
            pose = pin.SE3(R0 @ pin.utils.rotate("z", float(qo[2])),
                           p0 + R0 @ np.array([qo[0], qo[1], 0.0]))
            twist = np.array([*(R0[:2, :2] @ vo[:2]), vo[2]])
        else:
            w, x, y, z = qo[3:]
            rotation = pin.Quaternion(w, x, y, z).normalized().matrix()
            pose = pin.SE3(rotation, np.array(qo[:3]))
            twist = np.concatenate([vo[:3], rotation @ vo[3:]])
        return grasp.configuration(hand_q, pose), grasp.velocity(pose, hand_v, twist)

    def step(self, tau: np.ndarray | None = None) -> None:
        """One ``mj_step`` under hand torques tau (M,) (default none).

        Raises:
            SimulationError: MuJoCo found its accelerations non-finite or huge (it then resets
                its state, which must not pass for a result).
        """
        d = self.data
        d.qfrc_applied[:] = 0.0
        if tau is not None:
            d.qfrc_applied[self._hand_dof] = tau
        warning = d.warning[self._mujoco.mjtWarning.mjWARN_BADQACC]
        before = warning.number
        self._mujoco.mj_step(self.model, d)
        if warning.number > before:
            raise SimulationError(f"MuJoCo became unstable at t = {d.time:.4f} s (non-finite or "
                                  f"huge accelerations at dof {warning.lastinfo}); try a smaller "
                                  "timestep or a softer solref")

    def refresh(self) -> None:
        """Recompute positions and energy at the current state (``mj_forward``)."""
        self._mujoco.mj_forward(self.model, self.data)

    def separation(self) -> float:
        """Largest distance between a finger site and its object site [m] (after ``refresh``)."""
        x = self.data.site_xpos
        return float(np.max(np.linalg.norm(x[self._hand_sites] - x[self._object_sites], axis=1)))

    def energy(self) -> float:
        """Potential + kinetic energy [J] (after :meth:`refresh`)."""
        return float(self.data.energy[0] + self.data.energy[1])

    def hand_q(self) -> np.ndarray:
        """(M,) the hand's joint angles in the library's order [rad]."""
        return self.data.qpos[self._hand_qpos].copy()

    def contacts(self) -> list[tuple[int, np.ndarray, np.ndarray, float]]:
        """MuJoCo's hand-object contacts now: (hand body's Pinocchio joint, world point (3,),
        force by the hand on the object (3,) world axes [N], distance [m], negative inside)."""
        mujoco, m, d = self._mujoco, self.model, self.data
        out, force = [], np.zeros(6)
        object_body = m.body("object").id
        for k in range(d.ncon):
            contact = d.contact[k]
            bodies = m.geom_bodyid[contact.geom1], m.geom_bodyid[contact.geom2]
            if object_body not in bodies:
                continue
            mujoco.mj_contactForce(m, d, k, force)
            frame = contact.frame.reshape(3, 3)  # rows: normal (geom1 -> geom2), tangents
            on_geom2 = frame.T @ force[:3]  # the force geom1 applies to geom2, world axes
            hand_body = bodies[0] if bodies[1] == object_body else bodies[1]
            on_object = on_geom2 if bodies[1] == object_body else -on_geom2
            out.append((self._pinocchio_joint(hand_body), np.array(contact.pos), on_object,
                        float(contact.dist)))
        return out

    def _pinocchio_joint(self, body: int) -> int:
        """The Pinocchio joint of a MuJoCo body (0: the world)."""
        if body == 0:  # MuJoCo's world body: the hand's base links
            return 0
        return self.grasp.model.getJointId(self.model.body(body).name.removeprefix("body_"))


class MujocoContacts:
    """The MuJoCo peer as the simulator's contact model (``Simulator(grasp,
    contacts="mujoco")``): every step one ``mj_step`` of the frictional peer under the hand
    torques held, the library's (q, v) read back; the designed contacts' forces and states as in
    :mod:`~hybrid_grasp.simulation.frictional` (each MuJoCo contact belongs to the designed
    contact on its hand body whose point on the link or on the object is nearest; a contact's
    slip speed is the tangential part of its relative velocity J_i q' - G_O,i^T v_O at the
    designed points).

    Args:
        grasp: the designed grasp.
        rules: the contact-state rules.
        settings: the peer's MuJoCo options (its timestep is replaced by the simulator's dt at
            the first step).
    """

    name = "mujoco"

    def __init__(self, grasp: Grasp, rules: StateRules | None = None,
                 settings: PeerSettings = FRICTIONAL_PEER):
        self.grasp = grasp
        self.peer = MujocoPeer(grasp, settings)
        self.states = ContactStates(grasp.names, grasp.mu, rules or StateRules())
        self.mu = np.array(grasp.mu, float)
        self._design_joint = np.array([grasp.model.frames[f].parentJoint
                                       for f in grasp.frame_ids])
        self._measured = np.zeros((grasp.L, grasp.d))
        self._synced: tuple[np.ndarray, np.ndarray] | None = None

    def start(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The run's initial state, copied to the peer; the records of any earlier run are
        cleared."""
        self.states = ContactStates(self.grasp.names, self.grasp.mu, self.states.rules)
        self._measured = np.zeros((self.grasp.L, self.grasp.d))
        self.peer.set_qv(q, v)
        self._synced = (q, v)
        return q, v

    def measure(self, q: np.ndarray, v: np.ndarray, tau_full: np.ndarray) -> np.ndarray:
        """f (L, d): the designed contacts' forces in the latest step."""
        return self._measured.copy()

    def hold(self, q: np.ndarray, v: np.ndarray, tau_full: np.ndarray) -> np.ndarray:
        """The forces recorded with a new torque: the latest step's."""
        return self._measured.copy()

    def advance(self, q: np.ndarray, v: np.ndarray, tau_full: np.ndarray, dt: float,
                step: int, t_next: float) -> tuple[np.ndarray, np.ndarray]:
        """One ``mj_step`` of dt under tau_full's hand part, the state read back."""
        peer = self.peer
        if peer.model.opt.timestep != dt:
            peer.model.opt.timestep = dt
        if self._synced is None or self._synced[0] is not q or self._synced[1] is not v:
            peer.set_qv(q, v)  # (a state from elsewhere: MuJoCo's warm start is lost)
        peer.step(tau_full[: self.grasp.M])
        q, v = peer.qv()
        check_state(q, v, step, t_next)
        self._synced = (q, v)
        self._record(q, v, dt)
        return q, v

    def _record(self, q: np.ndarray, v: np.ndarray, dt: float) -> None:
        grasp, L = self.grasp, self.grasp.L
        hand_q, hand_v, pose, twist = grasp.split(q, v)
        s = grasp.state(hand_q, pose)
        force = np.zeros((L, 3))
        penetration, found = 0.0, 0
        for joint, point, f, distance in self.peer.contacts():
            found += 1
            penetration = max(penetration, -distance)
            i = designed_contact(joint, point, point, self._design_joint, s.points,
                                 s.object_points)
            if i >= 0:
                force[i] += f
        normal = np.einsum("ij,ij->i", force, s.normals)
        tangential = np.linalg.norm(force - normal[:, None] * s.normals, axis=1)
        relative = (s.A_O @ np.concatenate([hand_v, twist])).reshape(L, grasp.d)
        relative3 = np.zeros((L, 3))
        relative3[:, : grasp.d] = relative
        speeds = np.linalg.norm(relative3 - np.einsum("ij,ij->i", relative3, s.normals)[:, None]
                                * s.normals, axis=1)
        pressing = normal > MIN_NORMAL_FORCE
        saturated = tangential >= self.mu * normal * (1.0 - SATURATION_RTOL)
        self._measured = force[:, : grasp.d]
        self.states.update(pressing, speeds, pressing & saturated, dt, penetration, found)

    def friction_events(self, t: float, step: int) -> tuple[list[Event], bool]:
        """As :meth:`FrictionalContacts.friction_events`."""
        return self.states.events(t, step)

    def report(self) -> dict[str, np.ndarray]:
        """As :meth:`FrictionalContacts.report`."""
        return self.states.report()
