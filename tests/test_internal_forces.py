"""Tests of hybrid_grasp.internal_forces: the corrected force map against the constrained dynamics,
the paper's eq. (50), friction cones, and the internal-force optimiser of eq. (51) against exact
solutions (scipy) of small problems and on the paper's Sec. VIII grasp.
"""

from __future__ import annotations

import dataclasses
import warnings
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import linprog, minimize, nnls

from hybrid_grasp import load_scenario
from hybrid_grasp.closure import decompose
from hybrid_grasp.conic import solve_conic
from hybrid_grasp.contacts import tangent_basis
from hybrid_grasp.controller import (
    HybridClosureController,
    design_offline,
    evaluate_state,
)
from hybrid_grasp.exceptions import (
    ConfigurationError,
    DecompositionError,
    FrictionFallbackWarning,
    HyperstaticGraspError,
    InfeasibleInternalForces,
    ShapeError,
    SolverError,
)
from hybrid_grasp.friction import friction_margins, pyramid_constraints, split_forces
from hybrid_grasp.internal_forces import (
    InternalForceMap,
    InternalForceOptimizer,
    contact_forces,
    internal_force_map,
    motion_torque,
    paper_force_map,
)
from hybrid_grasp.inverse_kinematics import solve_hand_configuration
from hybrid_grasp.problems import load_problem
from hybrid_grasp.trajectory import DesiredMotion, MotionSettings
from tests.spatial_grasps import (
    STATE_KINDS,
    constrained_dynamics,
    random_state,
)

LAMBDAS = ("ext", "paper")


# ---------------------------------------------------------------------- helpers
def _contact_layer(normals: np.ndarray) -> SimpleNamespace:
    """Contact frames only: the normals and tangents (all the cones and the optimiser read)."""
    d = 2 if np.all(normals[:, 2] == 0.0) else 3
    tangents = np.array([tangent_basis(n, d) for n in normals])
    return SimpleNamespace(normals=normals, tangents=tangents)


def _random_normals(rng, L: int, d: int) -> np.ndarray:
    n = rng.normal(size=(L, 3))
    if d == 2:
        n[:, 2] = 0.0
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def _reference_rows(kin: SimpleNamespace, mu_s: np.ndarray, min_normal: float, facets: int):
    """Cone rows C f >= l written from (9): 2-D exact; 3-D the pyramid of the module docstring."""
    L, d = kin.normals.shape[0], kin.tangents.shape[1] + 1
    rows, bounds = [], []
    for i in range(L):
        n = kin.normals[i, :d]
        if d == 2:
            t = kin.tangents[i, 0, :2]
            faces = [mu_s[i] * n - t, mu_s[i] * n + t]
        else:
            t1, t2 = kin.tangents[i]
            faces = [mu_s[i] * np.cos(np.pi / facets) * n
                     - (np.cos(2 * np.pi * j / facets) * t1 + np.sin(2 * np.pi * j / facets) * t2)
                     for j in range(facets)]
        for face in [*faces, n]:
            row = np.zeros(L * d)
            row[i * d:(i + 1) * d] = face
            rows.append(row)
        bounds += [0.0] * len(faces) + [min_normal]
    return np.array(rows), np.array(bounds)


def _inside_cone_sample(rng, kin, mu_s, i):
    """A force at contact i strictly inside its cone: n in [2, 5], |t| < 0.5 mu_s n."""
    d = kin.tangents.shape[1] + 1
    n = rng.uniform(2.0, 5.0)
    t = rng.normal(size=d - 1)
    t *= rng.uniform(0.0, 0.5) * mu_s[i] * n / np.linalg.norm(t)
    return (n * kin.normals[i] + t @ kin.tangents[i])[:d]


def _random_problem(d: int, seed: int, L: int = 3):
    """A feasible random force map f = f0 + F x (b = 3 in 2-D, 4 in 3-D) with torque data."""
    rng = np.random.default_rng(seed)
    b = 3 if d == 2 else 4
    kin = _contact_layer(_random_normals(rng, L, d))
    mu = rng.uniform(0.4, 1.0, L)
    F = rng.normal(size=(L * d, b))
    x_star = rng.normal(size=b)
    f_star = np.concatenate([_inside_cone_sample(rng, kin, 0.8 * mu, i) for i in range(L)])
    M = 5
    Lambda = np.linalg.qr(rng.normal(size=(M, b)))[0]
    force_map = InternalForceMap(f_star - F @ x_star, F, rng.normal(size=M), Lambda)
    return kin, mu, force_map, x_star, rng.normal(size=M)


def _slsqp(objective, gradient, A, lower, x0):
    """min objective(x) subject to A x >= lower, by SLSQP with tight tolerances."""
    result = minimize(objective, x0, jac=gradient, method="SLSQP",
                      constraints=[{"type": "ineq", "fun": lambda x: A @ x - lower,
                                    "jac": lambda x: A}],
                      options={"ftol": 1e-12, "maxiter": 2000})
    assert result.success, result.message
    return result.x


def _kkt_certificate(gradient, A, lower, x, active_tol=1e-7) -> float:
    """Residual of stationarity grad = A_active^T y with y >= 0 (non-negative least squares).

    Zero (with x feasible) proves that x minimises a convex objective subject to A x >= lower.
    """
    active = A @ x - lower < active_tol
    if not np.any(active):
        return float(np.linalg.norm(gradient))
    _, residual = nnls(A[active].T, gradient)
    return float(residual)


def _max_margin_lp(C, l, force_map, normal_rows, max_normal):
    """max s subject to C (f0 + F x) - l >= s and n <= max_normal, by linprog (HiGHS)."""
    F, f0 = force_map.F, force_map.f0
    b = F.shape[1]
    A_ub = np.vstack([np.hstack([-C @ F, np.ones((C.shape[0], 1))]),
                      np.hstack([normal_rows @ F, np.zeros((normal_rows.shape[0], 1))])])
    b_ub = np.concatenate([C @ f0 - l, max_normal - normal_rows @ f0])
    cost = np.zeros(b + 1)
    cost[-1] = -1.0
    result = linprog(cost, A_ub=A_ub, b_ub=b_ub, bounds=[(None, None)] * (b + 1), method="highs")
    assert result.status == 0, result.message
    return result.x[-1], result.x[:b]


# ---------------------------------------------------------------------- force map vs dynamics
def _controller_step(sample, lambda_choice, seed):
    grasp = sample.grasp
    motion = DesiredMotion(grasp.object.pose, MotionSettings(), grasp.mode)
    controller = HybridClosureController(
        grasp, motion, lambda_choice=lambda_choice,
        optimizer=InternalForceOptimizer(fallback=True))
    rng = np.random.default_rng(1000 + seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FrictionFallbackWarning)
        return controller.step(0.3, sample.q, sample.v, sample.pose, sample.v_O,
                               rng.normal(size=grasp.Ld))


@pytest.mark.parametrize("kind", STATE_KINDS)
@pytest.mark.parametrize("lambda_choice", LAMBDAS)
@pytest.mark.parametrize("seed", (0, 1))
def test_predicted_forces_are_the_constraint_forces(kind, lambda_choice, seed):
    """f_predicted, internal_force_map and contact_forces equal the KKT forces to 1e-9 N."""
    sample = random_state(kind, seed)
    step = _controller_step(sample, lambda_choice, seed)
    true = constrained_dynamics(sample.grasp, sample.q, sample.v, sample.pose, sample.v_O,
                                step.tau).f
    s = step.state
    w_O = s.required_wrench(step.u_p)
    np.testing.assert_allclose(step.f_predicted, true, rtol=0, atol=1e-9)
    force_map = internal_force_map(s.dec, s.Lambda, w_O)
    np.testing.assert_allclose(force_map.forces(step.u_I), true, rtol=0, atol=1e-9)
    tau_c = motion_torque(s.dec, w_O) + s.Lambda @ step.u_I
    np.testing.assert_allclose(contact_forces(s.dec, tau_c, w_O), true, rtol=0, atol=1e-9)
    assert np.linalg.norm(true) > 0.1


@pytest.mark.parametrize("kind", STATE_KINDS)
@pytest.mark.parametrize("lambda_choice", LAMBDAS)
def test_force_map_balances_torques_and_wrench(kind, lambda_choice):
    """J^T (f0 + F x) = tau_c0 + Lambda x and G_O (f0 + F x) = w_O for any x and w_O."""
    sample = random_state(kind, 3)
    state = evaluate_state(sample.grasp, sample.q, sample.v, sample.pose, sample.v_O,
                           lambda_choice=lambda_choice)
    dec = state.dec
    rng = np.random.default_rng(5)
    w_O = rng.normal(size=sample.grasp.D)
    force_map = internal_force_map(dec, state.Lambda, w_O)
    x = rng.normal(size=state.Lambda.shape[1])
    f = force_map.forces(x)
    np.testing.assert_allclose(dec.J.T @ f, force_map.tau_c0 + state.Lambda @ x, atol=1e-10)
    np.testing.assert_allclose(dec.G_O @ f, w_O, atol=1e-10)
    np.testing.assert_allclose(dec.G_O @ force_map.F, 0.0, atol=1e-10)
    # the motion torque produces exactly the SAFC component of the wrench
    np.testing.assert_allclose(dec.E_P2_G_OJ @ force_map.tau_c0, dec.E_P2_tilde @ w_O, atol=1e-10)


def test_contact_forces_errors():
    # hyperstatic: two palm contacts and a fingertip (planar)
    points = np.array([[0.0, 0.0], [0.1, 0.05], [0.05, 0.2]])
    G_O = np.hstack([np.array([[1.0, 0.0], [0.0, 1.0], [-p[1], p[0]]]) for p in points])
    J = np.zeros((6, 2))
    J[4:] = [[0.3, -0.1], [0.2, 0.25]]
    dec = decompose(J, G_O)
    tau_c = J.T @ np.array([0, 0, 0, 0, 1.0, 2.0])
    w_O = G_O @ np.array([0.5, 1.0, -0.2, 0.3, 1.0, 2.0])
    with pytest.raises(HyperstaticGraspError) as info:
        contact_forces(dec, tau_c, w_O)
    assert info.value.dimension == 1
    f = contact_forces(dec, tau_c, w_O, least_norm=True)
    np.testing.assert_allclose(J.T @ f, tau_c, atol=1e-12)
    np.testing.assert_allclose(G_O @ f, w_O, atol=1e-12)
    # inconsistent: the paper's grasp cannot produce an SAFC moment with zero torques
    sample = random_state("paper", 0)
    kin = sample.grasp.state(sample.q, sample.pose)
    dec = decompose(kin.J, kin.G_O)
    with pytest.raises(DecompositionError):
        contact_forces(dec, np.zeros(sample.grasp.M), dec.E_P2_tilde[0])


# ---------------------------------------------------------------------- the paper's eq. (50)
@pytest.mark.parametrize("lambda_choice", LAMBDAS)
def test_paper_force_map_differs_from_the_true_forces(lambda_choice):
    """On the paper's grasp eq. (50) misses the passive forces by newtons; with Lambda_ext its
    forces do not even balance the object (G_O f_(50) != w_O)."""
    grasp, motion = _paper_motion()
    controller = HybridClosureController(grasp, motion, lambda_choice=lambda_choice,
                                         optimizer=InternalForceOptimizer(fallback=True))
    q, v, v_O = grasp.q0, np.zeros(grasp.M), np.zeros(grasp.D)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FrictionFallbackWarning)
        step = controller.step(0.0, q, v, grasp.object.pose, v_O, np.zeros(grasp.Ld))
    true = constrained_dynamics(grasp, q, v, grasp.object.pose, v_O, step.tau).f
    s = step.state
    w_O = s.required_wrench(step.u_p)
    f50 = paper_force_map(s.dec, s.Lambda, w_O, step.u_I)
    assert np.abs(f50 - true).max() > 1.0  # [N]; measured 2.92 N (ext) and 2.73 N (paper)
    residual = np.linalg.norm(s.dec.G_O @ f50 - w_O)
    if lambda_choice == "ext":
        assert residual > 0.1  # measured 0.99 N
    else:  # Lambda in ker G_OJ: eq. (50) balances the object but not the joint torques
        assert residual < 1e-9 * np.linalg.norm(w_O)
        assert np.linalg.norm(s.dec.J.T @ f50 - s.dec.J.T @ true) > 0.1


# ---------------------------------------------------------------------- friction cones
@pytest.mark.parametrize(("seed", "safety", "min_normal"), [(0, 1.0, 0.0), (1, 0.8, 0.5),
                                                            (2, 0.5, 2.0)])
def test_planar_cone_rows_are_the_exact_cone(seed, safety, min_normal):
    rng = np.random.default_rng(seed)
    L = 4
    kin = _contact_layer(_random_normals(rng, L, 2))
    mu = rng.uniform(0.2, 1.0, L)
    cones = pyramid_constraints(kin.normals, kin.tangents, mu, safety=safety,
                                min_normal_force=min_normal)
    assert cones.C.shape == (3 * L, 2 * L)
    assert np.count_nonzero(cones.is_normal_bound) == L
    np.testing.assert_array_equal(np.bincount(cones.contact), [3] * L)
    # the smallest row slack of each contact is exactly min(mu_s n - |t|, n - f_min)
    forces = rng.normal(scale=3.0, size=(500, 2 * L))
    for f in forces:
        per_contact = f.reshape(L, 2)
        normal = np.einsum("ij,ij->i", per_contact, kin.normals[:, :2])
        tangential = np.einsum("ij,ij->i", per_contact, kin.tangents[:, 0, :2])
        exact = np.minimum(safety * mu * normal - np.abs(tangential), normal - min_normal)
        np.testing.assert_allclose(cones.margins_per_contact(f, L), exact, rtol=0, atol=1e-12)


@pytest.mark.parametrize("facets", [3, 4, 8, 16])
def test_spatial_pyramid_is_inscribed_in_the_cone(facets):
    rng = np.random.default_rng(facets)
    L, safety = 3, 0.8
    kin = _contact_layer(_random_normals(rng, L, 3))
    mu = rng.uniform(0.3, 1.0, L)
    mu_s = safety * mu
    cones = pyramid_constraints(kin.normals, kin.tangents, mu, safety=safety,
                                min_normal_force=0.0, facets=facets)
    assert cones.C.shape == (L * (facets + 1), 3 * L)
    np.testing.assert_array_equal(np.bincount(cones.contact), [facets + 1] * L)
    C_ref, l_ref = _reference_rows(kin, mu_s, 0.0, facets)
    np.testing.assert_allclose(cones.C, C_ref, atol=1e-15)
    np.testing.assert_array_equal(cones.l, l_ref)
    # every pyramid-feasible force is inside the exact (safety-scaled) cone
    forces = rng.normal(scale=2.0, size=(4000, 3 * L))
    inside_pyramid = 0
    for f in forces:
        ok = cones.margins_per_contact(f, L) >= 0
        inside_pyramid += int(ok.sum())
        margins = friction_margins(kin.normals, kin.tangents, f, mu_s)
        assert np.all(margins[ok] >= -1e-12)
    assert inside_pyramid > 50  # the sample hits the pyramid
    # the pyramid touches the cone along its edges, at angles (2j + 1) pi / k
    for i in range(L):
        for j in range(facets):
            angle = (2 * j + 1) * np.pi / facets
            t = np.cos(angle) * kin.tangents[i, 0] + np.sin(angle) * kin.tangents[i, 1]
            f = np.zeros(3 * L)
            f[3 * i:3 * i + 3] = kin.normals[i] + mu_s[i] * t
            slack = (cones.C @ f - cones.l)[cones.contact == i][:facets]
            assert np.sort(slack)[:2] == pytest.approx([0.0, 0.0], abs=1e-12)
            assert friction_margins(kin.normals, kin.tangents, f, mu_s)[i] == pytest.approx(
                0.0, abs=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"safety": 0.0}, "safety"), ({"safety": 1.2}, "safety"), ({"facets": 2}, "facets")],
)
def test_cone_constraints_reject_bad_settings(kwargs, message):
    kin = _contact_layer(np.array([[0.0, 0.0, 1.0]]))
    with pytest.raises(ShapeError, match=message):
        pyramid_constraints(kin.normals, kin.tangents, np.array([0.5]), **kwargs)


@pytest.mark.parametrize(
    ("kwargs"),
    [{"criterion": "energy"}, {"min_normal_force": -1.0},
     {"min_normal_force": 5.0, "max_normal_force": 5.0}, {"safety": 0.0}, {"safety": 1.2},
     {"facets": 2}, {"facets": 4.5}, {"qp_solver": "osqp"}],
)
def test_optimizer_rejects_bad_settings(kwargs):
    with pytest.raises(ConfigurationError):
        InternalForceOptimizer(**kwargs)


def test_split_forces_and_margins_known_values():
    kin2 = _contact_layer(np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]))
    f = np.array([0.3, 2.0, -4.0, 1.0])  # tangent t = z x n: (-1, 0) and (0, -1)
    normal, tangential = split_forces(kin2.normals, kin2.tangents, f)
    np.testing.assert_allclose(normal, [2.0, 4.0])
    np.testing.assert_allclose(tangential[:, 0], [-0.3, -1.0])
    np.testing.assert_allclose(
        friction_margins(kin2.normals, kin2.tangents, f, np.array([0.5, 0.2])), [0.7, -0.2])
    kin3 = _contact_layer(np.array([[0.0, 0.0, 1.0]]))
    f3 = np.array([0.3, -0.4, 2.0])
    normal, tangential = split_forces(kin3.normals, kin3.tangents, f3)
    assert normal[0] == pytest.approx(2.0)
    assert np.linalg.norm(tangential[0]) == pytest.approx(0.5)
    assert friction_margins(kin3.normals, kin3.tangents, f3,
                            np.array([0.5]))[0] == pytest.approx(0.5)


# ---------------------------------------------------------------------- optimiser vs exact
@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("criterion", ["force", "torque"])
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("qp_solver", ["proxqp", "clarabel"])
def test_optimizer_matches_slsqp(d, criterion, seed, qp_solver):
    kin, mu, force_map, x_star, torque_offset = _random_problem(d, seed)
    opt = InternalForceOptimizer(criterion=criterion, safety=0.8, min_normal_force=0.5,
                                 qp_solver=qp_solver)
    sol = opt.solve(kin, mu, force_map, torque_offset=torque_offset)
    C, l = _reference_rows(kin, 0.8 * mu, 0.5, opt.settings.facets)
    F, f0, Lam = force_map.F, force_map.f0, force_map.Lambda
    if criterion == "force":
        def objective(x):
            return 0.5 * np.sum((f0 + F @ x) ** 2)

        def gradient(x):
            return F.T @ (f0 + F @ x)
    else:
        def objective(x):
            return 0.5 * np.sum((torque_offset + Lam @ x) ** 2)

        def gradient(x):
            return Lam.T @ (torque_offset + Lam @ x)
    A, lower = C @ F, l - C @ f0
    x_ref = _slsqp(objective, gradient, A, lower, x_star)
    assert objective(sol.f_tilde) == pytest.approx(objective(x_ref), rel=1e-8, abs=1e-10)
    np.testing.assert_allclose(sol.f_tilde, x_ref, atol=1e-5 * (1 + np.abs(x_ref).max()))
    # an exact optimality certificate for ProxQP's answer
    g = gradient(sol.f_tilde)
    assert _kkt_certificate(g, A, lower, sol.f_tilde) < 1e-6 * max(1.0, np.linalg.norm(g))
    assert not sol.fallback and sol.criterion == criterion
    assert sol.solution is not None and sol.solution.found
    # constraints hold, the minimum normal force included, and the optimum touches some of them
    assert sol.design_margins.min() >= -1e-8
    normal, _ = split_forces(kin.normals, kin.tangents, sol.f)
    assert normal.min() >= 0.5 - 1e-8
    assert (C @ sol.f - l).min() < 1e-6
    np.testing.assert_allclose(sol.f, f0 + F @ sol.f_tilde, atol=1e-14)
    np.testing.assert_allclose(sol.margins, friction_margins(kin.normals, kin.tangents, sol.f, mu),
                               atol=1e-14)


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_margin_criterion_matches_linprog(d, seed):
    kin, mu, force_map, _, _ = _random_problem(d, seed)
    opt = InternalForceOptimizer(criterion="margin", safety=0.8, min_normal_force=0.5,
                                 max_normal_force=20.0)
    sol = opt.solve(kin, mu, force_map)
    C, l = _reference_rows(kin, 0.8 * mu, 0.5, opt.settings.facets)
    normal_rows = np.vstack([np.kron(np.eye(3)[i], kin.normals[i, :d]) for i in range(3)])
    s_star, _ = _max_margin_lp(C, l, force_map, normal_rows, 20.0)
    assert s_star > 0.0
    assert sol.design_margins.min() == pytest.approx(s_star, abs=1e-7)
    assert split_forces(kin.normals, kin.tangents, sol.f)[0].max() <= 20.0 + 1e-7
    assert sol.criterion == "margin" and not sol.fallback


def _infeasible_problem():
    """Planar, three contacts, b = 1; contact 1 cannot be kept in its cone by any f~.

    Contacts 0 and 2 carry fixed forces (n = 10 N, t = 0). Contact 1 has n = 1 + f~, t = 1 + f~ / 2
    (t / n > 1/2 > mu_s = 0.24 for n > 0). Its best margin is at f~ = -1 (n = 0, t = 1/2): the
    cone row 0.24 n - t and the minimum-normal row n - 0.5 are both -0.5 there.
    """
    kin = _contact_layer(np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]))
    mu = np.full(3, 0.3)
    n1, t1 = kin.normals[1, :2], kin.tangents[1, 0, :2]
    f0 = np.concatenate([[10.0, 0.0], 1.0 * n1 + 1.0 * t1, [-10.0, 0.0]])
    F = np.zeros((6, 1))
    F[2:4, 0] = n1 + 0.5 * t1
    return kin, mu, InternalForceMap(f0, F, np.zeros(2), np.array([[1.0], [0.0]]))


@pytest.mark.parametrize("criterion", ["force", "torque", "margin"])
def test_infeasible_internal_forces_name_the_contacts(criterion):
    kin, mu, force_map = _infeasible_problem()
    opt = InternalForceOptimizer(criterion=criterion, safety=0.8, min_normal_force=0.5)
    with pytest.raises(InfeasibleInternalForces) as info:
        opt.solve(kin, mu, force_map, time=0.25)
    assert info.value.contacts == [1]
    assert info.value.time == 0.25
    assert len(info.value.margins) == 3
    assert info.value.margins[1] == pytest.approx(-0.5, abs=1e-7)
    assert "t = 0.2500 s" in str(info.value)


def test_fallback_returns_the_maximum_margin_solution():
    kin, mu, force_map = _infeasible_problem()
    opt = InternalForceOptimizer(criterion="force", safety=0.8, min_normal_force=0.5, fallback=True)
    with pytest.warns(FrictionFallbackWarning, match=r"contacts \[1\]"):
        sol = opt.solve(kin, mu, force_map, time=0.5)
    assert sol.fallback and sol.criterion == "margin"
    C, l = _reference_rows(kin, 0.8 * mu, 0.5, opt.settings.facets)
    normal_rows = np.vstack([np.kron(np.eye(3)[i], kin.normals[i, :2]) for i in range(3)])
    s_star, _ = _max_margin_lp(C, l, force_map, normal_rows, opt.settings.max_normal_force)
    assert s_star == pytest.approx(-0.5, abs=1e-9)
    assert sol.design_margins.min() == pytest.approx(s_star, abs=1e-7)
    assert sol.f_tilde[0] == pytest.approx(-1.0, abs=1e-6)
    assert sol.design_margins[[0, 2]].min() > 0.0


@pytest.mark.parametrize("load", [1e4, 1e7])
def test_a_lost_grasps_huge_loads_still_get_the_maximum_margin_solution(load):
    """The infeasible problem with its fixed forces times ``load`` (forces of a grasp the
    contacts have left, as a frictional run meets them): the maximum-margin program is feasible
    by construction, and its solution is HiGHS's (relative 1e-9), not a SolverError."""
    kin, mu, force_map = _infeasible_problem()
    force_map = InternalForceMap(load * force_map.f0, force_map.F, force_map.tau_c0,
                                 force_map.Lambda)
    opt = InternalForceOptimizer(criterion="force", safety=0.8, min_normal_force=0.5,
                                 fallback=True)
    with pytest.warns(FrictionFallbackWarning):
        sol = opt.solve(kin, mu, force_map)
    C, l = _reference_rows(kin, 0.8 * mu, 0.5, opt.settings.facets)
    normal_rows = np.vstack([np.kron(np.eye(3)[i], kin.normals[i, :2]) for i in range(3)])
    bound = 1.5 * float((normal_rows @ force_map.f0).max())  # (the load's, above 50 N)
    s_star, _ = _max_margin_lp(C, l, force_map, normal_rows, bound)
    assert s_star < 0.0
    assert sol.design_margins.min() == pytest.approx(s_star, rel=1e-9)


@pytest.mark.parametrize("violation, accepted", [(0.0, True), (1e-3, False)])
def test_a_fallback_solved_to_reduced_accuracy_is_used_when_its_constraints_hold(
        monkeypatch, violation, accepted):
    """Clarabel's AlmostSolved on the maximum-margin program (met on a random hand): its
    solution is the fallback when its cone residual is within the tolerance, else SolverError."""
    def almost(*args, **kwargs):
        sol = solve_conic(*args, **kwargs)
        return dataclasses.replace(sol, found=False, status="AlmostSolved",
                                   constraint_violation=violation)

    monkeypatch.setattr("hybrid_grasp.internal_forces.solve_conic", almost)
    kin, mu, force_map = _infeasible_problem()
    opt = InternalForceOptimizer(criterion="margin", fallback=True)
    if not accepted:
        with pytest.raises(SolverError, match=r"not solved \(AlmostSolved\)"):
            opt.solve(kin, mu, force_map)
        return
    with pytest.warns(FrictionFallbackWarning):
        sol = opt.solve(kin, mu, force_map)
    assert sol.fallback and sol.solution.status == "AlmostSolved"


def test_no_internal_forces_returns_the_fixed_forces():
    """b = 0: nothing to optimise, the forces are f0 (here inside every cone)."""
    kin, mu, _ = _infeasible_problem()
    f0 = np.array([10.0, 0.0, 0.0, 5.0, -10.0, 0.0])
    empty = InternalForceMap(f0, np.zeros((6, 0)), np.zeros(2), np.zeros((2, 0)))
    sol = InternalForceOptimizer().solve(kin, mu, empty)
    assert sol.solution is None and sol.f_tilde.shape == (0,)
    np.testing.assert_array_equal(sol.f, f0)
    assert sol.design_margins.min() > 0.0


# ---------------------------------------------------------------------- the paper's Sec. VIII
def _paper_motion():
    """The paper's grasp (registry) and its Sec. VIII desired motion (scenario paper-sec8)."""
    grasp = load_problem("paper")
    return grasp, DesiredMotion(grasp.object_pose0, load_scenario("paper-sec8").motion,
                                grasp.mode)


SEC8_OPTIMIZER = InternalForceOptimizer(safety=0.8, min_normal_force=0.5)


def test_paper_grasp_is_feasible_with_lambda_ext():
    grasp, motion = _paper_motion()
    design = design_offline(grasp, motion, SEC8_OPTIMIZER, lambda_choice="ext")
    assert len(design.solutions) == 101
    for t, sol in zip(design.times, design.solutions, strict=True):
        kin = _kin_at(grasp, motion, t)
        normal, _ = split_forces(kin.normals, kin.tangents, sol.f)
        assert not sol.fallback, t
        assert sol.design_margins.min() >= -1e-9, t
        assert sol.margins.min() > 0.0, t
        assert normal.min() >= 0.5 - 1e-9, t
    assert np.all(grasp.mu == 0.3)


def _kin_at(grasp, motion, t):
    pose = motion.at(float(t)).pose
    return grasp.state(solve_hand_configuration(grasp, grasp.q0, pose), pose)


def test_paper_grasp_is_infeasible_with_the_papers_lambda():
    grasp, motion = _paper_motion()
    with pytest.raises(InfeasibleInternalForces) as info:
        design_offline(grasp, motion, SEC8_OPTIMIZER, lambda_choice="paper")
    error = info.value
    assert error.time == 0.0  # the first sample already fails
    assert error.contacts == [i for i, m in enumerate(error.margins) if m < -1e-9]
    assert error.contacts  # measured: C11 and C12 (indices 0 and 1)


def _paper_lambda_force_maps():
    """The force maps (b = 1) along the desired motion, as design_offline builds them."""
    grasp, motion = _paper_motion()
    q, previous, out = grasp.q0, None, []
    for t in np.linspace(0.0, motion.settings.duration, 101):
        desired = motion.at(float(t))
        q = solve_hand_configuration(grasp, q, desired.pose)
        kin = grasp.state(q, desired.pose)
        v = np.linalg.lstsq(kin.J, kin.G_O.T @ desired.twist, rcond=None)[0]
        state = evaluate_state(grasp, q, v, desired.pose, desired.twist, lambda_choice="paper",
                               previous=previous)
        w_O = state.required_wrench(state.E_P2 @ desired.acceleration)
        out.append((float(t), state.grasp_state,
                    internal_force_map(state.dec, state.Lambda, w_O)))
        previous = state
    return grasp, out


def _needed_friction(kin, force_map: InternalForceMap) -> float:
    """min over f~ (scalar) of max over contacts of |t| / n with n > 0, by bisection on mu.

    For a given mu the constraints mu n_i -+ t_i >= 0, n_i >= 0 are linear in f~: their feasible
    set is an interval, empty iff mu is too small.
    """
    L = kin.normals.shape[0]
    normal0, tangent0 = split_forces(kin.normals, kin.tangents, force_map.f0)
    normal1 = np.array([kin.normals[i, :2] @ force_map.F[2 * i:2 * i + 2, 0] for i in range(L)])
    tangent1 = np.array([kin.tangents[i, 0, :2] @ force_map.F[2 * i:2 * i + 2, 0]
                         for i in range(L)])

    def feasible(mu):
        lo, hi = -np.inf, np.inf
        for slope, offset in [(mu * normal1 + s * tangent1, mu * normal0 + s * tangent0[:, 0])
                              for s in (-1.0, 1.0)] + [(normal1, normal0)]:
            for a, c in zip(slope, offset, strict=True):  # a x + c >= 0
                if a > 0:
                    lo = max(lo, -c / a)
                elif a < 0:
                    hi = min(hi, -c / a)
                elif c < 0:
                    return False
        return lo <= hi

    low, high = 0.0, 5.0
    assert feasible(high)
    for _ in range(50):
        middle = 0.5 * (low + high)
        low, high = (low, middle) if feasible(middle) else (middle, high)
    return high


def test_friction_needed_with_the_papers_lambda():
    """With Lambda of eq. (33) (b = 1) the grasp needs mu = 0.34-0.39 > 0.3 along Sec. VIII."""
    grasp, maps = _paper_lambda_force_maps()
    assert maps[0][2].F.shape[1] == 1
    needed = np.array([_needed_friction(kin, fm) for _, kin, fm in maps])
    assert 0.35 <= needed.max() <= 0.41  # measured 0.3946 (t = 0.08 s); 0.3939 at t = 0
    assert needed.min() > 0.3  # measured 0.3398 (t = 0.91 s): mu = 0.3 never suffices
    # cross-check with the optimiser on the first sample: feasible just above, not just below
    _, kin, force_map = maps[0]
    opt = InternalForceOptimizer(safety=1.0, min_normal_force=0.0)
    opt.solve(kin, np.full(grasp.L, 1.001 * needed[0]), force_map)
    with pytest.raises(InfeasibleInternalForces):
        opt.solve(kin, np.full(grasp.L, 0.999 * needed[0]), force_map)


def test_minimum_force_norm_unloads_contact_c12():
    """Minimising ||f||^2 with min_normal_force = 0 leaves C12 (index 1) unloaded (Sec. VIII)."""
    grasp, motion = _paper_motion()
    opt = InternalForceOptimizer(criterion="force", safety=0.8, min_normal_force=0.0)
    design = design_offline(grasp, motion, opt, lambda_choice="ext",
                            times=np.linspace(0.0, 1.0, 11))
    assert grasp.names[1] == "C12"
    for t, sol in zip(design.times, design.solutions, strict=True):
        kin = _kin_at(grasp, motion, t)
        normal, tangential = split_forces(kin.normals, kin.tangents, sol.f)
        assert abs(normal[1]) < 1e-8, t  # measured at most 7e-11 N
        assert abs(sol.margins[1]) < 1e-8, t
        assert np.abs(tangential[1]).max() < 1e-8, t
        assert normal[[0, 2]].min() > 1.0, t  # the other two contacts carry the object


def test_sec8_rotation_has_no_translation():
    """Sanity of the scenario: Sigma_O rotates about its own origin from -1 to 10 deg."""
    _, motion = _paper_motion()
    end = motion.at(1.0).pose
    np.testing.assert_allclose(end.translation, 0.0, atol=1e-15)
    assert np.degrees(pin.log3(end.rotation)[2]) == pytest.approx(10.0)


def test_a_feasible_design_that_proxqp_does_not_solve_goes_to_clarabel():
    """A sampled closed Allegro grasp whose force-criterion QP (8-facet pyramids) ProxQP does not
    solve within its caps (nearly a linear program: the criterion's regularisation is tiny): the
    optimiser solves it with Clarabel instead of falling back (no warning, no error with
    ``fallback=False``); its optimum agrees with scipy's trust-constr on the same QP (objective to
    1e-9 relative, forces to 1e-5 N: the Hessian's condition number is about 1e10)."""
    from scipy.optimize import LinearConstraint

    from hybrid_grasp.conic import ConicSolution
    from hybrid_grasp.sampling import sample_grasps
    from hybrid_grasp.scenario import parse_scenario

    grasp = parse_scenario(sample_grasps(9, seed=0, progress=False)[8]).grasp()
    state = evaluate_state(grasp, grasp.q0, np.zeros(grasp.M), grasp.object_pose0,
                           np.zeros(grasp.D), lambda_choice="ext")
    force_map = internal_force_map(state.dec, state.Lambda,
                                   state.required_wrench(np.zeros(state.E_P2.shape[0])),
                                   least_norm=True)
    optimizer = InternalForceOptimizer()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        design = optimizer.solve(state.grasp_state, grasp.mu, force_map)
    assert not design.fallback and isinstance(design.solution, ConicSolution)
    cones = pyramid_constraints(state.grasp_state.normals, state.grasp_state.tangents, grasp.mu,
                                safety=0.8, min_normal_force=0.5, facets=8)
    F, f0 = force_map.F, force_map.f0
    C, lower = cones.C @ F, cones.l - cones.C @ f0
    H, g = optimizer._objective(force_map, None)
    reference = minimize(lambda x: 0.5 * x @ H @ x + g @ x, np.zeros(F.shape[1]),
                         jac=lambda x: H @ x + g, method="trust-constr",
                         constraints=[LinearConstraint(C, lower, np.inf)],
                         options={"gtol": 1e-12, "xtol": 1e-14, "maxiter": 20000})
    assert np.min(C @ reference.x - lower) >= -1e-9

    def objective(x):
        return 0.5 * x @ H @ x + g @ x

    assert objective(design.f_tilde) == pytest.approx(objective(reference.x), rel=1e-9)
    assert np.max(np.abs(force_map.forces(reference.x) - design.f)) <= 1e-5
