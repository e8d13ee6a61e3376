"""Known answers of the reference problems, derived by hand, shared by the test modules.

The grasps themselves come from the package's registry (:func:`hybrid_grasp.problems.load_problem`,
see ``tests/conftest.py``); what stays here is what the tests compute independently of the package:

* :func:`paper_known_answers` - J, G_O, contact points, q0 and closure dimensions of the paper's
  Sec. VIII grasp (``load_problem("paper")``, scenario ``paper-sec8``) derived by hand from the
  geometry (finger 1 at 135 / -90 deg, links 0.1 m, finger 2 root at (0.15, 0)), without calling
  the library; :func:`paper_finger2_ik` - the closed-form IK of its finger 2.
* constants of that grasp (``PAPER_*``) and the name of the Allegro hand's palm link.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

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


# ---------------------------------------------------------------------- the Allegro right hand
#: The Allegro hand's palm (example-robot-data): contacts on it have zero rows in J.
ALLEGRO_PALM = "palm_link"
