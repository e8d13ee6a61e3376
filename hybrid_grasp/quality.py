"""How good is a grasp? Classical quality measures and the hybrid-closure ones.

Every measure is computed at one state of a :class:`~hybrid_grasp.grasp.Grasp` (its contacts,
their friction coefficients, the closure decomposition), world axes, SI units, planar and spatial
grasps alike (D = 3 or 6, d = 2 or 3):

**The grasp wrench space** (Ferrari and Canny, "Planning optimal grasps", ICRA 1992). Each
contact's friction cone is replaced by the pyramid of ``facets`` edges n + mu (cos a t1 + sin a t2)
(planar: the two edges n +- mu t, which are the cone), each edge a unit-normal-force contact force
whose wrench about the centre of gravity G is (f, (r x f) / length): torques divided by a
characteristic ``length`` (default: the largest distance from G to a contact) so that every
component is in newtons.

* ``epsilon_l1``: the radius of the largest ball about the origin inside the convex hull of all
  edge wrenches (the wrenches the contacts resist with a total normal force of 1 N), qhull through
  scipy; 0 when the hull does not surround the origin (no force closure);
* ``volume_l1``: the hull's volume [N^D];
* ``epsilon_linf``: the same for the Minkowski sum of the contacts' hulls conv({0} and its edges)
  (each normal force at most 1 N): in the plane from qhull's hull of the sum; in space (where
  that hull has hundreds of thousands of facets) as the minimum over unit u of its support
  function sum_i max(0, max_j u . w_ij), by a local search from the L1 hull's facet normals (an
  upper bound that equals qhull's value on the tested grasps);
* ``epsilon_exact``: ``epsilon_l1`` with the exact circular cones: the minimum over unit
  directions u of the support function h(u) = max_i (u . G_i n_i + mu_i ||(u . G_i t_1,
  u . G_i t_2)||), found from the facet normals of a fine pyramid's hull (the pyramid is
  inscribed: epsilon_l1 <= epsilon_exact) and refined on the sphere; h is the value of a
  second-order-cone program (max u . G f over the cones with total normal force 1), solved with
  Clarabel in the tests.

**The grasp matrix**: its singular values, the smallest (how weak the worst object direction is)
and the isotropy sigma_min / sigma_max (1: every direction alike), with G_O taken about G with
the torque rows divided by ``length``.

**Manipulability** (the SAFC twists reachable with unit joint speeds): the joint speeds that keep
every contact (J q' in Im G_O^T), mapped to object twists v_O = (G_O^T)^+ J q'; the ellipsoid's
semi-axes are the singular values [m/s or rad/s per unit joint speed] and their directions; the
force ellipsoid is its dual (semi-axes 1 / sigma, same directions).

**Hybrid closure** (the paper's decomposition, Sec. IV-VII), at the designed contact forces f0
that hold the object at rest (the controller's design: the particular solution of the required
wrench plus the chosen Lambda's internal force of the internal-force optimiser):

* ``passive_capacity``: along each SPFC direction xi (each column of Xi, both signs) the largest
  external wrench s xi [N, N m] the structure holds with the joint torques unchanged (extra forces
  in ker J^T, every contact inside its cone): +inf when any such wrench is held, negative when
  the design is already outside a cone and only a wrench against xi brings it back, -inf when
  none does; and the worst over a set of unit directions of the SPFC (an upper bound of the true
  worst to within that sampling);
* ``active_margin``: along each SAFC direction e_j the interval [lowest, highest] of accelerations
  zeta~'' = s e_j of the active coordinates the torques can command while some internal force
  keeps every contact inside its cone with normal forces up to ``max_normal_force`` (without
  such a bound a squeeze would make any acceleration feasible) [m/s^2 or rad/s^2]; an interval
  that excludes 0 means the design cannot even hold the object at rest;
* ``mu_star``: the smallest friction coefficient, the same at every contact, for which contact
  forces inside the cones, with normal forces up to ``max_normal_force``, balance the wrench
  that holds the object at rest: ``statics`` over every contact force (G_O f = w_O),
  ``commanded`` over the forces the controller can command (f = f0 + F f~, the particular
  solution plus Lambda's internal forces); a generalized fractional program, solved by a
  Dinkelbach-type iteration whose trials are second-order-cone programs (Clarabel), each
  counting only through a force it finds (:func:`mu_star`).

**Stiffness** (SynGrasp's model: Malvezzi et al., "SynGrasp: a MATLAB toolbox for underactuated
and compliant hands", IEEE RAM 2015): contact stiffness k_c I (d x d per contact) [N/m] and joint
stiffness k_q I [N m/rad], the object's stiffness K_O = G_O K (G_O)^T with K = (K_c^-1 + J
K_q^-1 J^T)^-1 (D x D), and the hyperstatic forces it resolves: the contact forces of least
elastic energy that balance a wrench with given torques.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize
from scipy.spatial import ConvexHull, QhullError

from . import validation
from .closure import ClosureDecomposition
from .conic import Cone, ConicProgram
from .controller import evaluate_state
from .exceptions import (
    DecompositionError,
    InfeasibleInternalForces,
    SearchWarning,
    ShapeError,
    SolverError,
)
from .files import json_ready
from .friction import second_order_cones
from .grasp import Grasp, GraspState
from .internal_forces import (
    InternalForceMap,
    InternalForceOptimizer,
    internal_force_map,
    normal_force_bound,
)
from .spatial import skew
from .subspaces import svd_subspaces

#: Relative and absolute tolerances of the mu* searches, their most trials, and their most
#: Dinkelbach steps (beyond, a slowly converging search bisects).
MU_RTOL, MU_ATOL, MU_TRIALS, MU_STEPS = 1e-6, 1e-9, 80, 15
#: Largest relative residual of the resolved forces' equations.
RESOLVED_RTOL = 1e-9
#: Largest constraint violation of a usable conic solution (relative to its size, at least 1).
FEASIBILITY_TOL = 1e-7
#: Distance to the cones of a trial's mu, relative to the largest force, below which a contact
#: force counts as inside them (the conic solver's tolerance; :func:`friction_ratio`).
CONE_SLACK = 1e-10
#: Distinct facet normals (of the lowest h) refined by the exact-cone epsilon search.
EXACT_REFINED = 8
#: Random unit directions added to the L1 hull's facet normals as starts of the spatial
#: epsilon_linf search, and how many of the best starts are refined.
LINF_STARTS, LINF_REFINED = 4000, 20


@dataclass(frozen=True)
class QualitySettings:
    """How the measures are computed (validated on construction).

    Attributes:
        facets: edges of each contact's friction pyramid in 3-D (planar: always 2, the cone).
        exact_facets: edges of the fine pyramid that starts the exact-cone search.
        length: characteristic length [m] dividing torques; ``None``: the largest distance from
            G to a contact.
        directions: unit SPFC directions of the worst passive capacity (beyond the +- columns).
        mu_max: the largest friction coefficient the mu* searches try (above: infinite).
        max_normal_force: the normal-force bound of the active margin and of mu* [N].
        max_wrench: capacities and margins larger than this are reported as infinite.
        contact_stiffness: k_c [N/m] of the stiffness model.
        joint_stiffness: k_q [N m/rad] of the stiffness model.
    """

    facets: int = 8
    exact_facets: int = 16
    length: float | None = None
    directions: int = 200
    mu_max: float = 10.0
    max_normal_force: float = 50.0
    max_wrench: float = 1e6
    contact_stiffness: float = 1e4
    joint_stiffness: float = 10.0

    def __post_init__(self):
        values = {
            "facets": validation.integer(self.facets, "facets", minimum=3, maximum=1024),
            "exact_facets": validation.integer(self.exact_facets, "exact_facets", minimum=3,
                                               maximum=4096),
            "directions": validation.integer(self.directions, "directions", minimum=0,
                                             maximum=100_000),
            "mu_max": validation.real(self.mu_max, "mu_max", positive=True, high=1e6),
            "max_normal_force": validation.real(self.max_normal_force, "max_normal_force",
                                                positive=True, unit="[N]"),
            "max_wrench": validation.real(self.max_wrench, "max_wrench", positive=True),
            "contact_stiffness": validation.real(self.contact_stiffness, "contact_stiffness",
                                                 positive=True, unit="[N/m]"),
            "joint_stiffness": validation.real(self.joint_stiffness, "joint_stiffness",
                                               positive=True, unit="[N m/rad]"),
        }
        if self.length is not None:
            values["length"] = validation.real(self.length, "length", positive=True,
                                               high=validation.MAX_LENGTH, unit="[m]")
        for name, value in values.items():
            object.__setattr__(self, name, value)


# ---------------------------------------------------------------------- the wrench space
def contact_wrench_maps(state: GraspState, centre: np.ndarray, length: float,
                        mode: str) -> np.ndarray:
    """G_i (L, D, 3): the wrench about ``centre`` (3,) [m] of a unit force (3,) at each contact,
    torque rows divided by ``length`` [m]; planar: (fx, fy, tau_z / length)."""
    L = state.points.shape[0]
    maps = np.zeros((L, 6, 3))
    for i, point in enumerate(state.points):
        maps[i, :3] = np.eye(3)
        maps[i, 3:] = skew(point - centre) / length
    if mode == "planar":
        return maps[:, [0, 1, 5], :]
    return maps


def edge_forces(state: GraspState, mu: np.ndarray, facets: int, mode: str) -> np.ndarray:
    """(L, m, 3) the friction pyramid's edges of unit normal force at each contact (planar: the
    two edges n +- mu t)."""
    n, t = state.normals, state.tangents
    if mode == "planar":
        signs = np.array([1.0, -1.0])
        return n[:, None, :] + (mu[:, None, None] * signs[None, :, None] * t[:, :1, :])
    angles = 2.0 * np.pi * np.arange(facets) / facets
    directions = (np.cos(angles)[None, :, None] * t[:, None, 0, :]
                  + np.sin(angles)[None, :, None] * t[:, None, 1, :])
    return n[:, None, :] + mu[:, None, None] * directions


def _hull(points: np.ndarray) -> ConvexHull | None:
    """qhull's convex hull of points (N, D), or ``None`` when they are flat (no interior).

    First without pre-merging of facets ("Q0": in 6-D about 2.4x faster than scipy's default
    "Qbb Qc Qz Qx", the same epsilon and volume to round-off on sampled grasps); a precision
    failure there (about 3 % of closed Allegro grasps) is retried with the default options, and
    one of those (sums of many nearly coplanar points) with joggled input ("QJ": the points
    moved by about 1e-11 of their extent)."""
    if len(points) <= points.shape[1] or np.linalg.matrix_rank(
            points - points.mean(axis=0), tol=1e-12 * max(np.abs(points).max(), 1e-300)) \
            < points.shape[1]:
        return None
    for options in ("Q0", None):
        try:
            return ConvexHull(points, qhull_options=options)
        except QhullError:
            pass
    return ConvexHull(points, qhull_options="QJ")


def hull_epsilon(points: np.ndarray) -> tuple[float, float, np.ndarray | None]:
    """(epsilon, volume, the facet planes (F, D + 1)) of the convex hull of points (N, D):
    epsilon the distance from the origin to the nearest facet, 0 when the hull is flat or does not
    surround the origin (volume 0 when flat)."""
    hull = _hull(points)
    if hull is None:
        return 0.0, 0.0, None
    distances = -hull.equations[:, -1]  # outward unit normals: n . x + c <= 0 inside
    return max(0.0, float(distances.min())), float(hull.volume), hull.equations


def minkowski_hull(sets: list[np.ndarray]) -> np.ndarray:
    """The vertices of the Minkowski sum of convex sets given by points (N_i, D), pruned to the
    hull's vertices after each sum (qhull)."""
    total = sets[0]
    for points in sets[1:]:
        total = (total[:, None, :] + points[None, :, :]).reshape(-1, total.shape[1])
        hull = _hull(total)
        total = (np.unique(np.round(total, 12), axis=0) if hull is None
                 else total[np.unique(hull.vertices)])
    return total


def epsilon_linf(wrenches: np.ndarray, l1_planes: np.ndarray | None) -> float:
    """epsilon of the L-inf wrench space of edge wrenches (L, m, D) (see the module docstring;
    ``l1_planes``: the facet planes of the L1 hull, the search's starting directions)."""
    L, _, D = wrenches.shape
    if D <= 3 or l1_planes is None:
        return hull_epsilon(minkowski_hull([np.vstack([np.zeros((1, D)), w])
                                            for w in wrenches]))[0]
    rng = np.random.default_rng(0)  # (deterministic)
    random = rng.normal(size=(LINF_STARTS, D))
    starts = np.vstack([l1_planes[:, :-1], random / np.linalg.norm(random, axis=1)[:, None]])
    values = np.maximum(np.einsum("lmd,fd->flm", wrenches, starts).max(axis=2), 0.0).sum(axis=1)
    constraints = linf_constraints(wrenches)
    gradient = np.concatenate([np.zeros(D), np.ones(L)])
    best = float(values.min())
    for start in starts[np.argsort(values)[:LINF_REFINED]]:
        t0 = np.maximum((wrenches @ start).max(axis=1), 0.0)
        result = minimize(lambda x: x[D:].sum(), np.concatenate([start, t0]), method="SLSQP",
                          jac=lambda x: gradient, constraints=constraints,
                          options={"ftol": 1e-13, "maxiter": 300})
        u = result.x[:D] / np.linalg.norm(result.x[:D])
        best = min(best, float(np.maximum((wrenches @ u).max(axis=1), 0.0).sum()))
    return max(0.0, best)


def linf_constraints(wrenches: np.ndarray) -> list[dict]:
    """SLSQP's constraints (with their Jacobians) of the L-inf search over x = (u (D,), t (L,)):
    t_i >= w_ij . u and t_i >= 0 for the edge wrenches (L, m, D), and |u| = 1; minimising
    sum_i t_i then gives the support function sum_i max(0, max_j u . w_ij)."""
    L, m, D = wrenches.shape
    W = wrenches.reshape(-1, D)
    owner = np.repeat(np.arange(L), m)
    rows_t = np.hstack([-W, np.eye(L)[owner]])  # the first rows' (constant) Jacobian
    eye_t = np.hstack([np.zeros((L, D)), np.eye(L)])
    return [{"type": "ineq", "fun": lambda x: x[D:][owner] - W @ x[:D], "jac": lambda x: rows_t},
            {"type": "ineq", "fun": lambda x: x[D:], "jac": lambda x: eye_t},
            {"type": "eq", "fun": lambda x: x[:D] @ x[:D] - 1.0,
             "jac": lambda x: np.concatenate([2.0 * x[:D], np.zeros(L)])[None, :]}]


def exact_constraints(a_rows: np.ndarray, b_rows: np.ndarray, mu: np.ndarray) -> list[dict]:
    """SLSQP's constraints (with their Jacobians) of the exact-cone search over x = (u (D,), s):
    s >= a_i . u + mu_i |b_i u| for every contact, with a_rows (L, D) = G_i n_i and b_rows
    (L, d - 1, D) = G_i t_ik, mu (L,), and |u| = 1; minimising s then gives h(u)."""

    def jacobian(x: np.ndarray) -> np.ndarray:
        bu = b_rows @ x[:-1]  # (L, d - 1)
        norms = np.linalg.norm(bu, axis=1)
        unit = bu / np.where(norms > 0.0, norms, 1.0)[:, None]  # (0 where |b_i u| = 0)
        du = a_rows + mu[:, None] * np.einsum("lt,ltd->ld", unit, b_rows)
        return np.hstack([-du, np.ones((du.shape[0], 1))])

    return [{"type": "ineq", "fun": lambda x: x[-1] - (a_rows @ x[:-1] + mu * np.linalg.norm(
                b_rows @ x[:-1], axis=1)), "jac": jacobian},
            {"type": "eq", "fun": lambda x: x[:-1] @ x[:-1] - 1.0,
             "jac": lambda x: np.append(2.0 * x[:-1], 0.0)[None, :]}]


def support_exact(u: np.ndarray, maps: np.ndarray, state: GraspState, mu: np.ndarray) -> float:
    """h(u) = max_i (u . G_i n_i + mu_i ||(u . G_i t_k)_k||): the support function of the exact
    cones' wrench set with total normal force 1, in direction u (D,)."""
    a = np.einsum("d,ldk,lk->l", u, maps, state.normals)
    b = np.einsum("d,ldk,ltk->lt", u, maps, state.tangents)
    return float(np.max(a + mu * np.linalg.norm(b, axis=1)))


def epsilon_exact_cones(state: GraspState, mu: np.ndarray, maps: np.ndarray, mode: str,
                        facets: int) -> float:
    """epsilon with exact cones (see the module docstring): min over unit u of
    :func:`support_exact`, started at the distinct facet normals of the hull of the pyramids
    with ``facets`` edges circumscribed about the cones (edges at mu / cos(pi / facets), which
    contain the cones: no force closure there, none with the cones) and refined on the sphere;
    0 without force closure."""
    if mode == "planar":  # the two edges are the cone: the pyramid is exact
        wrenches = np.einsum("ldk,lmk->lmd", maps, edge_forces(state, mu, 2, mode))
        return hull_epsilon(wrenches.reshape(-1, maps.shape[1]))[0]
    outer = mu / math.cos(math.pi / facets)
    wrenches = np.einsum("ldk,lmk->lmd", maps, edge_forces(state, outer, facets, mode))
    epsilon, _, planes = hull_epsilon(wrenches.reshape(-1, maps.shape[1]))
    if planes is None or epsilon <= 0.0:
        return 0.0
    normals = planes[:, :-1] / np.linalg.norm(planes[:, :-1], axis=1)[:, None]
    a_rows = np.einsum("ldk,lk->ld", maps, state.normals)  # a_i(u) = a_rows[i] . u
    b_rows = np.einsum("ldk,ltk->ltd", maps, state.tangents)  # b_i(u) = b_rows[i] @ u
    values = np.max(normals @ a_rows.T + mu * np.linalg.norm(
        np.einsum("ltd,fd->flt", b_rows, normals), axis=2), axis=1)  # h at every facet normal

    constraints = exact_constraints(a_rows, b_rows, np.asarray(mu, float))
    gradient = np.eye(1, maps.shape[1] + 1, maps.shape[1])[0]
    best = float(values.min())
    for start in _distinct_lowest(normals, values, EXACT_REFINED):
        x0 = np.concatenate([start, [support_exact(start, maps, state, mu)]])
        result = minimize(lambda x: x[-1], x0, method="SLSQP", jac=lambda x: gradient,
                          constraints=constraints, options={"ftol": 1e-13, "maxiter": 300})
        u = result.x[:-1] / np.linalg.norm(result.x[:-1])
        best = min(best, support_exact(u, maps, state, mu))  # (any unit u bounds the minimum)
    return max(0.0, best)


def _distinct_lowest(directions: np.ndarray, values: np.ndarray, count: int,
                     separation: float = 1e-6) -> np.ndarray:
    """The ``count`` unit directions (F, D) of lowest value (F,) that lie at least
    ``separation`` apart (qhull splits a flat facet into several, more so without pre-merging:
    its copies would take the places of other starts)."""
    chosen: list[np.ndarray] = []
    for k in np.argsort(values, kind="stable"):
        if all(np.linalg.norm(directions[k] - c) > separation for c in chosen):
            chosen.append(directions[k])
            if len(chosen) == count:
                break
    return np.array(chosen)


# ---------------------------------------------------------------------- the measures
@dataclass(frozen=True)
class GraspQuality:
    """The measures of one grasp state (see the module docstring; every array read-only).

    Attributes:
        length: the characteristic length dividing torques [m].
        epsilon_l1, epsilon_linf, epsilon_exact: Ferrari-Canny epsilons [N].
        volume_l1: the L1 grasp wrench space's volume [N^D].
        grasp_singular_values: (D,) of G_O about G (torque rows / length), 0 below the rank
            tolerance.
        grasp_isotropy: sigma_min / sigma_max of those (0 when G_O is rank-deficient).
        velocity_ellipsoid: (axes (k,), directions (D, k)) of the SAFC twists per unit joint
            speed; the force ellipsoid has axes 1 / axes.
        passive_capacity: (p, 2) the largest external wrench along -xi_j and +xi_j [N, N m].
        passive_capacity_worst: the smallest over the sampled SPFC directions [N, N m].
        active_margin: (a~, 2) the lowest and highest feasible zeta~'' along e_j.
        mu_star_statics, mu_star_commanded: the smallest friction coefficients (inf above
            ``mu_max``).
        stiffness: (D, D) the object's stiffness K_O [N/m, N m/rad].
    """

    length: float
    epsilon_l1: float
    epsilon_linf: float
    epsilon_exact: float
    volume_l1: float
    grasp_singular_values: np.ndarray
    grasp_isotropy: float
    velocity_ellipsoid: tuple[np.ndarray, np.ndarray]
    passive_capacity: np.ndarray
    passive_capacity_worst: float
    active_margin: np.ndarray
    mu_star_statics: float
    mu_star_commanded: float
    stiffness: np.ndarray

    def to_dict(self) -> dict:
        """JSON-ready (:func:`~hybrid_grasp.files.json_ready`: infinities as "inf" / "-inf")."""
        axes, directions = self.velocity_ellipsoid
        return json_ready({
            "length_m": self.length, "epsilon_l1": self.epsilon_l1,
            "epsilon_linf": self.epsilon_linf, "epsilon_exact": self.epsilon_exact,
            "volume_l1": self.volume_l1, "grasp_singular_values": self.grasp_singular_values,
            "grasp_isotropy": self.grasp_isotropy, "velocity_ellipsoid_axes": axes,
            "velocity_ellipsoid_directions": directions,
            "passive_capacity": self.passive_capacity,
            "passive_capacity_worst": self.passive_capacity_worst,
            "active_margin": self.active_margin, "mu_star_statics": self.mu_star_statics,
            "mu_star_commanded": self.mu_star_commanded, "stiffness": self.stiffness,
        })


@dataclass(frozen=True)
class WrenchSpace:
    """The L1 grasp wrench space of a state and the grasp matrix it is made of (see the module
    docstring; torques divided by ``length``; every array read-only).

    Attributes:
        length: the characteristic length [m].
        maps: G_i (L, D, 3), the wrench of a unit force at each contact.
        wrenches: (L, m, D) the edge wrenches of the friction pyramids [N].
        epsilon_l1: Ferrari-Canny epsilon [N]; volume_l1: the hull's volume [N^D].
        planes: the hull's facet planes (F, D + 1), ``None`` when it is flat.
        grasp_singular_values: (D,) of G_O, 0 below the rank tolerance.
        grasp_isotropy: sigma_min / sigma_max.
    """

    length: float
    maps: np.ndarray
    wrenches: np.ndarray
    epsilon_l1: float
    volume_l1: float
    planes: np.ndarray | None
    grasp_singular_values: np.ndarray
    grasp_isotropy: float


def wrench_space(grasp: Grasp, kin: GraspState, pose, rtol: float,
                 settings: QualitySettings) -> WrenchSpace:
    """The L1 wrench space of a grasp at the state ``kin`` (a :class:`GraspState`, world axes)
    with the object at ``pose`` (a ``pin.SE3``, world frame; its centre of gravity is the
    torques' reference point), singular values below ``rtol`` times the largest counted as 0.

    Raises:
        ShapeError: every contact at the centre of gravity and no ``settings.length``.
    """
    mode, mu = grasp.mode, np.array(grasp.mu, float)
    centre = pose.act(np.array(grasp.object.com))
    length = settings.length or float(np.max(np.linalg.norm(kin.points - centre, axis=1)))
    if not length > 0.0:
        raise ShapeError("the contacts are at the centre of gravity: give QualitySettings.length")
    maps = contact_wrench_maps(kin, centre, length, mode)
    wrenches = np.einsum("ldk,lmk->lmd", maps, edge_forces(kin, mu, settings.facets, mode))
    D = maps.shape[1]
    epsilon_l1, volume, planes = hull_epsilon(wrenches.reshape(-1, D))
    G_scaled = np.concatenate([m[:, : grasp.d] for m in maps], axis=1)
    sigma = np.zeros(D)  # (D,): a rank-deficient G_O has zeros (fewer than D force rows too)
    values = np.linalg.svd(G_scaled, compute_uv=False)
    sigma[:values.size] = np.where(values > rtol * max(values[0], 1e-300), values, 0.0)
    return WrenchSpace(length, _readonly(maps), _readonly(wrenches), epsilon_l1, volume,
                       None if planes is None else _readonly(planes), _readonly(sigma),
                       float(sigma[-1] / sigma[0]))


def grasp_quality(grasp: Grasp, q=None, object_pose=None, *, lambda_choice: str = "ext",
                  optimizer: InternalForceOptimizer | None = None,
                  settings: QualitySettings | None = None,
                  design: RestDesign | None = None) -> GraspQuality:
    """Every measure of a grasp at a state (default its initial one), held at rest with the
    controller's design (``lambda_choice``, the internal-force ``optimizer``: by default
    :func:`rest_design`'s; or a ``design`` of :func:`rest_design` already made at that state).
    """
    s = settings or QualitySettings()
    q = grasp.q0 if q is None else q
    pose = grasp.object_pose0 if object_pose is None else object_pose
    mu = np.array(grasp.mu, float)
    design = design or rest_design(grasp, q, pose, lambda_choice, optimizer)
    kin, dec = design.grasp_state, design.dec
    space = wrench_space(grasp, kin, pose, dec.rtol, s)
    epsilon_inf = (epsilon_linf(space.wrenches, space.planes) if space.epsilon_l1 > 0.0
                   else 0.0)
    rest = rest_measures(design, mu, s)
    return GraspQuality(
        length=space.length, epsilon_l1=space.epsilon_l1, epsilon_linf=epsilon_inf,
        epsilon_exact=epsilon_exact_cones(kin, mu, space.maps, grasp.mode, s.exact_facets),
        volume_l1=space.volume_l1, grasp_singular_values=space.grasp_singular_values,
        grasp_isotropy=space.grasp_isotropy,
        velocity_ellipsoid=velocity_ellipsoid(kin, dec),
        passive_capacity=_readonly(rest["passive_capacity"]),
        passive_capacity_worst=rest["passive_capacity_worst"],
        active_margin=_readonly(active_margin(kin, design, mu, s)),
        mu_star_statics=rest["mu_star_statics"], mu_star_commanded=rest["mu_star_commanded"],
        stiffness=_readonly(object_stiffness(kin, s.contact_stiffness, s.joint_stiffness)),
    )


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class RestDesign:
    """The controller's design that holds the object at rest at a state.

    Attributes:
        w_O: (D,) the wrench the contacts provide [N, N m].
        force_map: f = f0 + F f~ for that wrench (particular solution + Lambda's forces).
        f: (Ld,) the designed contact forces [N] (the optimiser's f~; f0 if it finds none).
        dec: the decomposition; E_P2 (a~, D) its SAFC rows.
        grasp_state: the grasp's state (J, G_O, contact frames, M_Or, ...).
    """

    w_O: np.ndarray
    force_map: InternalForceMap
    f: np.ndarray
    dec: ClosureDecomposition
    E_P2: np.ndarray
    grasp_state: GraspState


def rest_design(grasp: Grasp, q, pose, lambda_choice: str,
                optimizer: InternalForceOptimizer | None) -> RestDesign:
    """The controller's design that holds the object at rest at (q, pose) (the optimiser: its
    defaults with the fallback and Clarabel, a one-off design's solver, when ``None``; the
    particular solution f0 when it finds no design at all, as when even the maximum-margin
    problem fails)."""
    M, D = grasp.M, grasp.D
    state = evaluate_state(grasp, q, np.zeros(M), pose, np.zeros(D), lambda_choice=lambda_choice)
    w_O = state.required_wrench(np.zeros(state.E_P2.shape[0]))
    force_map = internal_force_map(state.dec, state.Lambda, w_O, least_norm=True)
    f = force_map.f0
    if force_map.F.shape[1]:
        optimizer = optimizer or InternalForceOptimizer(fallback=True, qp_solver="clarabel")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # (an infeasible design is what mu* is about)
            try:
                f = optimizer.solve(state.grasp_state, grasp.mu, force_map).f
            except (InfeasibleInternalForces, SolverError):
                pass  # no design, not even the maximum-margin one: the particular solution
    return RestDesign(w_O, force_map, f, state.dec, state.E_P2, state.grasp_state)


def rest_measures(design: RestDesign, mu: np.ndarray, settings: QualitySettings) -> dict:
    """The measures of a rest design that need its forces: ``passive_capacity`` (p, 2),
    ``passive_capacity_worst``, ``mu_star_statics`` and ``mu_star_commanded`` (see the module
    docstring)."""
    kin = design.grasp_state
    capacity, worst = passive_capacity(kin, design.dec, mu, design.f, settings)
    statics = mu_star(kin, None, design.w_O, settings, known=design.f)
    commanded = (statics if commands_every_internal_force(design)  # (the same forces)
                 else mu_star(kin, design.force_map, design.w_O, settings, lower=statics,
                              known=design.f))
    # (a commandable force balances w_O too: within the searches' tolerance it may need less)
    return {"passive_capacity": capacity, "passive_capacity_worst": worst,
            "mu_star_statics": min(statics, commanded), "mu_star_commanded": commanded}


def commands_every_internal_force(design: RestDesign) -> bool:
    """Whether the design's internal forces F (Ld, b) span every internal force (ker G_O, to the
    decomposition's rank tolerance): then the commandable forces f0 + F f~ are all the forces
    that balance w_O, and both mu* are one."""
    k = design.dec.ker_G_O.shape[1]
    return k == 0 or svd_subspaces(design.force_map.F, "F", design.dec.rtol).rank == k


def velocity_ellipsoid(kin: GraspState, dec: ClosureDecomposition
                       ) -> tuple[np.ndarray, np.ndarray]:
    """(semi-axes (k,), directions (D, k)) of the object twists v_O = (G_O^T)^+ J q' for unit
    joint speeds that keep every contact (J q' in Im G_O^T)."""
    J, G_T = kin.J, kin.G_O.T
    U, s, _ = np.linalg.svd(G_T, full_matrices=True)
    rank = int(np.sum(s > dec.rtol * max(s[0], 1e-300)))
    off = U[:, rank:].T @ J  # the part of J q' outside Im G_O^T must vanish
    if off.size:
        _, s_off, Vt = np.linalg.svd(off)
        r = int(np.sum(s_off > dec.rtol * max(s_off[0] if s_off.size else 0.0, 1e-300)))
        N = Vt[r:].T
    else:
        N = np.eye(J.shape[1])
    A = np.linalg.pinv(G_T, rcond=dec.rtol) @ J @ N
    if A.size == 0:
        return _readonly(np.zeros(0)), _readonly(np.zeros((G_T.shape[1], 0)))
    Ua, sa, _ = np.linalg.svd(A, full_matrices=False)
    keep = sa > dec.rtol * max(sa[0] if sa.size else 0.0, 1e-300)
    return _readonly(sa[keep]), _readonly(Ua[:, keep])


def _cone_rows(kin: GraspState, mu: np.ndarray) -> tuple[np.ndarray, list[Cone], np.ndarray]:
    """R (L d, L d), the cones, and the normal rows (L, L d) of the exact cones
    (:func:`~hybrid_grasp.friction.second_order_cones`): R f lies in the cones iff each contact's
    force is inside its Coulomb cone (rows (mu f . n, f . t_1, ...) per contact)."""
    cones = second_order_cones(kin.normals, kin.tangents, mu)
    L, d = cones.normal_rows.shape[0], cones.tangent_rows.shape[1] + 1
    R = np.concatenate([cones.mu[:, None, None] * cones.normal_rows[:, None, :],
                        cones.tangent_rows], axis=1).reshape(L * d, L * d)
    return R, [Cone("second_order", d)] * L, cones.normal_rows


def _acceptable(sol) -> bool:
    """Whether a conic solution is usable: its point meets the constraints (to FEASIBILITY_TOL
    relative to the point's size, at least 1: capacities and margins reach 1e4), whatever
    Clarabel's status short of infeasibility (it reports AlmostSolved or NumericalError on
    well-posed problems whose point is right)."""
    if "Infeasible" in sol.status or not np.all(np.isfinite(sol.x)):
        return False
    return sol.constraint_violation <= FEASIBILITY_TOL * max(1.0, float(np.max(np.abs(sol.x),
                                                                             initial=0.0)))


def _along_program(A_eq: np.ndarray, direction_cols: np.ndarray, f0: np.ndarray,
                   F: np.ndarray, R: np.ndarray, cones: list[Cone], cap: float,
                   bound: tuple[np.ndarray, float] | None = None,
                   pattern: np.ndarray | None = None) -> ConicProgram:
    """The program of max s over (s, y) with A_eq [s; y] = 0 and R (f0 + [direction_cols, F]
    [s; y]) in the cones, s <= cap, and N_rows f <= limit for ``bound`` = (N_rows, limit)
    (``pattern``: the entries of its A that later updates may change)."""
    n = 1 + F.shape[1]
    B = np.hstack([direction_cols, F])
    rows, limits = (np.zeros((0, f0.size)), np.zeros(0)) if bound is None else (
        bound[0], np.full(bound[0].shape[0], bound[1]))
    A = np.vstack([A_eq if A_eq.size else np.zeros((0, n)), -R @ B,
                   np.eye(1, n), rows @ B])  # zero rows, cone rows, s <= cap, bounds
    b = np.concatenate([np.zeros(A_eq.shape[0]), R @ f0, [cap], limits - rows @ f0])
    blocks = ([Cone("zero", A_eq.shape[0])] if A_eq.shape[0] else []) + cones + \
        [Cone("nonnegative", 1 + rows.shape[0])]
    q = np.zeros(n)
    q[0] = -1.0
    return ConicProgram(q, A, b, blocks, pattern=pattern)


def _largest(program: ConicProgram, cap: float) -> float:
    """The value of an :func:`_along_program`: inf at the cap, -inf when infeasible."""
    sol = program.solve()
    if not _acceptable(sol):
        return -math.inf
    return math.inf if sol.x[0] >= cap * (1 - 1e-6) else float(sol.x[0])


def passive_capacity(kin: GraspState, dec: ClosureDecomposition, mu: np.ndarray, f: np.ndarray,
                     settings: QualitySettings) -> tuple[np.ndarray, float]:
    """((p, 2) capacities along -xi_j, +xi_j; the worst over sampled unit SPFC directions) with
    the designed forces f (Ld,) and the torques unchanged (see the module docstring). One
    program serves every direction: only the column of xi in its equality rows changes."""
    Xi = dec.Xi
    p = Xi.shape[1]
    if p == 0:
        return np.zeros((0, 2)), math.inf
    R, cones, _ = _cone_rows(kin, mu)
    N = dec.ker_J_T  # extra forces that change no torque: delta f = N y
    GN = kin.G_O @ N
    cap = settings.max_wrench
    program = None

    def capacity(xi: np.ndarray) -> float:
        # G (N y) + s xi = 0 (the structure balances the external wrench s xi)
        nonlocal program
        A_eq = np.hstack([xi[:, None], GN])
        if program is None:
            pattern = np.zeros((A_eq.shape[0] + f.size + 1, 1 + N.shape[1]), dtype=bool)
            pattern[:A_eq.shape[0], 0] = True  # (the xi column)
            program = _along_program(A_eq, np.zeros((f.size, 1)), f, N, R, cones, cap,
                                     pattern=pattern)
        else:
            A = program.A.copy()
            A[:xi.size, 0] = xi
            program.update(A=A)
        return _largest(program, cap)

    table = np.array([[capacity(sign * Xi[:, j]) for sign in (-1.0, 1.0)] for j in range(p)])
    rng = np.random.default_rng(0)
    samples = rng.normal(size=(settings.directions, p))
    samples /= np.linalg.norm(samples, axis=1)[:, None]
    return table, min([float(table.min())] + [capacity(Xi @ c) for c in samples])


def active_margin(kin: GraspState, design: RestDesign, mu: np.ndarray,
                  settings: QualitySettings) -> np.ndarray:
    """(a~, 2): the lowest and highest zeta~'' along e_j that the torques command while some
    internal force keeps every contact inside its cone with bounded normal forces (see the
    module docstring); [0, 0] along a direction that no contact force drives."""
    E_P2, fm = design.E_P2, design.force_map
    if E_P2.shape[0] == 0:
        return np.zeros((0, 2))
    R, cones, normal_rows = _cone_rows(kin, mu)
    dec = design.dec
    # f0 is linear in w_O: its change per unit zeta~'' along e_j through M_Or E~_P2^T
    base = fm.f0
    table = np.empty((E_P2.shape[0], 2))
    for j in range(E_P2.shape[0]):
        dw = design.grasp_state.M_Or @ E_P2[j]
        try:
            df = internal_force_map(dec, fm.Lambda, design.w_O + dw, least_norm=True).f0 - base
        except DecompositionError:  # no contact force accelerates the object along e_j
            table[j] = 0.0
            continue
        for k, sign in enumerate((-1.0, 1.0)):
            table[j, k] = sign * _largest(_along_program(
                np.zeros((0, 1 + fm.F.shape[1])), sign * df[:, None], base, fm.F, R, cones,
                settings.max_wrench, (normal_rows, settings.max_normal_force)),
                settings.max_wrench)
    return table


def mu_star(kin: GraspState, force_map: InternalForceMap | None, w_O: np.ndarray,
            settings: QualitySettings, lower: float = 0.0,
            known: np.ndarray | None = None) -> float:
    """The smallest mu, the same at every contact, for which forces inside the cones balance w_O
    (D,), with normal forces up to a bound: any contact forces (``force_map`` None:
    G_O f = w_O) or the commandable ones (f = f0 + F f~); to MU_RTOL relative or MU_ATOL
    absolute, inf when even ``mu_max`` does not suffice. The bound is
    ``settings.max_normal_force``, raised to 1.5 x the largest normal force of the least-norm
    force G_O^+ w_O when that is larger (as the optimiser's maximum-margin design does): the
    same for both sets, so the statics' value is never above the commanded one. ``lower``: a
    known lower bound (the statics' mu* for the commandable one), tried first. ``known``: a
    force (Ld,) of the set (the controller's design): when it balances w_O, pushes and keeps to
    the bound, the friction it needs is the first upper end (else a trial at mu_max is).

    mu* = min over the set of max_i ||T_i f|| / (n_i . f) is a generalized fractional program,
    solved by the Dinkelbach-type iteration of Crouzeix, Ferland and Schaible ("An algorithm for
    generalized fractional programs", JOTA 1985) for its upper end. A step at mu with weights
    c_i > 0 is the second-order-cone program (Clarabel)

        t(mu) = min t  over the set, with ||T_i f|| <= mu n_i . f + c_i t  at every contact:

    a force with t < 0 needs less than mu; the next step is at the friction it needs, with its
    normal forces as the weights (the iteration's scaling). The steps stop when one gains less
    than the tolerance, after MU_STEPS of them (a search converging slowly), or when t stays at
    0 (which it does above mu* when the best forces leave a contact unloaded: no weight makes an
    unloaded contact's margin negative). A lower end is proved only by the feasibility problem
    at mu (the cones of mu alone: Clarabel's proof of infeasibility): first half the tolerance
    below the upper end, which ends the search, then by bisection if a force is found there.
    Every force counts only after it is moved onto the balance equations (which the solver meets
    only to its tolerance) and found to balance w_O (to RESOLVED_RTOL), push at every contact
    and keep to the bound, needing what :func:`friction_ratio` says of a force found in the
    cones of the trial's mu; a solver's point whose force fails that counts as infeasible. The
    result is always attained by such a force: exact where that force is the only one (a block
    on an incline gives tan(theta)). One program serves every trial: mu scales its normal rows,
    c is its t column (0 for the feasibility problem).
    """
    L, Ld = kin.normals.shape[0], kin.J.shape[0]
    R1, cones, _ = _cone_rows(kin, np.ones(L))  # the cones of mu = 1: rows (n_i . f, T_i f)
    normal_rows = np.arange(L) * (Ld // L)
    w_O = np.asarray(w_O, float)
    G_pinv = np.linalg.pinv(kin.G_O)
    bound = normal_force_bound(settings.max_normal_force, (R1 @ (G_pinv @ w_O))[normal_rows])
    if force_map is None:  # f = x with G_O f = w_O
        F, f0 = np.eye(Ld), np.zeros(Ld)
        A_eq, b_eq, blocks = kin.G_O, w_O, [Cone("zero", kin.G_O.shape[0])]
    else:  # f = f0 + F x
        f0, F = _commandable_forces(force_map, kin, w_O, G_pinv)
        A_eq, b_eq, blocks = np.zeros((0, F.shape[1])), np.zeros(0), []
    n = F.shape[1]
    S, s0 = R1 @ F, R1 @ f0  # per contact (n_i . f, T_i f) = s0 + S x
    Sn, s0n = S[normal_rows], s0[normal_rows]
    # variables (x, t), min t: balance; cones (mu n_i . f + c_i t, T_i f); 0 <= n_i . f <= bound
    A_one = np.vstack([A_eq, -S, -Sn, Sn])
    A_one = np.hstack([A_one, np.zeros((A_one.shape[0], 1))])
    b_one = np.concatenate([b_eq, s0, s0n, bound - s0n])
    scaled = A_eq.shape[0] + normal_rows  # the rows that mu scales (and c enters)
    pattern = A_one != 0.0
    pattern[scaled] = True
    blocks = blocks + cones + [Cone("nonnegative", 2 * L)]
    cost = np.zeros(n + 1)
    cost[n] = 1.0
    program: ConicProgram | None = None  # (set up at the first trial)
    balance_tol = RESOLVED_RTOL * max(1.0, float(np.linalg.norm(w_O)))

    def trial(mu: float, c: np.ndarray | None) -> tuple[str, float, np.ndarray | None]:
        """The step at mu with the weights c (L,), or with ``c`` None the feasibility problem
        at mu (t = 0, any force inside the cones): ("point", t, its force (Ld,) moved onto the
        balance equations, which the solver meets only to its tolerance), ("infeasible", ...)
        when the solver proves that there is no such force, ("failed", ...) when it gives no
        point at all."""
        nonlocal program
        A, b = A_one.copy(), b_one.copy()
        A[scaled, :n] *= mu
        A[scaled, n] = 0.0 if c is None else -c
        b[scaled] *= mu
        q = cost if c is not None else np.zeros(n + 1)
        if program is None:
            program = ConicProgram(q, A, b, blocks, pattern=pattern)
        else:
            program.update(q=q, A=A, b=b)
        sol = program.solve()
        if "Infeasible" in sol.status:
            return "infeasible", math.nan, None
        if not np.all(np.isfinite(sol.x)):
            return "failed", math.nan, None
        f = f0 + F @ sol.x[:n]
        return "point", float(sol.x[n]), f - G_pinv @ (kin.G_O @ f - w_O)

    def needs(f: np.ndarray, mu: float = math.inf) -> float:
        """The friction a force f (Ld,) found in the cones of mu needs (:func:`friction_ratio`):
        inf unless it balances w_O, pushes at every contact and keeps to the bound."""
        rows = (R1 @ f).reshape(L, -1)
        scale = max(1.0, float(np.abs(rows).max()))
        if np.linalg.norm(kin.G_O @ f - w_O) > balance_tol \
                or rows[:, 0].min() < -FEASIBILITY_TOL * scale \
                or rows[:, 0].max() > bound * (1.0 + FEASIBILITY_TOL):
            return math.inf
        return friction_ratio(rows, mu)

    def weights(f: np.ndarray) -> np.ndarray:
        """c (L,): the normal forces of f, at least 1e-3 of its largest (every c_i > 0)."""
        normal = (R1 @ f)[normal_rows]
        return np.maximum(normal, 1e-3 * max(float(normal.max()), 1e-12))

    def tolerance(high: float) -> float:
        return max(MU_RTOL * high, MU_ATOL)

    if not (math.isfinite(lower) and lower <= settings.mu_max):
        return math.inf
    low, high, c = lower, math.inf, np.full(L, bound)
    if known is not None:
        known = validation.vector(known, "known", Ld)
        needed = needs(known)
        if needed <= settings.mu_max:
            high, c = needed, weights(known)

    def holds(kind: str, f: np.ndarray | None, mu: float) -> float:
        """The friction the force of a trial at mu needs, inf when it is no force that holds."""
        needed = needs(f, mu) if kind == "point" else math.inf
        return needed if needed <= mu * (1.0 + MU_RTOL) + MU_ATOL else math.inf

    if lower > 0.0:  # (the commandable forces often need no more than any force)
        mu = lower * (1.0 + MU_RTOL)
        kind, _, f = trial(mu, None)
        needed = holds(kind, f, mu)
        if math.isfinite(needed):
            return needed
        if kind == "infeasible":
            low = mu
    mu, proving = min(high, settings.mu_max), False
    for trials in range(MU_TRIALS):
        if math.isfinite(high) and high - low <= tolerance(high):
            break
        if not proving:  # a Dinkelbach step from the upper end
            kind, t, f = trial(mu, c)
            if kind == "infeasible" and not math.isfinite(high):
                return math.inf  # no force of the set pushes within the bound
            needed = holds(kind, f, mu) if t < 0.0 else math.inf
            if needed < high:
                gain, high, c = high - needed, needed, weights(f)
                if gain > tolerance(high) and trials < MU_STEPS:
                    mu = high
                    continue
            proving = True  # the steps stalled: prove the upper end, bisecting if it is not
            mu = max(low, high - 0.5 * tolerance(high)) if math.isfinite(high) else \
                settings.mu_max
            continue
        kind, _, f = trial(mu, None)
        needed = holds(kind, f, mu)
        if kind != "infeasible" and not math.isfinite(needed):
            # neither a proof nor a force that holds: a step at mu decides, else as infeasible
            kind, t, f = trial(mu, c)
            needed = holds(kind, f, mu) if t < 0.0 else math.inf
            if needed < high:
                c = weights(f)
        if needed < high:
            high = needed
        else:  # (a force that needs no less than the upper end: only within the tolerance)
            low = mu
        if not math.isfinite(high):  # not even at mu_max
            return math.inf
        mu = 0.5 * (low + high)
    else:
        warnings.warn(f"the mu* search ended after {MU_TRIALS} trials without a proof: "
                      f"{high:.9g} is attained, the lower end reached {low:.9g}",
                      SearchWarning, stacklevel=2)
    return high if high <= settings.mu_max else math.inf


def _commandable_forces(force_map: InternalForceMap, kin: GraspState, w_O: np.ndarray,
                        G_pinv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(f0' (Ld,), Q (Ld, r)): the commandable forces f0 + F f~ as f0' + Q y, Q an orthonormal
    basis of Im F (a zero column when there is none) and f0' the set's point nearest to 0,
    moved onto G_O f = w_O: the same set without the cancellations of a badly scaled F (on
    sampled Allegro grasps |F| reaches 7e6 and |f0| 1e4 for forces of a few newtons)."""
    F, Ld = force_map.F, force_map.F.shape[0]
    Q = svd_subspaces(F, "F", max(F.shape) * np.finfo(float).eps).range
    f0 = force_map.f0 - Q @ (Q.T @ force_map.f0)
    f0 = f0 - G_pinv @ (kin.G_O @ f0 - w_O)
    return f0, Q if Q.shape[1] else np.zeros((Ld, 1))


def friction_ratio(rows: np.ndarray, mu: float = math.inf) -> float:
    """max_i ||T_i f|| / (n_i . f): the friction coefficient that contact forces need, from their
    rows (L, d) in the contact frames (per contact n_i . f, then T_i f) [N]. A contact inside
    the cone of friction ``mu`` to CONE_SLACK relative to the largest entry of the rows
    (||T_i f|| <= mu n_i . f + tol: a force a solver found in those cones) needs at most mu,
    whatever round-off does to the ratio of a nearly unloaded one; one without normal force
    needs 0 when its tangential force is within FEASIBILITY_TOL [N], an infinite friction
    otherwise (a sideways push)."""
    normal, tangential = rows[:, 0], np.linalg.norm(rows[:, 1:], axis=1)
    loaded = normal > FEASIBILITY_TOL
    ratios = np.where(loaded, tangential / np.where(loaded, normal, 1.0),
                      np.where(tangential <= FEASIBILITY_TOL, 0.0, math.inf))
    slack = CONE_SLACK * float(np.abs(rows).max(initial=0.0))
    inside = (tangential <= mu * np.maximum(normal, 0.0) + slack if math.isfinite(mu)
              else np.ones(normal.shape, dtype=bool))
    return float(np.where(inside, np.minimum(ratios, mu), ratios).max(initial=0.0))


def object_stiffness(kin: GraspState, k_contact: float, k_joint: float) -> np.ndarray:
    """K_O (D, D) = G_O (K_c^-1 + J K_q^-1 J^T)^-1 G_O^T (SynGrasp's model, see the module
    docstring) [N/m, N m/rad]."""
    J, G = kin.J, kin.G_O
    compliance = np.eye(J.shape[0]) / k_contact + J @ J.T / k_joint
    return G @ np.linalg.solve(compliance, G.T)


def resolved_forces(kin: GraspState, w_O: np.ndarray, tau: np.ndarray,
                    k_contact: float | np.ndarray = 1e4) -> np.ndarray:
    """The contact forces (Ld,) of least elastic energy sum_i |f_i|^2 / (2 k_i) with G_O f = w_O
    (D,) and J^T f = tau (M,): how elastic contacts of stiffnesses k_contact (scalar or (L,))
    [N/m] share the hyperstatic forces that rigid ones leave undetermined (equal stiffnesses: the
    least-norm solution). f = K^1/2 (A K^1/2)^+ b with A = [G_O; J^T], K = diag(k)."""
    L, Ld = kin.normals.shape[0], kin.J.shape[0]
    root = np.sqrt(np.repeat(np.broadcast_to(np.asarray(k_contact, float), (L,)), Ld // L))
    A = np.vstack([kin.G_O, kin.J.T])
    b = np.concatenate([w_O, tau])
    f = root * np.linalg.lstsq(A * root, b, rcond=None)[0]  # f = K^1/2 (A K^1/2)^+ b
    residual = float(np.linalg.norm(A @ f - b))
    if residual > RESOLVED_RTOL * max(1.0, float(np.linalg.norm(b))):
        raise DecompositionError(f"no contact forces give this wrench and these torques "
                                 f"(residual {residual:.3e}): w_O and tau are inconsistent")
    return f
