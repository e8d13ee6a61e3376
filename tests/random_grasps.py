"""Random grasps built from physical structure, for the property tests of the closure analysis.

A random hand is a fixed palm and N serial fingers of revolute joints: random axes and link offsets
in 3-D; axes along z and every point in the x-y plane in 2-D. Contacts sit on random links, the palm
included (a palm contact has zero rows in J), several per link allowed. The object frame Sigma_O has
a random origin p_O.

J (Ld, M) is computed analytically from eq. (2), independently of Pinocchio: the column of joint k
for a contact at p is ``axis_k x (p - o_k)`` (its first d entries) when the contact's link is
downstream of joint k on the same finger, zero otherwise. G_O (D, Ld) stacks the blocks
``[I; [r x]]`` (spatial) or ``[[1, 0], [0, 1], [-r_y, r_x]]`` (planar), r = p_C - p_O.

Kinds (what each one guarantees by construction; ``RandomGrasp.guaranteed`` lists the classes):

* ``generic``: random fingers and contacts, nothing guaranteed.
* ``redundant``: generic plus a finger without contacts, so ker J != 0.
* ``indeterminate``: planar, all contacts at one point; spatial, all on one line (or a single
  contact), so ker G_O^T != 0.
* ``hyperstatic``: generic plus two contacts on one link (the palm or a finger link): the pair of
  opposite forces along the line through them lies in ker J^T ∩ ker G_O.
* ``pivot``: one palm contact and one contact at the last link of each finger of >= d joints: the
  object can only rotate about the palm point (a~ = D - d, p = d), a hybrid grasp.
* ``active``: the pivot grasp without the palm contact: J has full row rank, p = 0, a~ = D.
* ``power``: palm contacts that fix the object (2 in the plane, 3 non-collinear in space): a~ = 0.

Random geometry can be arbitrarily badly conditioned; :func:`well_conditioned` rejects grasps
with a singular value in the grey zone between round-off and a clear rank, so that the tests can
compare subspaces with fixed tolerances.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from hypothesis import assume
from hypothesis import strategies as st

KINDS = ("generic", "redundant", "indeterminate", "hyperstatic", "pivot", "active", "power")

#: Relative singular values in this open interval make a rank decision ambiguous: such grasps are
#: rejected. Tests decide ranks at a relative tolerance inside it (``RANK_RTOL``).
GREY_ZONE = (1e-11, 1e-5)
RANK_RTOL = 1e-8

#: Planar / spatial: the largest number of joints of a random finger.
MAX_JOINTS = {3: 4, 6: 5}


def skew(a: np.ndarray) -> np.ndarray:
    """[a x] (3, 3)."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def grasp_matrix(points: np.ndarray, object_origin: np.ndarray, D: int) -> np.ndarray:
    """G_O (D, L d) for contact points (L, 3) about p_O (3,), eq. (2)."""
    blocks = []
    for p in points:
        r = p - object_origin
        if D == 3:
            blocks.append(np.array([[1.0, 0.0], [0.0, 1.0], [-r[1], r[0]]]))
        else:
            blocks.append(np.vstack([np.eye(3), skew(r)]))
    return np.hstack(blocks)


def wrench_transform(R: np.ndarray, D: int) -> np.ndarray:
    """T (D, D): how object twists and wrenches (world axes) change under a world rotation R (3, 3).

    Spatial: blockdiag(R, R). Planar (R about z): blockdiag(R_xy, 1).
    """
    if D == 6:
        return np.block([[R, np.zeros((3, 3))], [np.zeros((3, 3)), R]])
    T = np.eye(3)
    T[:2, :2] = R[:2, :2]
    return T


@dataclass(frozen=True)
class RandomGrasp:
    """A random hand (palm + serial fingers of revolute joints), contacts and Sigma_O, world axes.

    Attributes:
        kind: one of :data:`KINDS`.
        D: 3 (planar) or 6 (spatial).
        finger_sizes: number of joints of each finger; joints are numbered finger by finger.
        joint_origins: (M, 3) a point of each joint axis [m].
        joint_axes: (M, 3) unit joint axes (planar: +z).
        contact_links: per contact, ``(finger, link)`` (link k is moved by the finger's joints
            0..k) or ``None`` for the palm.
        contact_points: (L, 3) contact points [m] (planar: z = 0).
        object_origin: (3,) p_O [m].
    """

    kind: str
    D: int
    finger_sizes: tuple[int, ...]
    joint_origins: np.ndarray
    joint_axes: np.ndarray
    contact_links: tuple[tuple[int, int] | None, ...]
    contact_points: np.ndarray
    object_origin: np.ndarray

    @property
    def d(self) -> int:
        return 2 if self.D == 3 else 3

    @property
    def M(self) -> int:
        return int(sum(self.finger_sizes))

    @property
    def L(self) -> int:
        return len(self.contact_links)

    @property
    def Ld(self) -> int:
        return self.L * self.d

    def moving_joints(self, link: tuple[int, int] | None) -> range:
        """Indices of the joints upstream of a link (empty for the palm)."""
        if link is None:
            return range(0)
        finger, k = link
        start = int(sum(self.finger_sizes[:finger]))
        return range(start, start + k + 1)

    @property
    def J(self) -> np.ndarray:
        """(Ld, M) analytic hand Jacobian: axis_k x (p - o_k) for the joints upstream of p."""
        d = self.d
        J = np.zeros((self.Ld, self.M))
        for c, (p, link) in enumerate(zip(self.contact_points, self.contact_links, strict=True)):
            for k in self.moving_joints(link):
                column = np.cross(self.joint_axes[k], p - self.joint_origins[k])
                J[c * d : (c + 1) * d, k] = column[:d]
        return J

    @property
    def G_O(self) -> np.ndarray:
        """(D, Ld) grasp matrix about p_O."""
        return grasp_matrix(self.contact_points, self.object_origin, self.D)

    @property
    def guaranteed(self) -> dict[str, bool]:
        """The grasp classes this kind guarantees by construction."""
        return {
            "generic": {},
            "redundant": {"redundant": True},
            "indeterminate": {"indeterminate": True},
            "hyperstatic": {"hyperstatic": True},
            "pivot": {"hybrid": True, "purely_active": False, "purely_passive": False},
            "active": {"purely_active": True, "hybrid": False, "hyperstatic": False},
            "power": {"purely_passive": True, "hybrid": False, "hyperstatic": True},
        }[self.kind]

    def transformed(self, R: np.ndarray, t: np.ndarray) -> RandomGrasp:
        """The same grasp seen from another world frame: every point p -> R p + t, axis a -> R a."""
        return RandomGrasp(
            kind=self.kind,
            D=self.D,
            finger_sizes=self.finger_sizes,
            joint_origins=self.joint_origins @ R.T + t,
            joint_axes=self.joint_axes @ R.T,
            contact_links=self.contact_links,
            contact_points=self.contact_points @ R.T + t,
            object_origin=R @ self.object_origin + t,
        )


def _vector(rng: np.random.Generator, D: int, low: float = -1.0, high: float = 1.0) -> np.ndarray:
    v = rng.uniform(low, high, 3)
    if D == 3:
        v[2] = 0.0
    return v


def _direction(rng: np.random.Generator, D: int) -> np.ndarray:
    v = rng.normal(size=3)
    if D == 3:
        v[2] = 0.0
    return v / np.linalg.norm(v)


def build_grasp(
    kind: str,
    D: int,
    finger_sizes: tuple[int, ...],
    contact_links: tuple[tuple[int, int] | None, ...],
    seed: int,
) -> RandomGrasp:
    """Random geometry for a given structure (see the module docstring for the kinds).

    Finger roots and p_O are uniform in [-1, 1]^d [m]; links are 0.3-1 m long in random directions;
    a contact on a link sits 0.2-0.8 m from the link's joint, a palm contact anywhere in [-1, 1]^d.
    """
    rng = np.random.default_rng(seed)
    origins, axes = [], []
    link_origin = {}
    for finger, size in enumerate(finger_sizes):
        o = _vector(rng, D)
        for k in range(size):
            origins.append(o)
            axes.append(np.array([0.0, 0.0, 1.0]) if D == 3 else _direction(rng, D))
            link_origin[(finger, k)] = o
            o = o + _direction(rng, D) * rng.uniform(0.3, 1.0)
    points = []
    for link in contact_links:
        if link is None:
            points.append(_vector(rng, D))
        else:
            points.append(link_origin[link] + _direction(rng, D) * rng.uniform(0.2, 0.8))
    points = np.array(points)
    if kind == "indeterminate":
        base, along = _vector(rng, D), _direction(rng, D)
        if D == 3:
            points[:] = base  # every contact at one point: G_O has rank 2
        else:
            points = base + np.outer(rng.uniform(-1.0, 1.0, len(points)), along)  # on one line
    return RandomGrasp(
        kind=kind,
        D=D,
        finger_sizes=tuple(finger_sizes),
        joint_origins=np.array(origins).reshape(-1, 3),
        joint_axes=np.array(axes).reshape(-1, 3),
        contact_links=tuple(contact_links),
        contact_points=points,
        object_origin=_vector(rng, D),
    )


# ---------------------------------------------------------------------- conditioning
def _grey(A: np.ndarray, scale: float | None = None) -> bool:
    """Whether A has a singular value in the grey zone relative to ``scale`` (default ||A||)."""
    if A.size == 0:
        return False
    s = np.linalg.svd(A, compute_uv=False)
    scale = float(s[0]) if scale is None else scale
    if scale == 0.0:
        return False
    rel = s / scale
    return bool(np.any((rel > GREY_ZONE[0]) & (rel < GREY_ZONE[1])))


def _null(A: np.ndarray) -> np.ndarray:
    """Orthonormal basis of ker A, rank at RANK_RTOL relative to ||A||."""
    n = A.shape[1]
    if A.size == 0:
        return np.eye(n)
    _, s, Vt = np.linalg.svd(A)
    r = int(np.count_nonzero(s > RANK_RTOL * s[0])) if s.size and s[0] > 0 else 0
    return Vt[r:].T


def well_conditioned(J: np.ndarray, G_O: np.ndarray) -> bool:
    """No singular value of the matrices the closure analysis ranks lies in the grey zone.

    Checked: J, G_O, A_O, G_O ker J^T and [J^T; G_O] (rel. ||G_O||), G_OJ, the SAFC part of G_OJ,
    and G_OJ on Im J^T (rel. ||G_OJ||).
    """
    norm_G = float(np.linalg.norm(G_O, 2))
    A_O = np.hstack([J, -G_O.T])
    if _grey(J) or _grey(G_O) or _grey(A_O):
        return False
    N_JT = _null(J.T)
    if _grey(G_O @ N_JT, norm_G):
        return False
    norm_J = float(np.linalg.norm(J, 2))
    stacked = np.vstack([J.T / norm_J if norm_J else J.T, G_O / norm_G])
    if _grey(stacked):
        return False
    G_OJ = G_O @ np.linalg.pinv(J.T, rcond=RANK_RTOL)
    norm_GOJ = float(np.linalg.norm(G_OJ, 2))
    safc = _null((np.eye(J.shape[0]) - J @ np.linalg.pinv(J, rcond=RANK_RTOL)) @ G_O.T)
    corange = _null(np.eye(J.shape[1]) - np.linalg.pinv(J, rcond=RANK_RTOL) @ J)
    return not (
        _grey(G_OJ)
        or _grey(safc.T @ G_OJ, norm_GOJ)
        or _grey(G_OJ @ corange, norm_GOJ)
        or _grey(np.hstack([_orth(G_OJ), _orth(G_O @ N_JT)]))
    )


def _orth(A: np.ndarray) -> np.ndarray:
    if A.size == 0:
        return np.zeros((A.shape[0], 0))
    U, s, _ = np.linalg.svd(A, full_matrices=False)
    r = int(np.count_nonzero(s > RANK_RTOL * s[0])) if s.size and s[0] > 0 else 0
    return U[:, :r]


# ---------------------------------------------------------------------- hypothesis strategies
@st.composite
def grasp_structures(draw, kind: str, D: int):
    """(finger_sizes, contact_links) for a kind; see the module docstring."""
    d = 2 if D == 3 else 3
    most = MAX_JOINTS[D]
    if kind in ("pivot", "active"):
        sizes = draw(st.lists(st.integers(d, most), min_size=1, max_size=3))
        links = [(i, n - 1) for i, n in enumerate(sizes)]
        if kind == "pivot":
            links.append(None)
        return tuple(sizes), tuple(links)
    sizes = draw(st.lists(st.integers(1, most), min_size=1, max_size=3))
    all_links = [None] + [(i, k) for i, n in enumerate(sizes) for k in range(n)]
    links = draw(st.lists(st.sampled_from(all_links), min_size=1, max_size=4))
    if kind == "redundant":
        sizes.append(draw(st.integers(1, 3)))  # a finger that touches nothing
    elif kind == "hyperstatic":
        links += [draw(st.sampled_from(all_links))] * 2  # two contacts on one link (palm or not)
    elif kind == "power":
        links += [None] * (2 if D == 3 else 3)
    order = draw(st.permutations(range(len(links))))
    return tuple(sizes), tuple(links[i] for i in order)


@st.composite
def random_grasps(draw, kinds: tuple[str, ...] = KINDS, dims: tuple[int, ...] = (3, 6)):
    """A well-conditioned :class:`RandomGrasp` of one of ``kinds``, planar (3) or spatial (6)."""
    kind = draw(st.sampled_from(kinds))
    D = draw(st.sampled_from(dims))
    sizes, links = draw(grasp_structures(kind, D))
    seed = draw(st.integers(0, 2**32 - 1))
    grasp = build_grasp(kind, D, sizes, links, seed)
    assume(well_conditioned(grasp.J, grasp.G_O))
    return grasp


def rotations(D: int):
    """Strategy of world rotations (3, 3): about z for planar grasps, any for spatial ones."""
    if D == 3:
        return st.floats(-np.pi, np.pi).map(
            lambda a: np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0],
                                [0.0, 0.0, 1.0]])
        )

    def from_quaternion(q):
        q = np.asarray(q, float)
        w, x, y, z = q / np.linalg.norm(q)
        return np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ])

    quaternion = st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(
        lambda q: np.linalg.norm(q) > 0.1
    )
    return quaternion.map(from_quaternion)


# ---------------------------------------------------------------------- through Pinocchio
def to_urdf(grasp: RandomGrasp) -> str:
    """A URDF of the random hand at q = 0 (every frame world-aligned), links ``f<i>_l<k>``."""
    parts = ['<?xml version="1.0"?>', '<robot name="random_hand">', '  <link name="palm"/>']
    inertial = (
        '<inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.1"/>'
        '<inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial>'
    )
    j = 0
    for finger, size in enumerate(grasp.finger_sizes):
        parent, parent_origin = "palm", np.zeros(3)
        for k in range(size):
            name = f"f{finger}_l{k}"
            xyz = " ".join(repr(float(x)) for x in grasp.joint_origins[j] - parent_origin)
            axis = " ".join(repr(float(x)) for x in grasp.joint_axes[j])
            parts += [
                f'  <link name="{name}">{inertial}</link>',
                f'  <joint name="f{finger}_j{k}" type="revolute"><parent link="{parent}"/>'
                f'<child link="{name}"/><origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="{axis}"/>'
                '<limit lower="-10" upper="10" effort="10" velocity="10"/></joint>',
            ]
            parent, parent_origin = name, grasp.joint_origins[j]
            j += 1
    parts.append("</robot>")
    return "\n".join(parts)


def hybrid_grasp_of(grasp: RandomGrasp, directory: Path):
    """The random grasp as a hybrid_grasp ``Grasp`` at q = 0 (its URDF written to
    ``directory``; unit normals along x, mu = 0.5, a 1 kg object of 0.1 m at Sigma_O)."""
    from hybrid_grasp import Contact, Grasp, HandModel, RigidObject

    path = Path(directory) / "random_hand.urdf"
    path.write_text(to_urdf(grasp))
    mode = "planar" if grasp.D == 3 else "spatial"
    hand = HandModel.from_urdf(str(path), mode)
    size = grasp.d
    contacts = [
        Contact(
            link="palm" if link is None else f"f{link[0]}_l{link[1]}",
            point=p[:size].tolist(),
            normal=[1.0, 0.0, 0.0][:size],
            mu=0.5,
        )
        for p, link in zip(grasp.contact_points, grasp.contact_links, strict=True)
    ]
    obj = RigidObject.create(
        1.0, center_of_gravity=grasp.object_origin[:size], size=[0.1] * size,
        frame_origin=grasp.object_origin[:size],
    )
    return Grasp(hand, obj, contacts, np.zeros(hand.nq))


def pinocchio_kinematics(grasp: RandomGrasp, directory: Path):
    """J and G_O of the random grasp computed by hybrid_grasp (Pinocchio) at q = 0.

    Returns ``(J, G_O)`` with J's columns in this module's joint order (finger by finger).
    """
    hybrid = hybrid_grasp_of(grasp, directory)
    hand = hybrid.hand
    kin = hybrid.state(np.zeros(hand.nq), hybrid.object_pose0)
    names = [f"f{i}_j{k}" for i, n in enumerate(grasp.finger_sizes) for k in range(n)]
    columns = [hand.joint_names.index(name) for name in names]
    return kin.J[:, columns], kin.G_O
