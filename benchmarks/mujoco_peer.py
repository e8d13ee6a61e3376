"""The peer: a grasp of the library rebuilt in MuJoCo, for side-by-side timing and accuracy.

Problem: is the library's simulator (Pinocchio's proximal constrained dynamics, Lie-group RK4,
mass-metric projection) competitive with a general-purpose engine on the same model, and what
does each give in accuracy? Strategy: generate a mesh-free MJCF from the grasp's own Pinocchio
model and object, so that both simulators integrate the same mechanism with no number retyped:

* the hand: one body per Pinocchio joint, at its joint placement (``model.jointPlacements``), with a
  hinge (revolute) or slide (prismatic) about the joint's axis, and the joint's body inertia
  (``model.inertias``: mass, centre of mass, rotational inertia about it, links merged across fixed
  joints as Pinocchio merges them);
* the object: a body at Sigma_O with the object's mass, centre of gravity and inertia; planar
  grasps move it on slide x, slide y, hinge z (the library's planar joint), spatial ones on a free
  joint;
* each point contact: a ``connect`` equality between a site on the finger link (the grasp's contact
  frame) and a site on the object (its material point), with stiff constraint settings;
* no geoms, contacts disabled, gravity off by default (the passive test), dt = 1e-4 s, RK4.

:class:`MujocoPeer` moves states between the two simulators (:meth:`MujocoPeer.set_state` takes a
library :class:`~hybrid_grasp.simulation.SimState`) and measures what the comparison reports: the
largest contact separation [m] and the kinetic + potential energy [J].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import mujoco
import numpy as np
import pinocchio as pin

from hybrid_grasp import Grasp
from hybrid_grasp.simulation import SimState

_REVOLUTE_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0),
                  "JointModelRZ": (0.0, 0.0, 1.0)}
_PRISMATIC_AXES = {"JointModelPX": (1.0, 0.0, 0.0), "JointModelPY": (0.0, 1.0, 0.0),
                   "JointModelPZ": (0.0, 0.0, 1.0)}


@dataclass(frozen=True)
class PeerSettings:
    """MuJoCo options of the peer.

    Attributes:
        timestep: [s], the library's default dt.
        integrator: MuJoCo integrator name (``"RK4"``).
        solref: (timeconst [s], dampratio) of every connect equality; MuJoCo keeps
            timeconst >= 2 timestep.
        solimp: (dmin, dmax, width [m]) impedance of every connect equality.
        gravity: keep the hand's gravity (False: the passive test, gravity off).
    """

    timestep: float = 1e-4
    integrator: str = "RK4"
    solref: tuple[float, float] = (0.0002, 1.0)
    solimp: tuple[float, float, float] = (0.99, 0.999, 0.0001)
    gravity: bool = False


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
    raise ValueError(f"joint {model.names[j]!r} of type {kind} has no MuJoCo counterpart here")


def grasp_mjcf(grasp: Grasp, settings: PeerSettings = PeerSettings()) -> str:
    """MJCF text of the grasp (see the module docstring)."""
    model = grasp.model  # the hand, its contact frames and the object's joint (skipped here)
    obj = grasp.object
    gravity = np.asarray(grasp.hand.gravity, float) if settings.gravity else np.zeros(3)
    children: dict[int, list[int]] = {}
    for j in range(1, model.njoints):
        if j != grasp.object_joint:
            children.setdefault(model.parents[j], []).append(j)
    sites: dict[int, list[str]] = {}
    for i, frame_id in enumerate(grasp.frame_ids):
        frame = model.frames[frame_id]
        sites.setdefault(frame.parentJoint, []).append(
            f'<site name="hand_c{i}" pos="{_numbers(frame.placement.translation)}"/>'
        )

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
        lines += [f"{indent}  {s}" for s in sites.get(j, [])]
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
    object_sites = [f'<site name="object_c{i}" pos="{_numbers(p)}"/>'
                    for i, p in enumerate(grasp.points_in_object)]
    solref, solimp = _numbers(settings.solref), _numbers(settings.solimp)
    lines = [
        f'<mujoco model={quoteattr("hybrid_grasp_peer")}>',
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{settings.timestep!r}" integrator={quoteattr(settings.integrator)} '
        f'gravity="{_numbers(gravity)}">',
        '    <flag contact="disable" energy="enable"/>',
        "  </option>",
        "  <worldbody>",
    ]
    lines += [f"    {s}" for s in sites.get(0, [])]  # palm contacts
    for j in children.get(0, []):
        lines += body(j, "    ")
    lines += [
        f'    <body name="object" pos="{_numbers(pose.translation)}" '
        f'quat="{_numbers(_quat_wxyz(pose.rotation))}">',
        *[f"      {s}" for s in object_joints],
        f'      <inertial pos="{_numbers(obj.com)}" mass="{obj.mass!r}" '
        f'fullinertia="{_full_inertia(obj.inertia)}"/>',
        *[f"      {s}" for s in object_sites],
        "    </body>",
        "  </worldbody>",
        "  <equality>",
    ]
    lines += [f'    <connect site1="hand_c{i}" site2="object_c{i}" solref="{solref}" '
              f'solimp="{solimp}"/>' for i in range(grasp.L)]
    lines += ["  </equality>", "</mujoco>"]
    return "\n".join(lines)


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
        """Copy a library state: hand joints one to one, the object's pose and twist mapped to the
        peer's object joints (planar: displacements along Sigma_O's initial axes and the angle
        from its initial one; spatial: the free joint's world position, quaternion, world linear
        and body angular velocity)."""
        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[self._hand_qpos] = state.hand_q
        d.qvel[self._hand_dof] = state.hand_v
        pose, twist = state.object_pose, state.object_twist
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
        d.time = state.t
        mujoco.mj_forward(self.model, d)

    def step(self) -> None:
        """One ``mj_step`` (the model's integrator, zero controls)."""
        mujoco.mj_step(self.model, self.data)

    def refresh(self) -> None:
        """Recompute positions and energy at the current state (``mj_forward``)."""
        mujoco.mj_forward(self.model, self.data)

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
