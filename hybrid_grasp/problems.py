"""A registry of named grasp problems, shared by the tests, the benchmarks and the examples.

After mink's benchmark scenes and robot_descriptions' registry: each :class:`Problem` has a key, a
description and a builder; :func:`load_problem` builds a new :class:`~hybrid_grasp.grasp.Grasp`
(its q0 and initial object pose included). ``PROBLEMS`` lists them:

``paper``               the two-finger planar grasp of the paper's Sec. VIII (``paper-sec8``):
                        M = 4, L = 3, a~ = 1, p = 2.
``allegro-envelope``    the built-in Allegro scenario: palm, index proximal, middle-finger middle
                        phalanx, thumb tip hold a block (M = 16, L = 4, a~ = 2, p = 4).
``allegro-4``           Allegro right hand: the palm and the distal phalanges of thumb, index and
                        middle finger, at a slightly closed posture (L = 4, a~ = 3, p = 3).
``allegro-8``           two contacts on each distal phalanx (L = 8, a~ = 2, hyperstatic).
``allegro-12``          three collinear contacts on each distal phalanx (L = 12, a~ = 2,
                        hyperstatic).
``allegro-hybrid``      contacts on two proximal phalanges and two fingertips (a~ = 4, p = 2,
                        b' = 6, redundant).
``allegro-active``      three fingertips (a~ = 6, p = 0).
``allegro-links``       kinematic test points on every phalanx level and the palm, declared in link
                        frames (option ``contacts``, 1..13): not a physically believable grasp.
``spatial-30x40``       a synthetic spatial hand of 6 fingers x 5 revolute joints with 40 contacts
                        on every link and the palm (a~ = 0), for scaling.
``mixed-joint``         a spatial chain of spherical, continuous and unaligned prismatic joints
                        (nq = 9 != nv = 6), a contact on every link, two on the last, one on the
                        palm.
``continuous-planar``   a planar chain of three continuous joints (nq = 6, nv = 3).
``single-joint``        one revolute joint (M = 1), planar or spatial (option ``mode``).
``three-link-planar``   a planar hand of two 3-link fingers holding a rotated box with two contacts
                        on one finger and a fingertip on a face: a poor grasp whose friction design
                        turns infeasible along its motion (the maximum-margin fallback's case).

Why several contacts per link for the larger Allegro problems: a point contact removes 3 of the 22
degrees of freedom of hand (M = 16) and object (D = 6); two contacts on one link remove only 5 (the
pair can still turn about the line through both), three collinear ones also 5. Eight or twelve
contacts on distinct phalanges leave a~ = 0, a power grasp with nothing to move. And since
Ld = 3 L > M + D = 22 for L >= 8, those grasps are necessarily hyperstatic.

Builders take ``gravity`` (False: zero gravity) and the options named above.
"""

from __future__ import annotations

import functools
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .contacts import Contact
from .exceptions import ConfigurationError
from .grasp import Grasp
from .hand import HandModel
from .rigid_object import RigidObject
from .scenario import load_scenario


@dataclass(frozen=True)
class Problem:
    """A named grasp problem: its key, a one-line description, and a builder of new grasps."""

    key: str
    description: str
    build: Callable[..., Grasp]


#: A slightly closed Allegro posture [rad] (index, thumb, middle, ring; 4 joints each, Pinocchio
#: order).
ALLEGRO_Q0 = np.array([0.1, 0.6, 0.5, 0.4, 1.0, 0.4, 0.5, 0.6,
                       0.0, 0.7, 0.6, 0.5, -0.1, 0.3, 0.3, 0.3])
ALLEGRO_Q0.setflags(write=False)
#: The distal phalanx of each Allegro finger (its tip link is merged into it by Pinocchio).
ALLEGRO_DISTAL = {"index": "link_3.0", "thumb": "link_15.0", "middle": "link_7.0",
                  "ring": "link_11.0"}


def _unit(*xyz: float) -> list[float]:
    v = np.array(xyz, float)
    return (v / np.linalg.norm(v)).tolist()


def _hand_with_gravity(hand: HandModel, gravity: bool) -> HandModel:
    if gravity:
        return hand
    return HandModel(hand.model, hand.mode, gravity=np.zeros(3), urdf_path=hand.urdf_path)


@functools.cache
def _urdf_hand(source: str, mode: str, gravity: bool) -> HandModel:
    return _hand_with_gravity(HandModel.from_urdf(source, mode), gravity)


def box_around(points: np.ndarray, mass: float, margin: float = 0.004) -> RigidObject:
    """A uniform world-aligned box centred on the points' centroid, reaching every point
    (points (L, 3) [m], mass [kg], margin [m] beyond the farthest point on each axis)."""
    centre = points.mean(axis=0)
    half = np.abs(points - centre).max(axis=0) + margin
    return RigidObject.create(mass, center_of_gravity=centre, size=(2.0 * half).tolist())


def grasp_at_link_points(hand: HandModel, q0: np.ndarray,
                         specs: Sequence[tuple[str, Sequence[float]]], mass: float,
                         mu: float, obj: RigidObject | None = None) -> Grasp:
    """Contacts at link points (link, point in the link frame [m]) read in the world at q0, each
    normal pointing from its contact to the contacts' centroid; the object is ``obj`` or a box
    around the contacts (:func:`box_around`)."""
    points = np.array([hand.link_pose(q0, link).act(np.asarray(p, float)) for link, p in specs])
    centre = points.mean(axis=0)
    contacts = [Contact(link, p.tolist(), ((centre - p) / np.linalg.norm(centre - p)).tolist(), mu,
                        name=f"C{i}:{link}")
                for i, ((link, _), p) in enumerate(zip(specs, points, strict=True))]
    return Grasp(hand, box_around(points, mass) if obj is None else obj, contacts, q0)


# ---------------------------------------------------------------------- the built-in scenarios
def _scenario_grasp(name: str, gravity: bool = True) -> Grasp:
    scenario = load_scenario(name)
    hand = _hand_with_gravity(scenario.hand, gravity)
    return Grasp(hand, scenario.object, scenario.contacts, scenario.q0)


# ---------------------------------------------------------------------- the Allegro hand
_ALLEGRO_SCENES = {
    4: (("palm_link", (0.01, 0.0, -0.03)),
        (ALLEGRO_DISTAL["thumb"], (0.0, 0.0, 0.03)),
        (ALLEGRO_DISTAL["index"], (0.0, 0.0, 0.02)),
        (ALLEGRO_DISTAL["middle"], (0.0, 0.0, 0.02))),
    8: tuple((link, (0.0, 0.0, z)) for link in ALLEGRO_DISTAL.values() for z in (0.01, 0.025)),
    12: tuple((link, (0.0, 0.0, z)) for link in ALLEGRO_DISTAL.values()
              for z in (0.005, 0.015, 0.025)),
}


def _allegro_scene(n: int, gravity: bool = True) -> Grasp:
    return grasp_at_link_points(_urdf_hand("allegro_right_hand", "spatial", gravity), ALLEGRO_Q0,
                                _ALLEGRO_SCENES[n], mass=0.2, mu=0.8)


_ALLEGRO_KINDS = {
    "hybrid": (("link_1.0", (0.0, 0.0, 0.03)), ("link_15.0_tip", (0.0, 0.0, 0.0)),
               ("link_7.0_tip", (0.0, 0.0, 0.0)), ("link_9.0", (0.0, 0.0, 0.02))),
    "active": (("link_3.0_tip", (0.0, 0.0, 0.0)), ("link_15.0_tip", (0.0, 0.0, 0.0)),
               ("link_7.0_tip", (0.0, 0.0, 0.0))),
}


def _allegro_kind(kind: str, gravity: bool = True, q0=None, mu: float = 0.8) -> Grasp:
    """A 0.2 kg box centred on the contacts' centroid, rotated by rpy (0.3, -0.2, 0.5), with
    Sigma_O 2.7 cm from G; normals toward the centroid."""
    hand = _urdf_hand("allegro_right_hand", "spatial", gravity)
    q0 = ALLEGRO_Q0.copy() if q0 is None else np.asarray(q0, float)
    specs = _ALLEGRO_KINDS[kind]
    points = np.array([hand.link_pose(q0, link).act(np.array(p)) for link, p in specs])
    centre = points.mean(axis=0)
    obj = RigidObject.create(0.2, center_of_gravity=centre, size=[0.05, 0.06, 0.04],
                             rotation=pin.rpy.rpyToMatrix(0.3, -0.2, 0.5),
                             frame_origin=centre + np.array([0.01, -0.02, 0.015]))
    contacts = [Contact(link, p.tolist(), ((centre - p) / np.linalg.norm(centre - p)).tolist(),
                        mu) for (link, _), p in zip(specs, points, strict=True)]
    return Grasp(hand, obj, contacts, q0)


#: Kinematic test points declared in link frames: (link, point [m], normal).
ALLEGRO_LINK_POINTS: tuple[tuple[str, list[float], list[float]], ...] = (
    ("link_1.0", [0.004, 0.010, 0.020], _unit(1.0, 0.1, 0.2)),  # index proximal
    ("link_2.0", [0.006, -0.004, 0.015], _unit(1.0, -0.2, 0.1)),  # index middle
    ("link_3.0", [0.008, 0.002, 0.010], _unit(1.0, 0.0, 0.3)),  # index distal
    ("palm_link", [0.010, 0.020, -0.030], _unit(1.0, 0.0, 0.0)),  # palm: zero J rows
    ("link_3.0_tip", [0.003, 0.0, 0.004], _unit(0.5, 0.0, 1.0)),  # index tip (merged body)
    ("link_15.0_tip", [0.002, 0.003, 0.002], _unit(0.0, 0.3, 1.0)),  # thumb tip
    ("link_14.0", [0.005, 0.005, 0.020], _unit(0.8, 0.6, 0.0)),  # thumb middle
    ("link_5.0", [0.007, 0.000, 0.025], _unit(1.0, 0.0, -0.1)),  # middle finger proximal
    ("link_6.0", [0.007, 0.001, 0.018], _unit(1.0, 0.3, 0.0)),  # middle finger middle
    ("link_11.0_tip", [0.0, -0.002, 0.003], _unit(0.1, 0.1, 1.0)),  # ring finger tip
    ("link_3.0", [0.008, -0.004, 0.020], _unit(1.0, 0.2, -0.3)),  # a second contact on index distal
    ("palm_link", [0.010, -0.030, 0.050], _unit(1.0, 0.2, 0.0)),  # a second palm contact
    ("link_13.0", [0.004, 0.0, 0.010], _unit(0.0, 1.0, 0.2)),  # thumb proximal
)


def _allegro_links(contacts: int = 13, gravity: bool = True) -> Grasp:
    """The first ``contacts`` of :data:`ALLEGRO_LINK_POINTS` on the Allegro hand at 30 % of each
    joint's range; a 0.1 kg box rotated about an arbitrary axis, Sigma_O away from G."""
    if not 1 <= contacts <= len(ALLEGRO_LINK_POINTS):
        raise ConfigurationError("contacts", contacts,
                                 f"an integer in 1..{len(ALLEGRO_LINK_POINTS)}")
    hand = _urdf_hand("allegro_right_hand", "spatial", gravity)
    model = hand.model
    q0 = model.lowerPositionLimit + 0.3 * (model.upperPositionLimit - model.lowerPositionLimit)
    obj = RigidObject.create(0.1, center_of_gravity=[0.05, 0.0, 0.08], size=[0.05, 0.06, 0.07],
                             rotation=pin.rpy.rpyToMatrix(0.3, -0.2, 0.7),
                             frame_origin=[0.04, 0.01, 0.06])
    declared = [Contact(link, point, normal, 0.5, frame="link", name=f"A{i}")
                for i, (link, point, normal) in enumerate(ALLEGRO_LINK_POINTS[:contacts])]
    return Grasp(hand, obj, declared, q0)


# ---------------------------------------------------------------------- the synthetic hand
SYNTHETIC_FINGERS = 6
SYNTHETIC_JOINTS_PER_FINGER = 5
SYNTHETIC_LINK_LENGTH = 0.03  # [m]
SYNTHETIC_LINK_MASS = 0.02  # [kg]
SYNTHETIC_PALM_RADIUS = 0.05  # [m]
#: Palm contact points [m] (on the palm's top face, z = 0).
SYNTHETIC_PALM_POINTS = ((0.015, 0.0, 0.0), (-0.015, 0.0, 0.0), (0.0, 0.015, 0.0),
                         (0.0, -0.015, 0.0))


def synthetic_hand_urdf(fingers: int = SYNTHETIC_FINGERS,
                        joints_per_finger: int = SYNTHETIC_JOINTS_PER_FINGER) -> str:
    """URDF text of a spatial hand: ``fingers`` chains of revolute joints on a circle of the palm.

    Finger k is rooted at angle 2 pi k / fingers on a circle of radius 0.05 m, pointing up (+z);
    its joint axes alternate between the finger's tangential (flexion, local y) and radial
    (abduction, local x) directions; links are uniform rods of 0.03 m and 0.02 kg along local z.
    """
    length, mass, radius = SYNTHETIC_LINK_LENGTH, SYNTHETIC_LINK_MASS, 0.004
    i_axial = 0.5 * mass * radius**2
    i_transverse = mass * (3 * radius**2 + length**2) / 12.0
    inertial = (
        f'<inertial><origin xyz="0 0 {length / 2}" rpy="0 0 0"/><mass value="{mass}"/>'
        f'<inertia ixx="{i_transverse}" ixy="0" ixz="0" iyy="{i_transverse}" iyz="0" '
        f'izz="{i_axial}"/></inertial>'
    )
    lines = ['<?xml version="1.0"?>', '<robot name="synthetic_spatial_hand">',
             '<link name="palm"/>']
    for k in range(fingers):
        angle = 2.0 * np.pi * k / fingers
        parent = "palm"
        for j in range(joints_per_finger):
            link = f"finger{k}_link{j}"
            if j == 0:
                x, y = SYNTHETIC_PALM_RADIUS * np.cos(angle), SYNTHETIC_PALM_RADIUS * np.sin(angle)
                origin = f'<origin xyz="{x} {y} 0" rpy="0 0 {angle}"/>'
            else:
                origin = f'<origin xyz="0 0 {length}" rpy="0 0 0"/>'
            axis = "0 1 0" if j % 2 == 0 else "1 0 0"
            lines.append(f'<link name="{link}">{inertial}</link>')
            lines.append(
                f'<joint name="finger{k}_joint{j}" type="revolute"><parent link="{parent}"/>'
                f'<child link="{link}"/>{origin}<axis xyz="{axis}"/>'
                '<limit lower="-3.14" upper="3.14" effort="10" velocity="10"/></joint>'
            )
            parent = link
    lines.append("</robot>")
    return "\n".join(lines)


@functools.cache
def _synthetic_hand(gravity: bool) -> HandModel:
    path = Path(tempfile.mkdtemp(prefix="hybrid_grasp_synthetic_")) / "synthetic_hand.urdf"
    path.write_text(synthetic_hand_urdf())
    return _hand_with_gravity(HandModel.from_urdf(path, "spatial"), gravity)


def _synthetic(gravity: bool = True) -> Grasp:
    """30 joints, 40 contacts: one on every link at 2/3 of its length, a second one on each distal
    link at 1/3, and four on the palm; fingers flexed inward, a little alternating abduction."""
    hand = _synthetic_hand(gravity)
    q0 = np.array([-0.35 if j % 2 == 0 else 0.05 * (-1) ** (k + j)
                   for k in range(SYNTHETIC_FINGERS) for j in range(SYNTHETIC_JOINTS_PER_FINGER)])
    length = SYNTHETIC_LINK_LENGTH
    specs = []
    for k in range(SYNTHETIC_FINGERS):
        specs += [(f"finger{k}_link{j}", (0.0, 0.0, 2.0 * length / 3.0))
                  for j in range(SYNTHETIC_JOINTS_PER_FINGER)]
        specs.append((f"finger{k}_link{SYNTHETIC_JOINTS_PER_FINGER - 1}",
                      (0.0, 0.0, length / 3.0)))
    specs += [("palm", p) for p in SYNTHETIC_PALM_POINTS]
    return grasp_at_link_points(hand, q0, specs, mass=0.3, mu=0.8)


# ---------------------------------------------------------------------- programmatic hands
def _add_link(model: pin.Model, parent: int, joint: pin.JointModel, name: str,
              placement: pin.SE3, mass: float, lever: np.ndarray) -> int:
    """Append a joint and a rod-like body (link frame ``name``); returns the joint id."""
    joint_id = model.addJoint(parent, joint, placement, f"{name}_joint")
    joint_frame = model.addJointFrame(joint_id, -1)
    inertia = pin.Inertia(mass, lever, np.diag([2e-5, 3e-5, 4e-5]))
    model.appendBodyToJoint(joint_id, inertia, pin.SE3.Identity())
    model.addBodyFrame(name, joint_id, pin.SE3.Identity(), joint_frame)
    return joint_id


def _palm_model() -> pin.Model:
    model = pin.Model()
    model.addFrame(pin.Frame("palm", 0, 0, pin.SE3.Identity(), pin.FrameType.BODY))
    return model


def random_configuration(hand: HandModel, seed: int) -> np.ndarray:
    """A reproducible random q: uniform within the joint limits when they are all bounded and the
    configuration space is a vector space, else ``pin.integrate`` from neutral by a random step."""
    rng = np.random.default_rng(seed)
    model = hand.model
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    bounded = np.all(np.abs(lower) < 1e3) and np.all(np.abs(upper) < 1e3)  # Pinocchio: +-1.8e308
    if hand.nq == hand.nv and bounded:
        return lower + rng.uniform(size=hand.nq) * (upper - lower)
    return pin.integrate(model, hand.neutral(), rng.uniform(-1.5, 1.5, size=hand.nv))


def mixed_joint_hand(gravity: bool = True) -> HandModel:
    """A spatial 4-joint chain: spherical (nq 4), continuous about y (nq 2), unaligned prismatic,
    continuous about z. nq = 9, nv = 6; configuration space not a vector space."""
    model = _palm_model()
    offset = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.05]))
    j1 = _add_link(model, 0, pin.JointModelSpherical(), "link1", offset, 0.05,
                   np.array([0.0, 0.0, 0.03]))
    j2 = _add_link(model, j1, pin.JointModelRUBY(), "link2",
                   pin.SE3(pin.utils.rotate("x", 0.4), np.array([0.0, 0.01, 0.06])), 0.04,
                   np.array([0.02, 0.0, 0.03]))
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    j3 = _add_link(model, j2, pin.JointModelPrismaticUnaligned(axis), "link3",
                   pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.05])), 0.03,
                   np.array([0.0, 0.01, 0.02]))
    _add_link(model, j3, pin.JointModelRUBZ(), "link4",
              pin.SE3(pin.utils.rotate("y", -0.3), np.array([0.02, 0.0, 0.04])), 0.02,
              np.array([0.01, 0.0, 0.02]))
    return HandModel(model, "spatial", gravity=None if gravity else np.zeros(3))


def continuous_planar_hand(gravity: bool = True) -> HandModel:
    """A planar 3-link chain of continuous joints about z (nq = 6, nv = 3), root at the origin."""
    model = _palm_model()
    parent = 0
    for k, length in enumerate((0.0, 0.08, 0.06)):
        placement = pin.SE3(np.eye(3), np.array([length, 0.0, 0.0]))
        parent = _add_link(model, parent, pin.JointModelRUBZ(), f"link{k + 1}", placement, 0.02,
                           np.array([0.03, 0.0, 0.0]))
    return HandModel(model, "planar", gravity=None if gravity else np.zeros(3))


def single_joint_hand(mode: str = "planar", gravity: bool = True) -> HandModel:
    """One revolute joint about z at (0.02, 0.01, 0) carrying a rod (M = 1)."""
    model = _palm_model()
    _add_link(model, 0, pin.JointModelRZ(), "link1",
              pin.SE3(np.eye(3), np.array([0.02, 0.01, 0.0])), 0.02, np.array([0.03, 0.0, 0.0]))
    return HandModel(model, mode, gravity=None if gravity else np.zeros(3))


def _programmatic_object(mode: str) -> RigidObject:
    if mode == "planar":
        return RigidObject.create(0.2, center_of_gravity=[0.09, 0.05], size=[0.04, 0.03],
                                  rotation=0.4, frame_origin=[0.07, 0.02])
    return RigidObject.create(0.2, center_of_gravity=[0.05, 0.02, 0.15], size=[0.04, 0.03, 0.05],
                              rotation=pin.rpy.rpyToMatrix(-0.4, 0.1, 1.1),
                              frame_origin=[0.03, 0.0, 0.12])


def _mixed_joint(gravity: bool = True) -> Grasp:
    hand = mixed_joint_hand(gravity)
    specs = [("link1", [0.01, 0.0, 0.02]), ("link2", [0.0, 0.02, 0.03]),
             ("link3", [0.01, 0.01, 0.0]), ("link4", [0.02, 0.0, 0.01]),
             ("link4", [-0.01, 0.015, 0.03]), ("palm", [0.0, 0.03, 0.0])]
    contacts = [Contact(link, point, _unit(1.0, 0.5 * k, -0.2), 0.4, frame="link")
                for k, (link, point) in enumerate(specs)]
    return Grasp(hand, _programmatic_object("spatial"), contacts, random_configuration(hand, 100))


def _continuous_planar(gravity: bool = True) -> Grasp:
    hand = continuous_planar_hand(gravity)
    contacts = [Contact(f"link{k}", [0.03, 0.005 * k], _unit(0.0, 1.0), 0.4, frame="link")
                for k in (1, 2, 3)]
    return Grasp(hand, _programmatic_object("planar"), contacts, random_configuration(hand, 200))


def _single_joint(mode: str = "planar", gravity: bool = True) -> Grasp:
    hand = single_joint_hand(mode, gravity)
    point = [0.05, 0.0] if mode == "planar" else [0.05, 0.0, 0.01]
    normal = [0.0, 1.0] if mode == "planar" else [0.0, 1.0, 0.0]
    contact = Contact("link1", point, normal, 0.4, frame="link")
    return Grasp(hand, _programmatic_object(mode), [contact], np.array([0.3]))


# ---------------------------------------------------------------------- a poor planar grasp
def _reach(hand: HandModel, q: np.ndarray, link: str, target: np.ndarray,
           joints: Sequence[int], iterations: int = 50) -> np.ndarray:
    """q with the point of ``link``'s frame at ``target`` (3,) [m], moving only ``joints`` (velocity
    indices): Gauss-Newton on the frame's position (for building problems, not for loops)."""
    model, data = hand.model, hand.model.createData()
    frame = hand.link_frame_id(link)
    q = np.array(q, float)
    for _ in range(iterations):
        pin.framesForwardKinematics(model, data, q)
        error = target - data.oMf[frame].translation
        if np.linalg.norm(error) < 1e-14:
            return q
        jacobian = pin.computeFrameJacobian(model, data, q, frame,
                                            pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
        step = np.zeros(model.nv)
        step[list(joints)] = np.linalg.lstsq(jacobian[:, list(joints)], error, rcond=None)[0]
        q = pin.integrate(model, q, step)
    raise ConfigurationError("target", target.tolist(), f"a point the link {link!r} can reach")


def _three_link_planar(gravity: bool = True, mu: float = 0.3) -> Grasp:
    """Two 3-link fingers (``urdf/three_link_planar.urdf``) and a 0.1 kg box (0.05 m wide) whose
    left corners rest on finger 1's links 2 and 3 (link normals) while finger 2's tip pushes its
    right face (the face's normal): two contacts on one finger, as in the paper's grasp, but on a
    longer finger whose third joint gives the object a second active direction."""
    hand = _urdf_hand("three_link_planar", "planar", gravity)
    q = np.radians([100.0, -40.0, -70.0, 90.0, 30.0, 30.0])
    first = {link: hand.link_pose(q, link) for link in ("finger1_link2", "finger1_link3")}
    corner_a = first["finger1_link2"].act(np.array([0.03, 0.0, 0.0]))
    corner_b = first["finger1_link3"].act(np.array([0.02, 0.0, 0.0]))
    along = (corner_b - corner_a) / np.linalg.norm(corner_b - corner_a)
    inward = np.array([along[1], -along[0], 0.0])  # perpendicular to the left face, toward +x
    if inward[0] < 0.0:
        inward = -inward
    width, height = 0.05, float(np.linalg.norm(corner_b - corner_a))
    centre = 0.5 * (corner_a + corner_b) + 0.5 * width * inward
    obj = RigidObject.create(0.1, center_of_gravity=centre[:2], size=[width, height],
                             rotation=float(np.arctan2(inward[1], inward[0])))
    push = corner_a + width * inward + 0.4 * (corner_b - corner_a)
    q = _reach(hand, q, "finger2_tip", push, joints=(3, 4, 5))

    def link_normal(link: str) -> np.ndarray:  # perpendicular to the rod, toward the box centre
        axis = first[link].rotation[:, 0]
        normal = np.array([-axis[1], axis[0], 0.0])
        return normal if normal @ (centre - first[link].translation) > 0.0 else -normal

    contacts = [
        Contact("finger1_link2", corner_a[:2].tolist(), link_normal("finger1_link2")[:2].tolist(),
                mu, name="C12"),
        Contact("finger1_link3", corner_b[:2].tolist(), link_normal("finger1_link3")[:2].tolist(),
                mu, name="C13"),
        Contact("finger2_tip", push[:2].tolist(), (-inward[:2]).tolist(), mu, name="C23"),
    ]
    return Grasp(hand, obj, contacts, q)


# ---------------------------------------------------------------------- the registry
PROBLEMS: dict[str, Problem] = {p.key: p for p in (
    Problem("paper", "paper Sec. VIII, planar (M=4, L=3)",
            functools.partial(_scenario_grasp, "paper-sec8")),
    Problem("allegro-envelope", "Allegro envelope scenario (M=16, L=4)",
            functools.partial(_scenario_grasp, "allegro-envelope")),
    Problem("allegro-4", "Allegro, palm + 3 distal (M=16, L=4)",
            functools.partial(_allegro_scene, 4)),
    Problem("allegro-8", "Allegro, 2 per distal (M=16, L=8)", functools.partial(_allegro_scene, 8)),
    Problem("allegro-12", "Allegro, 3 per distal (M=16, L=12)",
            functools.partial(_allegro_scene, 12)),
    Problem("allegro-hybrid", "Allegro, 2 proximal + 2 tips (a~=4, p=2)",
            functools.partial(_allegro_kind, "hybrid")),
    Problem("allegro-active", "Allegro, 3 fingertips (a~=6, p=0)",
            functools.partial(_allegro_kind, "active")),
    Problem("allegro-links", "Allegro, kinematic test points on every phalanx level",
            _allegro_links),
    Problem("spatial-30x40", "synthetic spatial (M=30, L=40)", _synthetic),
    Problem("mixed-joint", "spatial chain, spherical/continuous/prismatic (nq=9, nv=6)",
            _mixed_joint),
    Problem("continuous-planar", "planar chain of continuous joints (nq=6, nv=3)",
            _continuous_planar),
    Problem("single-joint", "one revolute joint (M=1)", _single_joint),
    Problem("three-link-planar", "two 3-link fingers, a poor grasp (two contacts on one finger)",
            _three_link_planar),
)}


def load_problem(key: str, **options) -> Grasp:
    """A new grasp of the named problem (see the module docstring for the keys and options)."""
    if key not in PROBLEMS:
        raise ConfigurationError("problem", key, "one of " + ", ".join(PROBLEMS))
    return PROBLEMS[key].build(**options)
