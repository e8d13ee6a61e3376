"""Named reference problems with known answers, shared by the test modules.

* :func:`paper_grasp` - the two-finger planar grasp of the paper's Sec. VIII (``paper-sec8``), and
  :func:`paper_known_answers` - its J, G_O, contact points, q0 and closure dimensions derived by
  hand from the geometry (finger 1 at 135 / -90 deg, links 0.1 m, finger 2 root at (0.15, 0)),
  without calling the library.
* :func:`allegro_grasp` - the Allegro right hand (example-robot-data) with contacts on the
  proximal, middle and distal phalanges, on fingertip links and on the palm (``palm_link``).
* :func:`mixed_joint_hand` - a programmatic spatial hand whose configuration space is not a vector
  space (spherical and continuous joints, nq != nv), so finite differences must use
  ``pin.integrate``; :func:`continuous_planar_hand` - its planar counterpart.
* :func:`single_joint_hand` - a one-joint hand (M = 1), where eigenpy returns Jacobians as (6,).
* :func:`random_configuration` - a reproducible random q for any hand.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from hybrid_grasp import Contact, Grasp, HandModel, RigidObject, load_scenario

# ---------------------------------------------------------------------- the paper, Sec. VIII
PAPER_LINK = 0.1  # [m] every link of both fingers
PAPER_FINGER2_ROOT = np.array([0.15, 0.0])  # [m] world position of finger 2's first joint
PAPER_Q1_DEG, PAPER_Q2_DEG = 135.0, -90.0  # finger 1's joints [deg]
PAPER_OBJECT_WIDTH = 0.1  # [m] along x
PAPER_OBJECT_HEIGHT = 0.075 * math.sqrt(2.0)  # [m] along y
PAPER_OBJECT_MASS = 0.408  # [kg]
PAPER_MU = 0.3


def _z_cross(r: np.ndarray) -> np.ndarray:
    """z x r for an in-plane vector r (2,): the velocity of a point at r about a unit z rotation."""
    return np.array([-r[1], r[0]])


def _unit(angle_deg: float) -> np.ndarray:
    a = math.radians(angle_deg)
    return np.array([math.cos(a), math.sin(a)])


def paper_finger2_ik(target: np.ndarray) -> tuple[float, float]:
    """Closed-form elbow-out IK of finger 2 (two links of 0.1 m) putting its tip at ``target``.

    Law of cosines: cos q4 = (r^2 - l1^2 - l2^2) / (2 l1 l2); elbow-out is the solution q4 > 0;
    q3 = atan2(r_y, r_x) - atan2(l2 sin q4, l1 + l2 cos q4). Returns (q3, q4) [rad].
    """
    l1 = l2 = PAPER_LINK
    r = np.asarray(target, float) - PAPER_FINGER2_ROOT
    cos_q4 = (r @ r - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    q4 = math.acos(cos_q4)
    q3 = math.atan2(r[1], r[0]) - math.atan2(l2 * math.sin(q4), l1 + l2 * math.cos(q4))
    return q3, q4


@dataclass(frozen=True)
class PaperAnswers:
    """The paper's grasp derived by hand (world axes, Sigma_O at the world origin).

    Attributes:
        q0: (4,) [rad] finger 1 at (135, -90) deg, finger 2 from :func:`paper_finger2_ik`.
        points: (3, 2) C11, C12, C21 [m].
        normals: (3, 2) inward unit normals.
        joints: (4, 2) world positions of the four joints at q0 [m].
        J: (6, 4) columns z x (p_C - p_joint) restricted to x, y, for the joints moving the
            contact.
        G_O: (3, 6) blocks [I; -r_y, r_x] with r = p_C - p_O.
        center_of_gravity: (2,) [m].
        dims: closure dimensions of Sec. VIII (rank J = 4, rank G_O = 3, a~ = 1, p = 2, ...).
    """

    q0: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    joints: np.ndarray
    J: np.ndarray
    G_O: np.ndarray
    center_of_gravity: np.ndarray
    dims: dict


@functools.cache
def paper_known_answers() -> PaperAnswers:
    """J, G_O and the contact geometry of Sec. VIII from first principles (no library call)."""
    l = PAPER_LINK
    q1, q2 = math.radians(PAPER_Q1_DEG), math.radians(PAPER_Q2_DEG)
    # Finger 1: C11 is 0.025 m along link 1 (at 135 deg), C12 is 0.075 m along link 2 (at 45 deg).
    p_j1 = np.zeros(2)
    p_j2 = l * _unit(PAPER_Q1_DEG)
    c11 = 0.025 * _unit(PAPER_Q1_DEG)
    c12 = p_j2 + 0.075 * _unit(PAPER_Q1_DEG + PAPER_Q2_DEG)
    # The object's left face is the vertical segment C11-C12 (both at x = -0.025/sqrt(2)); its right
    # face is 0.1 m further; finger 2's tip C21 touches it at y = 0.1 (the paper's third point).
    c21 = np.array([c11[0] + PAPER_OBJECT_WIDTH, 0.1])
    q3, q4 = paper_finger2_ik(c21)
    p_j3 = PAPER_FINGER2_ROOT.copy()
    p_j4 = p_j3 + l * np.array([math.cos(q3), math.sin(q3)])
    points = np.array([c11, c12, c21])
    s = 1.0 / math.sqrt(2.0)
    normals = np.array([[s, s], [s, -s], [-1.0, 0.0]])
    J = np.zeros((6, 4))
    J[0:2, 0] = _z_cross(c11 - p_j1)
    J[2:4, 0] = _z_cross(c12 - p_j1)
    J[2:4, 1] = _z_cross(c12 - p_j2)
    J[4:6, 2] = _z_cross(c21 - p_j3)
    J[4:6, 3] = _z_cross(c21 - p_j4)
    G_O = np.zeros((3, 6))
    for i, r in enumerate(points):  # p_O = 0
        G_O[:, 2 * i : 2 * i + 2] = [[1.0, 0.0], [0.0, 1.0], [-r[1], r[0]]]
    cog = np.array([c11[0] + PAPER_OBJECT_WIDTH / 2, (c11[1] + c12[1]) / 2])
    # M = 4 joints, L = 3 contacts of d = 2 rows, D = 3; J and G_O have full column / row rank, so
    # dim ker J^T = Ld - 4 = 2 and dim ker G_O = Ld - 3 = 3. The object can only rotate about
    # Sigma_O (a = a~ = 1, no redundant finger motion); the structure holds p = D - a~ = 2 force
    # directions; internal forces: b = 1 by eq. (33) and b' = 3, the paper's f~_1..3 (Fig. 3).
    dims = {"M": 4, "Ld": 6, "D": 3, "rank_J": 4, "rank_G_O": 3, "dim_ker_J": 0,
            "dim_ker_J_T": 2, "dim_ker_G_O": 3, "a": 1, "a_tilde": 1, "p": 2, "b": 1, "b_ext": 3,
            "dim_hyperstatic": 0}
    for array in (points, normals, J, G_O, cog):
        array.setflags(write=False)
    q0 = np.array([q1, q2, q3, q4])
    q0.setflags(write=False)
    return PaperAnswers(q0, points, normals, np.array([p_j1, p_j2, p_j3, p_j4]), J, G_O, cog, dims)


def paper_grasp() -> tuple[Grasp, np.ndarray]:
    """The Sec. VIII grasp as the built-in scenario ``paper-sec8`` declares it, and its q0."""
    scenario = load_scenario("paper-sec8")
    return scenario.grasp(), scenario.q0.copy()


# ---------------------------------------------------------------------- the Allegro right hand
@functools.cache
def allegro_hand() -> HandModel:
    """The Allegro right hand of example-robot-data (16 revolute joints, spatial)."""
    return HandModel.from_urdf("allegro_right_hand")


def _n(*xyz: float) -> list[float]:
    v = np.array(xyz, float)
    return (v / np.linalg.norm(v)).tolist()


#: Contacts declared in link frames: (link, point [m], normal), in allegro_grasp's order.
#: Index finger: link_0.0 base, link_1.0 proximal, link_2.0 middle, link_3.0 distal (+ _tip).
ALLEGRO_CONTACTS: tuple[tuple[str, list[float], list[float]], ...] = (
    ("link_1.0", [0.004, 0.010, 0.020], _n(1.0, 0.1, 0.2)),  # index proximal
    ("link_2.0", [0.006, -0.004, 0.015], _n(1.0, -0.2, 0.1)),  # index middle
    ("link_3.0", [0.008, 0.002, 0.010], _n(1.0, 0.0, 0.3)),  # index distal
    ("palm_link", [0.010, 0.020, -0.030], _n(1.0, 0.0, 0.0)),  # palm: zero J rows
    ("link_3.0_tip", [0.003, 0.0, 0.004], _n(0.5, 0.0, 1.0)),  # index tip (merged body)
    ("link_15.0_tip", [0.002, 0.003, 0.002], _n(0.0, 0.3, 1.0)),  # thumb tip
    ("link_14.0", [0.005, 0.005, 0.020], _n(0.8, 0.6, 0.0)),  # thumb middle
    ("link_5.0", [0.007, 0.000, 0.025], _n(1.0, 0.0, -0.1)),  # middle finger proximal
    ("link_6.0", [0.007, 0.001, 0.018], _n(1.0, 0.3, 0.0)),  # middle finger middle
    ("link_11.0_tip", [0.0, -0.002, 0.003], _n(0.1, 0.1, 1.0)),  # ring finger tip
    ("link_3.0", [0.008, -0.004, 0.020], _n(1.0, 0.2, -0.3)),  # a second contact on index distal
    ("palm_link", [0.010, -0.030, 0.050], _n(1.0, 0.2, 0.0)),  # a second palm contact
    ("link_13.0", [0.004, 0.0, 0.010], _n(0.0, 1.0, 0.2)),  # thumb proximal
)
ALLEGRO_PALM = "palm_link"


def allegro_q0() -> np.ndarray:
    """A configuration within the joint limits: 30 % of the way from each lower to upper limit."""
    model = allegro_hand().model
    return model.lowerPositionLimit + 0.3 * (model.upperPositionLimit - model.lowerPositionLimit)


def allegro_object() -> RigidObject:
    """A 0.1 kg box near the palm, rotated about an arbitrary axis, Sigma_O away from G."""
    rotation = pin.rpy.rpyToMatrix(0.3, -0.2, 0.7)
    return RigidObject.create(0.1, center_of_gravity=[0.05, 0.0, 0.08], size=[0.05, 0.06, 0.07],
                              rotation=rotation, frame_origin=[0.04, 0.01, 0.06])


def allegro_grasp(n_contacts: int) -> tuple[Grasp, np.ndarray]:
    """An Allegro grasp with the first ``n_contacts`` (1..13) of :data:`ALLEGRO_CONTACTS`, and q0.

    The contacts are declared in their links' frames; they are kinematic test points, not a
    physically believable grasp.
    """
    if not 1 <= n_contacts <= len(ALLEGRO_CONTACTS):
        raise ValueError(f"n_contacts must be in 1..{len(ALLEGRO_CONTACTS)}, got {n_contacts}")
    contacts = [
        Contact(link, point, normal, 0.5, frame="link", name=f"A{i}")
        for i, (link, point, normal) in enumerate(ALLEGRO_CONTACTS[:n_contacts])
    ]
    q0 = allegro_q0()
    return Grasp(allegro_hand(), allegro_object(), contacts, q0), q0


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


def mixed_joint_hand() -> HandModel:
    """A spatial 4-joint chain: spherical (nq 4), continuous about y (nq 2), unaligned prismatic,
    continuous about z. nq = 9, nv = 6; configuration space not a vector space."""
    model = pin.Model()
    model.addFrame(pin.Frame("palm", 0, 0, pin.SE3.Identity(), pin.FrameType.BODY))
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
    return HandModel(model, "spatial")


def continuous_planar_hand() -> HandModel:
    """A planar 3-link chain of continuous joints about z (nq = 6, nv = 3), root at the origin."""
    model = pin.Model()
    model.addFrame(pin.Frame("palm", 0, 0, pin.SE3.Identity(), pin.FrameType.BODY))
    parent = 0
    for k, length in enumerate((0.0, 0.08, 0.06)):
        placement = pin.SE3(np.eye(3), np.array([length, 0.0, 0.0]))
        parent = _add_link(model, parent, pin.JointModelRUBZ(), f"link{k + 1}", placement, 0.02,
                           np.array([0.03, 0.0, 0.0]))
    return HandModel(model, "planar")


def single_joint_hand(mode: str = "planar") -> HandModel:
    """One revolute joint about z at (0.02, 0.01, 0) carrying a rod (M = 1)."""
    model = pin.Model()
    model.addFrame(pin.Frame("palm", 0, 0, pin.SE3.Identity(), pin.FrameType.BODY))
    _add_link(model, 0, pin.JointModelRZ(), "link1",
              pin.SE3(np.eye(3), np.array([0.02, 0.01, 0.0])), 0.02, np.array([0.03, 0.0, 0.0]))
    return HandModel(model, mode)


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


def _programmatic_object(mode: str) -> RigidObject:
    if mode == "planar":
        return RigidObject.create(0.2, center_of_gravity=[0.09, 0.05], size=[0.04, 0.03],
                                  rotation=0.4, frame_origin=[0.07, 0.02])
    return RigidObject.create(0.2, center_of_gravity=[0.05, 0.02, 0.15], size=[0.04, 0.03, 0.05],
                              rotation=pin.rpy.rpyToMatrix(-0.4, 0.1, 1.1),
                              frame_origin=[0.03, 0.0, 0.12])


def mixed_joint_grasp() -> tuple[Grasp, np.ndarray]:
    """:func:`mixed_joint_hand` with a contact on every link, two on link4 and one on the palm."""
    hand = mixed_joint_hand()
    specs = [("link1", [0.01, 0.0, 0.02]), ("link2", [0.0, 0.02, 0.03]),
             ("link3", [0.01, 0.01, 0.0]), ("link4", [0.02, 0.0, 0.01]),
             ("link4", [-0.01, 0.015, 0.03]), ("palm", [0.0, 0.03, 0.0])]
    contacts = [Contact(link, point, _n(1.0, 0.5 * k, -0.2), 0.4, frame="link")
                for k, (link, point) in enumerate(specs)]
    q0 = random_configuration(hand, 100)
    return Grasp(hand, _programmatic_object("spatial"), contacts, q0), q0


def continuous_planar_grasp() -> tuple[Grasp, np.ndarray]:
    """:func:`continuous_planar_hand` with one contact per link (link frames)."""
    hand = continuous_planar_hand()
    contacts = [Contact(f"link{k}", [0.03, 0.005 * k], _n(0.0, 1.0), 0.4, frame="link")
                for k in (1, 2, 3)]
    q0 = random_configuration(hand, 200)
    return Grasp(hand, _programmatic_object("planar"), contacts, q0), q0


def single_joint_grasp(mode: str = "planar") -> tuple[Grasp, np.ndarray]:
    """:func:`single_joint_hand` with a contact 0.05 m along the rod (link frame); q0 = 0.3 rad."""
    hand = single_joint_hand(mode)
    point = [0.05, 0.0] if mode == "planar" else [0.05, 0.0, 0.01]
    normal = [0.0, 1.0] if mode == "planar" else [0.0, 1.0, 0.0]
    q0 = np.array([0.3])
    contact = Contact("link1", point, normal, 0.4, frame="link")
    return Grasp(hand, _programmatic_object(mode), [contact], q0), q0
