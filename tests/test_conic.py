"""Tests of hybrid_grasp.conic (Clarabel) and of the exact friction cones of the optimiser.

Second formulations: a linear program against SciPy's HiGHS, a quadratic program against ProxQP,
exact second-order cones against 2-D cones (identical) and many-facet pyramids (converging), the
maximum-margin fallback along a run against HiGHS at every instant where it was taken.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.optimize import linprog

from hybrid_grasp import HybridClosureController, decompose
from hybrid_grasp.conic import Cone, cone_violation, solve_conic
from hybrid_grasp.controller import evaluate_state
from hybrid_grasp.exceptions import (
    FrictionFallbackWarning,
    SolverError,
    UnreachableMotionWarning,
)
from hybrid_grasp.friction import pyramid_constraints
from hybrid_grasp.internal_forces import InternalForceOptimizer, internal_force_map
from hybrid_grasp.problems import load_problem
from hybrid_grasp.qp import solve_qp
from hybrid_grasp.simulation import Simulator
from hybrid_grasp.trajectory import DesiredMotion, MotionSettings


@pytest.mark.parametrize("seed", range(5))
def test_linear_program_matches_highs(seed):
    rng = np.random.default_rng(seed)
    n, m = 4, 12
    A = rng.normal(size=(m, n))
    x_feasible = rng.normal(size=n)
    b = A @ x_feasible + rng.uniform(0.1, 1.0, size=m)
    A = np.vstack([A, np.eye(n), -np.eye(n)])  # a box keeps it bounded
    b = np.concatenate([b, np.full(n, 10.0), np.full(n, 10.0)])
    c = rng.normal(size=n)
    ours = solve_conic(c, A, b, [Cone("nonnegative", A.shape[0])])
    ref = linprog(c, A_ub=A, b_ub=b, bounds=[(None, None)] * n, method="highs")
    assert ours.found and ours.status == "Solved"
    assert ours.objective == pytest.approx(ref.fun, abs=1e-8)
    assert ours.iterations < 30


@pytest.mark.parametrize("seed", range(5))
def test_quadratic_program_matches_proxqp(seed):
    rng = np.random.default_rng(10 + seed)
    n, m = 3, 8
    B = rng.normal(size=(n, n))
    H = B @ B.T + 0.1 * np.eye(n)
    g = rng.normal(size=n)
    C = rng.normal(size=(m, n))
    l = C @ rng.normal(size=n) - rng.uniform(0.0, 1.0, size=m)
    prox = solve_qp(H, g, C=C, l=l)
    clar = solve_conic(g, -C, -l, [Cone("nonnegative", m)], P=H)
    assert prox.found and clar.found
    np.testing.assert_allclose(clar.x, prox.x, atol=1e-6)


def test_second_order_cone_program():
    """min -x0 - x1 s.t. ||(x0, x1)|| <= 1: the optimum is (1, 1) / sqrt(2)."""
    A = np.array([[0.0, 0.0], [-1.0, 0.0], [0.0, -1.0]])
    b = np.array([1.0, 0.0, 0.0])
    sol = solve_conic(np.array([-1.0, -1.0]), A, b, [Cone("second_order", 3)])
    np.testing.assert_allclose(sol.x, np.full(2, np.sqrt(0.5)), atol=1e-8)
    assert cone_violation(b - A @ sol.x, [Cone("second_order", 3)]) < 1e-8


def test_infeasible_and_bad_data():
    A = np.array([[1.0], [-1.0]])
    b = np.array([-1.0, -1.0])  # x <= -1 and x >= 1
    sol = solve_conic(np.array([0.0]), A, b, [Cone("nonnegative", 2)])
    assert not sol.found and "Infeasible" in sol.status
    with pytest.raises(SolverError, match="non-finite"):
        solve_conic(np.array([np.nan]), A, b, [Cone("nonnegative", 2)])
    with pytest.raises(SolverError, match="shapes"):
        solve_conic(np.array([0.0]), A, b, [Cone("nonnegative", 3)])


# ---------------------------------------------------------------------- exact friction cones
def _holding_problem(key, lambda_choice="ext"):
    grasp = load_problem(key)
    v_O = np.zeros(grasp.D)
    s = evaluate_state(grasp, grasp.q0, np.zeros(grasp.M), grasp.object_pose0, v_O,
                       lambda_choice=lambda_choice)
    w_O = s.required_wrench(np.zeros(s.E_P2.shape[0]))
    return grasp, s, internal_force_map(s.dec, s.Lambda, w_O)


@pytest.mark.parametrize("criterion", ["force", "torque", "margin"])
@pytest.mark.parametrize("key", ["paper", "three-link-planar"])
def test_exact_and_pyramid_cones_agree_in_2d(key, criterion):
    """In the plane the 'pyramid' is the exact cone: ProxQP (or the LP) and Clarabel's
    second-order cones give the same forces to 1e-6 N."""
    grasp, s, force_map = _holding_problem(key)
    pyramid = InternalForceOptimizer(criterion=criterion).solve(s.grasp_state, grasp.mu,
                                                                force_map)
    exact = InternalForceOptimizer(criterion=criterion, cones="exact").solve(
        s.grasp_state, grasp.mu, force_map)
    np.testing.assert_allclose(exact.f, pyramid.f, rtol=0, atol=1e-6)
    np.testing.assert_allclose(exact.design_margins, pyramid.design_margins, rtol=0, atol=1e-6)


def test_exact_cones_bound_the_pyramids_in_3d():
    """3-D: the inscribed pyramid is more conservative than the exact cone, and converges to it as
    its facets multiply (the force criterion's optimum, 8 -> 64 -> 512 facets)."""
    grasp, s, force_map = _holding_problem("allegro-hybrid")
    objective = {}
    for facets in (8, 64, 512):
        sol = InternalForceOptimizer(facets=facets).solve(s.grasp_state, grasp.mu, force_map)
        objective[facets] = float(sol.f @ sol.f)
    exact = InternalForceOptimizer(cones="exact").solve(s.grasp_state, grasp.mu, force_map)
    exact_objective = float(exact.f @ exact.f)
    assert exact.design_margins.min() >= -1e-7
    assert objective[8] >= objective[64] >= objective[512] >= exact_objective - 1e-7
    assert objective[512] - exact_objective < 1e-3 * exact_objective
    assert objective[8] - exact_objective > objective[512] - exact_objective


def _max_margin_reference(s, grasp, force_map, settings):
    """HiGHS on the same LP: maximise t s.t. C (f0 + F x) - l >= t, n <= bound."""
    cones = pyramid_constraints(s.grasp_state.normals, s.grasp_state.tangents, grasp.mu,
                                safety=settings.safety,
                                min_normal_force=settings.min_normal_force)
    F, f0 = force_map.F, force_map.f0
    b = F.shape[1]
    normal = cones.C[cones.is_normal_bound]
    bound = max(settings.max_normal_force, 1.5 * float(np.max(normal @ f0, initial=0.0)))
    A_ub = np.vstack([np.hstack([-cones.C @ F, np.ones((cones.C.shape[0], 1))]),
                      np.hstack([normal @ F, np.zeros((normal.shape[0], 1))])])
    b_ub = np.concatenate([cones.C @ f0 - cones.l, bound - normal @ f0])
    c = np.zeros(b + 1)
    c[-1] = -1.0
    return -linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=[(None, None)] * (b + 1),
                    method="highs").fun


def test_maximum_margin_fallback_along_a_poor_grasps_run():
    """The three-link planar grasp (two contacts on one finger, a fingertip on a face) rotated
    30 deg in 0.2 s: its friction design is infeasible for a phase of the run; at every instant
    where the fallback is taken the LP is solved (Clarabel) and its margin is HiGHS's optimum."""
    grasp = load_problem("three-link-planar")
    motion = DesiredMotion(grasp.object_pose0, MotionSettings(duration=0.2, end_angle_deg=30.0),
                           "planar")
    optimizer = InternalForceOptimizer(fallback=True)
    checked = []

    class Checking(HybridClosureController):
        def step(self, t, q, v, pose, v_O, f_measured):
            result = super().step(t, q, v, pose, v_O, f_measured)
            if result.design.fallback:
                s = result.state
                force_map = internal_force_map(s.dec, s.Lambda, s.required_wrench(result.u_p))
                reference = _max_margin_reference(s, grasp, force_map, optimizer.settings)
                checked.append((result.design.design_margins.min(), reference,
                                result.design.solution.iterations))
            return result

    controller = Checking(grasp, motion, optimizer=optimizer)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FrictionFallbackWarning)
        warnings.simplefilter("ignore", UnreachableMotionWarning)  # a rotation about G: 4 % off
        result = Simulator(grasp).run(controller, 0.2, progress=False)
    assert result.n_records == 201
    assert len(checked) > 20  # measured: 78 instants from t = 0.123 s
    ours, highs, iterations = (np.array(column) for column in zip(*checked, strict=True))
    assert np.all(highs < 0.0)  # truly infeasible there
    np.testing.assert_allclose(ours, highs, rtol=0, atol=1e-6)
    assert iterations.max() < 40


def test_decomposition_of_the_poor_grasp():
    s = load_problem("three-link-planar").initial_state()
    dims = decompose(s.J, s.G_O).dims
    assert (dims["M"], dims["a_tilde"], dims["p"], dims["b"], dims["b_ext"]) == (6, 2, 1, 2, 3)


def _random_socp(rng, n: int = 4, k: int = 3):
    """(q, A, b, cones) of a bounded, strictly feasible program: a box and k 3-D cones."""
    G = rng.normal(size=(3 * k, n))
    G[rng.random(G.shape) < 0.3] = 0.0
    x0 = rng.normal(size=n)  # the cones hold at x0 with a margin
    h = G @ x0 + np.tile([3.0 + np.abs(G @ x0).max() * 3, 0.0, 0.0], k)
    A = np.vstack([np.eye(n), -np.eye(n), G])
    b = np.concatenate([np.full(2 * n, 5.0), h])
    return rng.normal(size=n), A, b, [Cone("nonnegative", 2 * n)] + [Cone("second_order", 3)] * k


def _same_optimum(ours, fresh, A, b, cones):
    """Both found, the same objective to 1e-8, and our point feasible to 1e-8 (the optimum's x
    is determined only to about sqrt of the gap tolerance on a curved cone's boundary)."""
    assert ours.found and fresh.found
    assert ours.objective == pytest.approx(fresh.objective, rel=1e-8, abs=1e-8)
    assert cone_violation(b - A @ ours.x, cones) <= 1e-8


@pytest.mark.parametrize("seed", range(4))
def test_a_program_updated_in_place_solves_like_a_new_one(seed):
    """ConicProgram.update inside its pattern changes Clarabel's data in place (the solver is
    not set up again), outside it sets the solver up again: either way the optimum is the
    one-shot solve's; its CSC matrix is scipy's."""
    from scipy import sparse

    from hybrid_grasp.conic import ConicProgram, _Pattern

    rng = np.random.default_rng(seed)
    q, A, b, cones = _random_socp(rng)
    program = ConicProgram(q, A, b, cones, pattern=np.ones(A.shape, dtype=bool))
    _same_optimum(program.solve(), solve_conic(q, A, b, cones), A, b, cones)
    solver = program._solver
    for _ in range(3):  # in place
        q2, A2, b2, _ = _random_socp(rng)
        program.update(q=q2, A=A2, b=b2)
        assert program._solver is solver and program._updated
        _same_optimum(program.solve(), solve_conic(q2, A2, b2, cones), A2, b2, cones)
    sparse_program = ConicProgram(q, A, b, cones)  # pattern: A's nonzeros
    q3, A3, b3, _ = _random_socp(rng)
    A3[A == 0.0] = 0.5  # nonzeros outside the pattern: a new set-up
    sparse_program.update(q=q3, A=A3, b=b3)
    assert not sparse_program._updated
    _same_optimum(sparse_program.solve(), solve_conic(q3, A3, b3, cones), A3, b3, cones)
    csc = _Pattern(A3 != 0.0).matrix(A3)
    reference = sparse.csc_matrix(A3)
    reference.sort_indices()
    for name in ("indptr", "indices", "data"):
        np.testing.assert_array_equal(getattr(csc, name), getattr(reference, name))
    with pytest.raises(SolverError, match="non-finite"):
        program.update(b=np.full(b.size, np.nan))
    A2[0, 0] = 7.0  # the program keeps copies: the caller's arrays may change
    assert program.A[0, 0] != 7.0


def test_a_failed_solve_on_updated_data_is_repeated_on_a_fresh_set_up(monkeypatch):
    """A NumericalError after an update (Clarabel keeps the first data's scaling) sets the solver
    up again on the current data; a program whose data Clarabel's presolve reduced (a row with
    an infinite bound) is set up again at every update."""
    from types import SimpleNamespace

    from hybrid_grasp.conic import ConicProgram

    rng = np.random.default_rng(7)
    q, A, b, cones = _random_socp(rng)
    program = ConicProgram(q, A, b, cones, pattern=np.ones(A.shape, dtype=bool))
    q2, A2, b2, _ = _random_socp(rng)
    program.update(q=q2, A=A2, b=b2)
    failing = SimpleNamespace(status="NumericalError", x=[np.nan] * q.size, iterations=3)
    monkeypatch.setattr(program, "_solver", SimpleNamespace(solve=lambda: failing))
    _same_optimum(program.solve(), solve_conic(q2, A2, b2, cones), A2, b2, cones)
    b_inf = b.copy()
    b_inf[0] = 1e21  # (presolve drops the row: Clarabel then refuses data updates)
    reduced = ConicProgram(q, A, b_inf, cones, pattern=np.ones(A.shape, dtype=bool))
    assert not reduced._updatable
    b2_inf = b2.copy()
    b2_inf[0] = 1e21
    reduced.update(q=q2, A=A2, b=b2_inf)
    _same_optimum(reduced.solve(), solve_conic(q2, A2, b2_inf, cones), A2, b2_inf, cones)
