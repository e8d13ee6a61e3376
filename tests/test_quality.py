"""hybrid_grasp.quality: the measures against cases computed by hand and second formulations
(hull vs LP and SOCP, pyramid vs exact cones), invariances, and the paper's grasp."""

from __future__ import annotations

import dataclasses
import json
import math
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from hybrid_grasp import load_scenario, quality
from hybrid_grasp.closure import decompose
from hybrid_grasp.conic import Cone, ConicProgram, solve_conic
from hybrid_grasp.exceptions import (
    ConfigurationError,
    DecompositionError,
    InfeasibleInternalForces,
    SearchWarning,
)
from hybrid_grasp.internal_forces import InternalForceOptimizer
from hybrid_grasp.problems import load_problem
from hybrid_grasp.quality import (
    FEASIBILITY_TOL,
    QualitySettings,
    commands_every_internal_force,
    contact_wrench_maps,
    edge_forces,
    epsilon_exact_cones,
    epsilon_linf,
    exact_constraints,
    friction_ratio,
    grasp_quality,
    hull_epsilon,
    linf_constraints,
    minkowski_hull,
    mu_star,
    object_stiffness,
    passive_capacity,
    resolved_forces,
    rest_design,
    rest_measures,
    support_exact,
)
from hybrid_grasp.sampling import sample_row
from hybrid_grasp.scenario import parse_scenario_grasp


def _contacts(points, normals, mode: str) -> SimpleNamespace:
    """The contact frames (points, inward normals, tangents) of a grasp state, world axes."""
    points, normals = np.asarray(points, float), np.asarray(normals, float)
    if mode == "planar":
        tangents = np.stack([np.cross([0.0, 0.0, 1.0], n) for n in normals])[:, None, :]
    else:
        t1 = np.stack([np.cross(n, [0.0, 0.0, 1.0] if abs(n[2]) < 0.9 else [1.0, 0.0, 0.0])
                       for n in normals])
        t1 /= np.linalg.norm(t1, axis=1)[:, None]
        tangents = np.stack([t1, np.cross(normals, t1)], axis=1)
    return SimpleNamespace(points=points, normals=normals, tangents=tangents)


def _wrenches(kin, mu, facets, mode, length=1.0, centre=None):
    maps = contact_wrench_maps(kin, np.zeros(3) if centre is None else centre, length, mode)
    return np.einsum("ldk,lmk->lmd", maps, edge_forces(kin, mu, facets, mode)), maps


@pytest.mark.parametrize("mu", [0.2, 0.5, 1.0])
def test_a_planar_pinch_has_the_epsilon_computed_by_hand(mu):
    """A square of half side a pinched at the middles of two opposite faces: its four edge wrenches
    (+-1, +-mu, -+mu) with the torque over a form a tetrahedron whose faces lie at
    mu / sqrt(mu^2 + 2) from the origin (derived by hand: in (x, y / mu, z / mu) it is the regular
    tetrahedron of the cube's alternate corners, faces at 1 / sqrt(3))."""
    a = 0.03
    kin = _contacts([[-a, 0, 0], [a, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "planar")
    wrenches, _ = _wrenches(kin, np.full(2, mu), 2, "planar", length=a)
    epsilon, volume, _ = hull_epsilon(wrenches.reshape(-1, 3))
    assert epsilon == pytest.approx(mu / math.sqrt(mu**2 + 2), rel=1e-12)
    # the tetrahedron's volume: 1/3 of the cube [-1, 1] x [-mu, mu]^2, i.e. 8 mu^2 / 3
    assert volume == pytest.approx(8 * mu**2 / 3, rel=1e-12)


def test_the_hull_without_premerging_agrees_with_qhulls_default():
    """hull_epsilon builds hulls without pre-merging ("Q0") for speed: on 12 sampled grasps (closed
    Allegro ones with 40-72 edge wrenches in 6-D, paper ones in 3-D) its epsilon and volume are
    those of scipy's default options to 1e-12 relative."""
    from scipy.spatial import ConvexHull

    for row in range(12):
        data = sample_row(row)
        _, grasp = parse_scenario_grasp(data, source=f"row {row}", hands={})
        kin = grasp.initial_state()
        centre = grasp.object_pose0.act(np.array(grasp.object.com))
        length = float(np.max(np.linalg.norm(kin.points - centre, axis=1)))
        maps = contact_wrench_maps(kin, centre, length, grasp.mode)
        points = np.einsum("ldk,lmk->lmd", maps, edge_forces(kin, np.array(grasp.mu), 8,
                                                             grasp.mode))
        points = points.reshape(-1, maps.shape[1])
        epsilon, volume, _ = hull_epsilon(points.copy())  # (qhull may scale its input)
        reference = ConvexHull(points)
        assert epsilon == pytest.approx(max(0.0, float((-reference.equations[:, -1]).min())),
                                        rel=1e-12)
        assert volume == pytest.approx(reference.volume, rel=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_the_epsilon_searches_jacobians_are_the_derivatives(seed):
    """The analytic Jacobians given to SLSQP (L-inf and exact-cone searches) against central
    differences (step 1e-6) at random points, on random contact data: to 1e-7 relative."""
    rng = np.random.default_rng(seed)
    L, D = 4, 6
    wrenches = rng.normal(size=(L, 8, D))
    a_rows, b_rows, mu = rng.normal(size=(L, D)), rng.normal(size=(L, 2, D)), rng.uniform(
        0.2, 1.0, L)
    for constraints, n in ((linf_constraints(wrenches), D + L),
                           (exact_constraints(a_rows, b_rows, mu), D + 1)):
        x = rng.normal(size=n)
        for constraint in constraints:
            jacobian = np.atleast_2d(constraint["jac"](x))
            numeric = np.array([(constraint["fun"](x + 1e-6 * e) - constraint["fun"](x - 1e-6 * e))
                                / 2e-6 for e in np.eye(n)]).T
            np.testing.assert_allclose(jacobian, np.atleast_2d(numeric), rtol=1e-7, atol=1e-7)


def test_the_l1_epsilon_agrees_with_an_lp_of_ball_containment():
    """Second formulation on a random spatial grasp: r u lies in the hull (an LP over convex
    weights) for random unit u at r = epsilon, and (1 + 1e-6) epsilon u* does not for the nearest
    facet's normal u*."""
    rng = np.random.default_rng(1)
    corners = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / math.sqrt(3)
    normals = -corners @ pin.exp3(rng.normal(size=3)).T  # a turned tetrahedron, inward
    kin = _contacts(-0.05 * normals, normals, "spatial")
    wrenches, _ = _wrenches(kin, np.full(4, 0.6), 8, "spatial", length=0.05)
    W = wrenches.reshape(-1, 6)
    epsilon, _, planes = hull_epsilon(W)
    assert epsilon > 0.0

    def inside(x):
        res = linprog(np.zeros(len(W)), A_eq=np.vstack([W.T, np.ones(len(W))]),
                      b_eq=np.concatenate([x, [1.0]]), bounds=(0, None), method="highs")
        return res.status == 0

    for u in rng.normal(size=(20, 6)):
        assert inside(epsilon * (1 - 1e-9) * u / np.linalg.norm(u))
    nearest = planes[np.argmin(-planes[:, -1]), :-1]
    assert not inside(epsilon * (1 + 1e-6) * nearest)


def test_exact_cones_bound_and_limit_the_pyramids():
    """support_exact is the value of the SOCP max u . G f over the exact cones with total normal
    force 1 (Clarabel, to 1e-7); epsilon_l1 with 8 and 32 edges lies below epsilon_exact, and the
    32-edge one above epsilon_exact cos(pi / 32) (the pyramid contains the cone scaled by it)."""
    grasp = load_problem("allegro-4")
    kin = grasp.initial_state()
    mu = np.array(grasp.mu, float)
    centre = grasp.object_pose0.act(np.array(grasp.object.com))
    maps = contact_wrench_maps(kin, centre, 0.05, "spatial")
    rng = np.random.default_rng(2)
    L = grasp.L
    for u in rng.normal(size=(5, 6)):
        u /= np.linalg.norm(u)
        # variables f (3L); max u . sum G_i f_i s.t. (mu n.f, t.f) in SOC, sum n.f <= 1
        q = -np.concatenate([maps[i].T @ u for i in range(L)])
        rows, cones = [], []
        for i in range(L):
            block = np.zeros((3, 3 * L))
            block[0, 3 * i: 3 * i + 3] = mu[i] * kin.normals[i]
            block[1:, 3 * i: 3 * i + 3] = kin.tangents[i]
            rows.append(-block)
            cones.append(Cone("second_order", 3))
        total = np.concatenate([kin.normals[i] for i in range(L)])[None, :]
        sol = solve_conic(q, np.vstack([*rows, total]), np.concatenate([np.zeros(3 * L), [1.0]]),
                          [*cones, Cone("nonnegative", 1)])
        assert sol.found
        assert support_exact(u, maps, kin, mu) == pytest.approx(-sol.objective, abs=1e-7)
    coarse = hull_epsilon(np.einsum("ldk,lmk->lmd", maps, edge_forces(kin, mu, 8, "spatial"))
                          .reshape(-1, 6))[0]
    fine = hull_epsilon(np.einsum("ldk,lmk->lmd", maps, edge_forces(kin, mu, 32, "spatial"))
                        .reshape(-1, 6))[0]
    exact = epsilon_exact_cones(kin, mu, maps, "spatial", 16)
    assert 0.0 < coarse <= fine <= exact * (1 + 1e-9)


def _epsilon_l1(kin, mu, facets):
    maps = contact_wrench_maps(kin, np.zeros(3), 0.05, "spatial")
    return hull_epsilon(np.einsum("ldk,lmk->lmd", maps, edge_forces(kin, mu, facets, "spatial"))
                        .reshape(-1, 6))[0]


def test_exact_cones_lie_between_inscribed_and_circumscribed_pyramids():
    """On random 3-5 contact grasps (and a 3-contact one whose 16-edge pyramids have no force
    closure while the cones do), epsilon_exact lies between epsilon_l1 of the 24-edge pyramids
    inscribed in the cones (edges at mu) and circumscribed about them (edges at
    mu / cos(pi / 24)), a bracket 0.9 % wide: the pyramids contain and are contained by the
    cones. (The search from coinciding facet normals once gave 3.9 % too much on the last random
    grasp; and scaling the inscribed epsilon by 1 / cos(pi / m) is no upper bound: there
    epsilon_exact exceeds epsilon_l1(16) / cos(pi / 16).)"""
    rng = np.random.default_rng(1)
    cases = []
    for _ in range(12):
        L = int(rng.integers(3, 6))
        normals = rng.normal(size=(L, 3))
        normals /= np.linalg.norm(normals, axis=1)[:, None]
        points = -0.05 * normals + rng.normal(scale=0.01, size=(L, 3))
        cases.append((_contacts(points, normals, "spatial"), rng.uniform(0.3, 1.2, size=L)))
    gate = np.random.default_rng(3)
    for _ in range(2):  # the reviewer's third random grasp of 3 contacts at mu = 0.9327
        normals = gate.normal(size=(3, 3))
        normals /= np.linalg.norm(normals, axis=1)[:, None]
        points = -0.05 * normals + gate.normal(scale=0.01, size=(3, 3))
    cases.append((_contacts(points, normals, "spatial"), np.full(3, 0.9327)))
    for kin, mu in [cases[0], cases[-2], cases[-1]]:
        maps = contact_wrench_maps(kin, np.zeros(3), 0.05, "spatial")
        exact = epsilon_exact_cones(kin, mu, maps, "spatial", 16)
        inner = _epsilon_l1(kin, mu, 24)
        outer = _epsilon_l1(kin, mu / math.cos(math.pi / 24), 24)
        assert inner * (1 - 1e-9) - 1e-12 <= exact <= outer * (1 + 1e-9) + 1e-12, \
            (inner, exact, outer)
    # the last: no closure with 16 edges; with 64 inscribed edges epsilon_l1 = 7.54e-4 (computed
    # once, 20 s of qhull), a lower bound of the exact one
    assert _epsilon_l1(*cases[-1], 16) == 0.0
    kin, mu = cases[-1]
    assert epsilon_exact_cones(kin, mu, contact_wrench_maps(kin, np.zeros(3), 0.05, "spatial"),
                               "spatial", 16) >= 7.54e-4
    kin, mu = cases[-2]
    maps = contact_wrench_maps(kin, np.zeros(3), 0.05, "spatial")
    assert epsilon_exact_cones(kin, mu, maps, "spatial", 16) > \
        _epsilon_l1(kin, mu, 16) / math.cos(math.pi / 16)


def test_the_linf_space_contains_the_l1_space():
    """Each contact's normal force up to 1 N (L-inf) allows every wrench of a total of 1 N (L1):
    epsilon_linf >= epsilon_l1; the Minkowski sum of two segments is their parallelogram."""
    kin = _contacts([[-0.03, 0, 0], [0.03, 0, 0], [0, 0.03, 0]],
                    [[1, 0, 0], [-1, 0, 0], [0, -1, 0]], "planar")
    wrenches, _ = _wrenches(kin, np.full(3, 0.4), 2, "planar", length=0.03)
    l1 = hull_epsilon(wrenches.reshape(-1, 3))[0]
    linf = hull_epsilon(minkowski_hull([np.vstack([np.zeros((1, 3)), w]) for w in wrenches]))[0]
    assert 0.0 < l1 <= linf
    square = minkowski_hull([np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([[0.0, 0.0],
                                                                          [0.0, 1.0]])])
    assert sorted(map(tuple, square.tolist())) == [(0, 0), (0, 1), (1, 0), (1, 1)]
    # in space: the support-function search equals qhull's hull of the Minkowski sum (a turned
    # tetrahedron of contacts, 4-edge pyramids: 5^4 points)
    corners = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / math.sqrt(3)
    normals = -corners @ pin.exp3(np.array([0.3, -0.2, 0.5])).T
    spatial = _contacts(-0.05 * normals, normals, "spatial")
    wrenches, _ = _wrenches(spatial, np.full(4, 0.5), 4, "spatial", length=0.05)
    l1, _, planes = hull_epsilon(wrenches.reshape(-1, 6))
    by_hull = hull_epsilon(minkowski_hull([np.vstack([np.zeros((1, 6)), w])
                                           for w in wrenches]))[0]
    assert 0.0 < l1 <= by_hull
    assert epsilon_linf(wrenches, planes) == pytest.approx(by_hull, rel=1e-7)


def test_measures_do_not_depend_on_contact_order_or_the_world_frame():
    """Reordering the contacts and rotating and shifting the whole grasp leave epsilon, the volume
    and G_O's singular values unchanged (to 1e-10)."""
    rng = np.random.default_rng(4)
    normals = rng.normal(size=(4, 3))
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    points = -0.04 * normals + rng.normal(scale=0.005, size=(4, 3))
    mu = np.array([0.5, 0.6, 0.7, 0.8])

    def measures(points, normals, mu, centre):
        kin = _contacts(points, normals, "spatial")
        wrenches, maps = _wrenches(kin, mu, 8, "spatial", 0.05, centre)
        epsilon, volume, _ = hull_epsilon(wrenches.reshape(-1, 6))
        sigma = np.linalg.svd(np.concatenate(list(maps), axis=1), compute_uv=False)
        return np.array([epsilon, volume, *sigma])

    base = measures(points, normals, mu, np.zeros(3))
    order = [2, 0, 3, 1]
    R, t = pin.exp3(rng.normal(size=3)), rng.normal(size=3)
    moved = measures((points @ R.T + t)[order], (normals @ R.T)[order], mu[order], t)
    # (a rotation of the tangents about the normal turns each pyramid: compare with many edges)
    np.testing.assert_allclose(moved[2:], base[2:], rtol=1e-10)
    np.testing.assert_allclose(moved[:2], base[:2], rtol=0.02)
    same = measures(points[order], normals[order], mu[order], np.zeros(3))
    np.testing.assert_allclose(same, base, rtol=1e-10)


def test_a_planar_grasp_and_its_spatial_embedding_agree():
    """The in-plane part of a planar grasp embedded in 3-D: G_O's in-plane singular values are
    among the spatial ones, and mu* of an in-plane wrench is the same."""
    kin2 = _contacts([[-0.03, 0, 0], [0.03, 0.01, 0]], [[1, 0, 0], [-1, 0, 0]], "planar")
    kin3 = _contacts(kin2.points, kin2.normals, "spatial")
    for kin, mode in ((kin2, "planar"), (kin3, "spatial")):
        maps = contact_wrench_maps(kin, np.zeros(3), 1.0, mode)
        d = 2 if mode == "planar" else 3
        kin.G_O = np.concatenate([m[:, :d] for m in maps], axis=1)
        kin.J = np.zeros((2 * d, 1))
    s2 = np.linalg.svd(kin2.G_O, compute_uv=False)
    s3 = np.linalg.svd(kin3.G_O, compute_uv=False)
    for value in s2:
        assert np.min(np.abs(s3 - value)) <= 1e-12
    w2 = np.array([0.0, -1.0, 0.0])  # 1 N down in the plane, no torque
    w3 = np.array([0.0, -1.0, 0.0, 0.0, 0.0, 0.0])
    settings = QualitySettings()
    assert mu_star(kin2, None, w2, settings) == pytest.approx(mu_star(kin3, None, w3, settings),
                                                           rel=1e-5)


def _statics(points, normals, mode: str):
    """A grasp state of contacts alone (G_O about the origin, no joints) for mu*."""
    kin = _contacts(points, normals, mode)
    d = 2 if mode == "planar" else 3
    kin.G_O = np.concatenate([m[:, :d] for m in contact_wrench_maps(kin, np.zeros(3), 1.0, mode)],
                             axis=1)
    kin.J = np.zeros((len(kin.points) * d, 1))
    return kin


@pytest.mark.parametrize("mode", ["planar", "spatial"])
@pytest.mark.parametrize("theta", [0.1, 0.4, 0.9])
@pytest.mark.parametrize("weight", [1e-5, 2.0, 200.0])
def test_mu_star_of_a_block_on_an_incline_is_the_tangent(mode, theta, weight):
    """One contact below G with its normal tilted by theta from the vertical holds the weight
    only with the force straight up: mu* = tan(theta) (derived by hand), to 1e-9 relative (the
    search's MU_RTOL is 1e-6; the force it finds is the only one, so the result is exact); the
    commanded mu* with no internal forces is the particular solution's ratio. A weight of 200 N
    needs more than max_normal_force (50 N): the bound rises to what the load needs; one of
    1e-5 N is far below the solver's absolute tolerance on the bound's scale (once 2e-3 off)."""
    normal = [[math.sin(theta), math.cos(theta), 0.0]]
    kin = _statics([[0.0, -0.02, 0.0]], normal, mode)
    w = np.array([0.0, weight, 0.0] if mode == "planar" else [0.0, weight, 0.0, 0.0, 0.0, 0.0])
    settings = QualitySettings()
    assert mu_star(kin, None, w, settings) == pytest.approx(math.tan(theta), rel=1e-9)
    f0 = np.linalg.lstsq(kin.G_O, w, rcond=None)[0]
    fixed = SimpleNamespace(f0=f0, F=np.zeros((f0.size, 0)))
    assert mu_star(kin, fixed, w, settings) == pytest.approx(math.tan(theta), rel=1e-9)
    # above mu_max: infinite
    assert mu_star(kin, None, w, QualitySettings(mu_max=0.9 * math.tan(theta))) == math.inf


@pytest.mark.parametrize("failure", ["NumericalError", "AlmostDualInfeasible"])
def test_a_failed_solve_does_not_end_a_mu_star_search(monkeypatch, failure):
    """A block on an incline (mu* = tan(theta)): when Clarabel fails on the first step (no point,
    or a status that is no proof: neither gives a force), the search goes on from the known
    force and still finds tan(theta) to 1e-9 (it once returned inf); a lower bound above mu_max
    is inf; a search that reaches MU_TRIALS says so (SearchWarning) and returns what a force
    attains."""
    theta = 0.4
    kin = _statics([[0.0, -0.02, 0.0]], [[math.sin(theta), math.cos(theta), 0.0]], "planar")
    w = np.array([0.0, 2.0, 0.0])
    known = np.linalg.pinv(kin.G_O) @ w  # (the only force)
    solve, calls = ConicProgram.solve, []

    def failing_first(program):
        solution = solve(program)
        calls.append(solution.status)
        if len(calls) == 1:
            return dataclasses.replace(solution, x=np.full_like(solution.x, np.nan),
                                       status=failure)
        return solution

    monkeypatch.setattr(ConicProgram, "solve", failing_first)
    assert mu_star(kin, None, w, QualitySettings(), known=known) == pytest.approx(
        math.tan(theta), rel=1e-9)
    assert len(calls) > 1
    monkeypatch.setattr(ConicProgram, "solve", solve)
    assert mu_star(kin, None, w, QualitySettings(mu_max=0.3), lower=0.5) == math.inf
    monkeypatch.setattr(quality, "MU_TRIALS", 1)
    with pytest.warns(SearchWarning, match="without a proof"):
        found = mu_star(kin, None, w, QualitySettings())
    assert math.tan(theta) * (1 - 1e-9) <= found <= QualitySettings().mu_max


@pytest.mark.parametrize("theta", [0.3, 0.7])
def test_a_frictionless_v_support_needs_no_friction(theta):
    """Two contacts at (-+a, -b) with normals (+-sin, cos)(theta) balance the weight with normal
    forces alone (their torques cancel): mu* = 0 to round-off (1e-9)."""
    a, b = 0.03, 0.02
    kin = _statics([[-a, -b, 0.0], [a, -b, 0.0]],
                   [[math.sin(theta), math.cos(theta), 0.0],
                    [-math.sin(theta), math.cos(theta), 0.0]], "planar")
    assert mu_star(kin, None, np.array([0.0, 2.0, 0.0]), QualitySettings()) <= 1e-9


def test_mu_star_of_the_papers_grasp():
    """The paper's design (eq. (33), b = 1) needs mu* of about 0.39 at rest at q0 (0.34-0.39 along
    the motion, docs: notes on the paper): the optimiser finds a design just above it and none just
    below; Lambda_ext can command every internal force, so its mu* is the statics' one, below
    0.8 x 0.3 (feasible at mu = 0.3 with the 0.8 safety)."""
    scenario = load_scenario("paper-sec8")
    grasp = scenario.grasp()
    paper = grasp_quality(grasp, lambda_choice="paper")
    ext = grasp_quality(grasp, lambda_choice="ext")
    assert 0.34 <= paper.mu_star_commanded <= 0.40
    assert ext.mu_star_statics < 0.8 * 0.3
    # Lambda_ext commands every internal force: both mu* are one (taken, not searched twice);
    # the search over its commandable forces alone finds the same value
    ext_design = rest_design(grasp, grasp.q0, grasp.object_pose0, "ext", None)
    assert commands_every_internal_force(ext_design)
    assert ext.mu_star_commanded == ext.mu_star_statics
    assert mu_star(ext_design.grasp_state, ext_design.force_map, ext_design.w_O,
                   QualitySettings()) == pytest.approx(ext.mu_star_statics, rel=1e-5)
    design = rest_design(grasp, grasp.q0, grasp.object_pose0, "paper", None)
    assert not commands_every_internal_force(design)  # (b = 1 of dim ker G_O = 3)
    kin = grasp.initial_state()
    opt = InternalForceOptimizer(safety=1.0, min_normal_force=0.0)
    opt.solve(kin, np.full(grasp.L, 1.0001 * paper.mu_star_commanded), design.force_map)
    with pytest.raises(InfeasibleInternalForces):
        opt.solve(kin, np.full(grasp.L, 0.9999 * paper.mu_star_commanded), design.force_map)
    # the paper's design cannot even hold the object at rest at mu = 0.3: its active interval
    # excludes 0; Lambda_ext's contains it
    assert paper.active_margin[0, 1] < 0.0 or paper.active_margin[0, 0] > 0.0
    assert ext.active_margin[0, 0] < 0.0 < ext.active_margin[0, 1]


def test_friction_ratio_of_forces_found_in_the_cones():
    """Hand-computed rows (n . f, T f) [N]: a loaded contact needs |T f| / (n . f); a nearly
    unloaded one on the boundary of the cones of mu (its ratio off by round-off: 5e-10 N of
    excess on 3e-6 N, within CONE_SLACK of the largest force, 10 N) needs mu when the force was
    found in those cones, its raw ratio otherwise (and so does one beyond the slack); no normal
    force: 0 without tangential force, infinite with it (a sideways push needs infinite
    friction)."""
    loaded = [10.0, 1.0, 0.0]  # needs 0.1
    boundary = [3e-6, 0.2 * 3e-6 + 5e-10, 0.0]  # needs (6e-7 + 5e-10) / 3e-6 = 0.2001667
    rows = np.array([loaded, boundary])
    assert friction_ratio(rows, 0.2) == 0.2
    assert friction_ratio(rows) == pytest.approx(6.005e-7 / 3e-6, rel=1e-12)
    beyond = np.array([loaded, [3e-6, 0.2 * 3e-6 + 5e-9, 0.0]])  # (slack: 1e-10 x 10 N)
    assert friction_ratio(beyond, 0.2) == pytest.approx(6.05e-7 / 3e-6, rel=1e-12)
    assert friction_ratio(np.array([loaded, [0.0, 1e-9, 0.0]]), 0.2) == pytest.approx(0.1)
    assert friction_ratio(np.array([loaded, [0.0, 1e-3, 0.0]]), 0.2) == math.inf
    assert friction_ratio(np.array([loaded, [0.0, 1e-3, 0.0]])) == math.inf
    assert friction_ratio(np.array([loaded, [5.0, 3.0, 4.0]]), 0.2) == 1.0  # (outside: its own)


def _pyramids_hold(kin, F, f0, A_eq, b_eq, mu: float, facets: int, bound: float) -> bool:
    """Whether some f = f0 + F x with A_eq x = b_eq lies inside every contact's pyramid of
    ``facets`` facets inscribed in the cone of mu (planar: the two edges, the cone itself),
    normal forces in [0, ``bound``]. The pyramid lies inside the cone of mu and contains the cone
    of mu cos(pi / facets). HiGHS maximises the smallest facet slack s (at most 1 N) on the LP,
    and the pyramids hold when s* >= -FEASIBILITY_TOL (1e-7 N, the force tolerance of mu*): an
    optimal value, where a plain feasibility LP near the boundary (a thin feasible set) gets
    wrong verdicts from HiGHS."""
    L, Ld = kin.normals.shape[0], F.shape[0]
    d = Ld // L
    angles = (2.0 * np.pi * (np.arange(facets) + 0.5) / facets if d == 3
              else np.array([0.0, np.pi]))
    reach = mu * math.cos(math.pi / facets) if d == 3 else mu
    rows, normal = [], np.zeros((L, Ld))
    for i in range(L):
        n, t = kin.normals[i, :d], kin.tangents[i, :, :d]
        normal[i, d * i: d * i + d] = n
        for a in angles:  # reach n . f >= u . f, u the facet's outward tangent direction
            u = np.cos(a) * t[0] + (np.sin(a) * t[1] if d == 3 else 0.0)
            row = np.zeros(Ld)
            row[d * i: d * i + d] = reach * n - u
            rows.append(row)
    C = np.array(rows)
    n = F.shape[1]
    cost = np.zeros(n + 1)
    cost[-1] = -1.0  # (x, s): maximise s
    res = linprog(cost, A_ub=np.vstack([np.hstack([-C @ F, np.ones((len(C), 1))]),
                                        np.hstack([normal @ F, np.zeros((L, 1))]),
                                        np.hstack([-normal @ F, np.zeros((L, 1))])]),
                  b_ub=np.concatenate([C @ f0, bound - normal @ f0, normal @ f0]),
                  A_eq=np.hstack([A_eq, np.zeros((A_eq.shape[0], 1))]) if A_eq.size else None,
                  b_eq=b_eq if A_eq.size else None,
                  bounds=[(None, None)] * n + [(None, 1.0)], method="highs")
    assert res.status in (0, 2), res.message  # solved, or no balance within the bound at all
    return res.status == 0 and -res.fun >= -FEASIBILITY_TOL


def _assert_bracketed(mu: float, kin, F, f0, A_eq, b_eq, w, settings: QualitySettings,
                      what: str) -> None:
    """mu* against HiGHS on 512-facet pyramids, to 1e-4 relative or 1e-4 absolute (below that
    the LPs' slacks reach HiGHS's own tolerance): the inscribed pyramids of mu* (1 + 1e-4) + 1e-4
    hold the object, the circumscribed ones of mu* (1 - 1e-4) - 1e-4 do not; an infinite mu*:
    not even mu_max's circumscribed pyramids do. The force bound is mu*'s, derived again here:
    max_normal_force, or 1.5 x the normal forces of the least-norm balancing force if larger."""
    L, facets = kin.normals.shape[0], 512
    d = F.shape[0] // L
    least_norm = (np.linalg.pinv(kin.G_O) @ w).reshape(L, d)
    bound = max(settings.max_normal_force, 1.5 * max(
        0.0, max(float(n[:d] @ f) for n, f in zip(kin.normals, least_norm, strict=True))))
    circumscribed = 1.0 / math.cos(math.pi / facets) if d == 3 else 1.0
    args = (kin, F, f0, A_eq, b_eq)
    if not math.isfinite(mu):
        assert not _pyramids_hold(*args, settings.mu_max * (1 - 1e-4) * circumscribed, facets,
                                  bound), what
        return
    assert 0.0 <= mu <= settings.mu_max, what
    assert _pyramids_hold(*args, mu * (1 + 1e-4) + 1e-4, facets, bound), what
    below = (mu * (1 - 1e-4) - 1e-4) * circumscribed
    if below > 0.0:
        assert not _pyramids_hold(*args, below, facets, bound), what


@pytest.mark.parametrize("row", [0, 1, 3, 105, 166, 190, 240, 248, 302, 726])
def test_mu_star_is_bracketed_by_pyramid_lps(row):
    """Sampled grasps (seed 0; 166 and 190 once reported a commanded mu* of 1e-11 that no force
    attains, 105 and 1 one that needed a squeeze without bound; 240 a commanded mu* 6 times the
    statics' one over the same forces, where a bisection took points Clarabel found but whose
    forces missed the cones by round-off as infeasible; 302 and 726 need a contact unloaded, so
    the Dinkelbach steps' t stays 0 above mu* and only the feasibility trials find it): mu* is
    right to 1e-4 against pyramid LPs (:func:`_assert_bracketed`), statics and commanded, and
    the commanded one searched even where it is the statics' (on 240 |F| is 7e6 and |f0| 1e4
    for forces of a few newtons: the search once gave 1.77). Planar (row 3, the paper): the
    cones are exact."""
    scenario, grasp = parse_scenario_grasp(sample_row(row), source=f"row {row}", hands={})
    design = rest_design(grasp, grasp.q0, grasp.object_pose0, "ext",
                         InternalForceOptimizer(scenario.internal_forces, fallback=True))
    settings = QualitySettings(directions=0)
    measures = rest_measures(design, np.array(grasp.mu), settings)
    kin, fm, Ld = design.grasp_state, design.force_map, grasp.Ld
    cases = {"mu_star_statics": (np.eye(Ld), np.zeros(Ld), kin.G_O, design.w_O),
             "mu_star_commanded": (fm.F, fm.f0, np.zeros((0, fm.F.shape[1])), np.zeros(0))}
    searched = mu_star(kin, fm, design.w_O, settings)  # (not the statics' one when it is that)
    for key, value in (*measures.items(), ("searched", searched)):
        if key.startswith("passive"):
            continue
        F, f0, A_eq, b_eq = cases.get(key, cases["mu_star_commanded"])
        assert math.isfinite(value)
        _assert_bracketed(value, kin, F, f0, A_eq, b_eq, design.w_O, settings, key)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), count=st.integers(2, 6),
       mode=st.sampled_from(["planar", "spatial"]))
def test_mu_star_of_random_contacts_is_bracketed_by_pyramid_lps(seed, count, mode):
    """Random contacts around a ball (inward normals tilted up to 50 deg, random points), a
    random wrench (gravity plus up to 20 N and 0.5 N m): the statics mu* is right to 1e-4
    against pyramid LPs (:func:`_assert_bracketed`), infinite values included."""
    rng = np.random.default_rng(seed)
    d = 2 if mode == "planar" else 3
    directions = rng.normal(size=(count, 3))
    if mode == "planar":
        directions[:, 2] = 0.0
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    tilt = rng.normal(size=(count, 3))
    if mode == "planar":
        tilt[:, 2] = 0.0
    tilt -= np.sum(tilt * directions, axis=1)[:, None] * directions
    tilt *= np.tan(rng.uniform(0.0, np.radians(50.0), count))[:, None] / np.maximum(
        np.linalg.norm(tilt, axis=1), 1e-12)[:, None]
    normals = -(directions + tilt)
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    kin = _statics(0.04 * directions, normals, mode)
    D = kin.G_O.shape[0]
    w = np.zeros(D)
    w[1] = 2.0  # (weight along -y: the contacts push up)
    w[:d] += rng.uniform(-20.0, 20.0, d) * rng.uniform()
    w[d:] += rng.uniform(-0.5, 0.5, D - d) * rng.uniform()
    quality_settings = QualitySettings()
    Ld = count * d
    _assert_bracketed(mu_star(kin, None, w, quality_settings), kin, np.eye(Ld), np.zeros(Ld),
                      kin.G_O, w, w, quality_settings, f"{mode}, {count} contacts")


def test_passive_capacity_agrees_with_an_lp():
    """The paper's grasp with Lambda_ext: the largest external wrench along +-xi_j that ker J^T
    forces balance inside the (2-D: linear) cones, by scipy's HiGHS on the same LP."""
    grasp = load_scenario("paper-sec8").grasp()
    kin = grasp.initial_state()
    dec = decompose(kin.J, kin.G_O, warn=False)
    mu = np.array(grasp.mu, float)
    f = rest_design(grasp, grasp.q0, grasp.object_pose0, "ext", None).f
    table, worst = passive_capacity(kin, dec, mu, f, QualitySettings(directions=50))
    N, G = dec.ker_J_T, kin.G_O
    rows = []
    for i in range(grasp.L):  # mu n.f -+ t.f >= 0, rows on f
        n, t = kin.normals[i, :2], kin.tangents[i, 0, :2]
        for sign in (-1.0, 1.0):
            row = np.zeros(grasp.Ld)
            row[2 * i: 2 * i + 2] = mu[i] * n + sign * t
            rows.append(row)
    C = np.array(rows)
    for j in range(dec.Xi.shape[1]):
        for k, sign in enumerate((-1.0, 1.0)):
            xi = sign * dec.Xi[:, j]
            # variables (s, y): max s, G N y + s xi = 0, C (f + N y) >= 0
            res = linprog(np.concatenate([[-1.0], np.zeros(N.shape[1])]),
                          A_eq=np.hstack([xi[:, None], G @ N]), b_eq=np.zeros(3),
                          A_ub=-np.hstack([np.zeros((len(C), 1)), C @ N]), b_ub=C @ f,
                          bounds=[(None, 1e6)] + [(None, None)] * N.shape[1], method="highs")
            assert res.status == 0
            assert table[j, k] == pytest.approx(res.x[0], rel=1e-6, abs=1e-8)
    assert 0.0 <= worst <= table.min() + 1e-12


def test_stiffness_limits_and_resolved_hyperstatic_forces():
    """K_O is symmetric positive semi-definite; rigid joints give k_c G_O G_O^T, rigid contacts
    G_O (J K_q^-1 J^T)^+-like limits; the resolved forces balance the wrench and the torques, equal
    the least-norm solution with equal stiffnesses, and load a stiffer contact more."""
    grasp = load_problem("allegro-8")
    kin = grasp.initial_state()
    K = object_stiffness(kin, 1e4, 10.0)
    np.testing.assert_allclose(K, K.T, atol=1e-8 * np.abs(K).max())
    assert np.linalg.eigvalsh(K).min() >= -1e-8 * np.abs(K).max()
    rigid_joints = object_stiffness(kin, 1e4, 1e12)
    np.testing.assert_allclose(rigid_joints, 1e4 * kin.G_O @ kin.G_O.T, rtol=0,
                               atol=1e-8 * np.abs(rigid_joints).max())
    dec = decompose(kin.J, kin.G_O, warn=False)
    assert dec.hyperstatic_forces.shape[1] > 0
    f_any = np.random.default_rng(5).normal(size=grasp.Ld)  # any forces: a consistent (w, tau)
    w, tau = kin.G_O @ f_any, kin.J.T @ f_any
    equal = resolved_forces(kin, w, tau, 1e4)
    np.testing.assert_allclose(kin.G_O @ equal, w, atol=1e-9)
    np.testing.assert_allclose(kin.J.T @ equal, tau, atol=1e-9)
    np.testing.assert_allclose(equal, np.linalg.pinv(np.vstack([kin.G_O, kin.J.T])) @
                               np.concatenate([w, tau]), atol=1e-9)
    k = np.full(grasp.L, 1e4)
    k[0] = 1e6
    stiff = resolved_forces(kin, w, tau, k)
    np.testing.assert_allclose(kin.G_O @ stiff, w, atol=1e-8)
    np.testing.assert_allclose(kin.J.T @ stiff, tau, atol=1e-8)
    # minimal energy: no hyperstatic force h (in ker G_O ∩ ker J^T) lowers sum |f|^2 / k
    h = dec.hyperstatic_forces
    weights = 1.0 / np.repeat(k, 3)
    np.testing.assert_allclose(h.T @ (weights * stiff), 0.0, atol=1e-12)


def test_settings_are_checked():
    with pytest.raises(ConfigurationError, match="facets"):
        QualitySettings(facets=2)
    with pytest.raises(ConfigurationError, match="length"):
        QualitySettings(length=-1.0)


def test_hybrid_grasp_quality_prints_and_writes_json(capsys):
    """`hybrid-grasp quality` on the Allegro grasp: every measure, JSON without NaN (infinite
    values are the strings "inf" and "-inf"), epsilon_linf >= epsilon_l1 (the Minkowski sum of
    4 contacts in 6-D)."""
    from hybrid_grasp.cli import main

    assert main(["quality", "allegro-envelope", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["scenario"] == "allegro-envelope" and report["lambda"] == "ext"
    assert 0.0 < report["epsilon_l1"] <= report["epsilon_exact"] <= report["epsilon_linf"]
    assert len(report["passive_capacity"]) == 4 and len(report["active_margin"]) == 2
    assert main(["quality"]) == 0
    text = capsys.readouterr().out
    assert "Ferrari-Canny epsilon: L1 0.09093" in text and "mu*: statics 0.1869" in text


def test_infeasible_and_unbounded_capacities_are_told_apart(capsys):
    """The paper's design (eq. (33)) is already outside a cone: along +-xi_1 no wrench restores
    it ("-inf" in JSON), while Lambda_ext's capacities are finite; on the Allegro grasp with 12
    contacts, whose design lies inside every cone, every capacity is a positive number (Clarabel's
    near-solutions are kept when their point meets the constraints)."""
    from hybrid_grasp.cli import main

    assert main(["quality", "--lambda", "paper", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["passive_capacity"][0] == ["-inf", "-inf"]
    assert report["passive_capacity_worst"] == "-inf"
    grasp = load_problem("allegro-12")
    kin = grasp.initial_state()
    dec = decompose(kin.J, kin.G_O, warn=False)
    f = rest_design(grasp, grasp.q0, grasp.object_pose0, "ext", None).f
    table, _ = passive_capacity(kin, dec, np.array(grasp.mu), f, QualitySettings(directions=0))
    assert np.all(np.isfinite(table)) and np.all(table > 0.0)


def test_active_margins_of_large_designs_are_not_called_infeasible():
    """allegro-8's and allegro-active's intervals reach 1e4 m/s^2, where Clarabel's residuals
    (1e-7 .. 3e-7) exceed an absolute 1e-7: with the tolerance relative to the solution they are
    finite, contain 0 (the rest design holds) and contain the intervals of HiGHS on the 64-face
    pyramids inscribed in the cones (computed once: allegro-8 e_0 [-1259.07, 2135.78],
    allegro-active e_3 [-16542.05, 14619.82]), as the exact cones contain those pyramids."""
    inner = {"allegro-8": (0, -1259.07, 2135.78), "allegro-active": (3, -16542.05, 14619.82)}
    for name, (j, low, high) in inner.items():
        margin = grasp_quality(load_problem(name), settings=QualitySettings(directions=0)
                               ).active_margin
        assert np.all(np.isfinite(margin)) and np.all(margin[:, 0] < 0.0) \
            and np.all(margin[:, 1] > 0.0), (name, margin)
        assert margin[j, 0] <= low * (1 - 1e-6) and margin[j, 1] >= high * (1 - 1e-6)


@pytest.mark.parametrize("mode", ["planar", "spatial"])
def test_a_one_contact_grasp_has_d_singular_values_and_no_active_margin(mode):
    """One contact (Ld < D): G_O's D singular values end in zeros and its isotropy is 0; the
    SAFC directions that no contact force drives get the interval [0, 0] (no error)."""
    grasp = load_problem("single-joint", mode=mode, gravity=False)
    quality = grasp_quality(grasp, settings=QualitySettings(directions=0))
    assert quality.grasp_singular_values.shape == (grasp.D,)
    assert quality.grasp_singular_values[grasp.Ld:].tolist() == [0.0] * (grasp.D - grasp.Ld)
    assert quality.grasp_isotropy == 0.0
    assert np.all(quality.active_margin == 0.0)


def test_resolved_forces_refuse_an_inconsistent_wrench_and_torques():
    """w_O and tau that no contact forces give together: a DecompositionError, not a
    least-squares answer."""
    grasp = load_problem("allegro-4")
    kin = grasp.initial_state()
    f = np.linspace(0.5, 2.0, kin.J.shape[0])
    resolved_forces(kin, kin.G_O @ f, kin.J.T @ f)  # consistent: fine
    with pytest.raises(DecompositionError, match="inconsistent"):
        resolved_forces(kin, kin.G_O @ f + 0.75, kin.J.T @ f)
