"""Tests of hybrid_grasp.qp: the ProxQP adapter (solutions, infeasibility, bad data)."""

from __future__ import annotations

import numpy as np
import pytest

from hybrid_grasp.exceptions import ConfigurationError, SolverError
from hybrid_grasp.qp import QPSolution, QPSolver, solve_qp

# min ||x - (1, 2)||^2 = 1/2 x^T (2 I) x - 2 (1, 2) x + const, with the constraints of each row.
TARGET = np.array([1.0, 2.0])
H_TARGET = 2.0 * np.eye(2)
G_TARGET = -2.0 * TARGET


@pytest.mark.parametrize(
    ("label", "constraints", "expected"),
    [
        ("unconstrained", {}, [1.0, 2.0]),
        # projection of (1, 2) on x1 + x2 = 1: (0, 1)
        ("equality", {"A": [[1.0, 1.0]], "b": [1.0]}, [0.0, 1.0]),
        # the same, with x1 >= 0.2 active
        ("equality and lower bound", {"A": [[1.0, 1.0]], "b": [1.0], "C": [[1.0, 0.0]], "l": [0.2]},
         [0.2, 0.8]),
        # x2 <= 0.5 active (u only, l defaults to -inf)
        ("upper bound", {"C": [[0.0, 1.0]], "u": [0.5]}, [1.0, 0.5]),
        # 0 <= x1 - x2 <= 3: x1 - x2 = -1 at the target, so the lower bound is active: (1.5, 1.5)
        ("two-sided", {"C": [[1.0, -1.0]], "l": [0.0], "u": [3.0]}, [1.5, 1.5]),
        # inactive inequality: the unconstrained optimum
        ("inactive", {"C": [[1.0, 1.0]], "l": [-10.0]}, [1.0, 2.0]),
    ],
)
def test_known_qp(label, constraints, expected):
    arrays = {k: np.array(v, float) for k, v in constraints.items()}
    sol = solve_qp(H_TARGET, G_TARGET, **arrays)
    assert isinstance(sol, QPSolution)
    assert sol.found, label
    assert sol.status == "PROXQP_SOLVED"
    np.testing.assert_allclose(sol.x, expected, atol=1e-8)
    assert sol.constraint_violation <= 1e-8
    assert sol.iterations >= 0 and sol.solve_time >= 0.0


def test_random_qp_satisfies_kkt_conditions():
    """Inequality-constrained strictly convex QP: stationarity and complementarity by hand."""
    rng = np.random.default_rng(3)
    n, m = 5, 8
    B = rng.normal(size=(n, n))
    H = B @ B.T + np.eye(n)
    g = rng.normal(size=n)
    C = rng.normal(size=(m, n))
    l = C @ rng.normal(size=n) - 0.1  # feasible: a point exists with slack 0.1
    sol = solve_qp(H, g, C=C, l=l)
    assert sol.found
    slack = C @ sol.x - l
    assert slack.min() >= -1e-8
    active = slack < 1e-7
    # H x + g = C_active^T y with y >= 0
    y, *_ = np.linalg.lstsq(C[active].T, H @ sol.x + g, rcond=None)
    np.testing.assert_allclose(C[active].T @ y, H @ sol.x + g, atol=1e-7)
    assert np.all(y >= -1e-7)


@pytest.mark.parametrize(
    ("label", "H", "g", "constraints"),
    [
        # x >= 1 and -x >= 0
        ("contradictory bounds", [[1.0]], [0.0], {"C": [[1.0], [-1.0]], "l": [1.0, 0.0]}),
        # x1 + x2 = 1 and x1 + x2 >= 2
        ("equality vs inequality", np.eye(2), [0.0, 0.0],
         {"A": [[1.0, 1.0]], "b": [1.0], "C": [[1.0, 1.0]], "l": [2.0]}),
        # a friction-cone-like system: n >= 1 and 0.3 n - t >= 0 with t = 1 + n fixed by equality
        ("cone", np.eye(2), [0.0, 0.0],
         {"A": [[-1.0, 1.0]], "b": [1.0], "C": [[1.0, 0.0], [0.3, -1.0]], "l": [1.0, 0.0]}),
    ],
)
def test_infeasible_problem_is_not_found(label, H, g, constraints):
    arrays = {k: np.array(v, float) for k, v in constraints.items()}
    sol = solve_qp(np.array(H, float), np.array(g, float), max_iter=500, **arrays)
    assert not sol.found, label
    assert sol.status in ("PROXQP_PRIMAL_INFEASIBLE", "PROXQP_MAX_ITER_REACHED")
    assert sol.constraint_violation > 1e-3


def test_infeasible_cone_qp_stops_within_the_iteration_caps():
    """A one-variable friction-cone QP of the paper's grasp with Lambda of eq. (33): x <= -6.88
    (row 0) and x >= -0.82 (row 3). ProxQP never detects the infeasibility; with its default inner
    cap (1500) it ran 8.2e5 iterations (4-9 s) before MAX_ITER_REACHED."""
    C = np.array([-0.17702169, -0.17702169, -0.73759037, 1.76028826, -4.14043471, -4.95863844,
                  -1.64104132, -1.3242554, -6.17770149]).reshape(-1, 1)
    l = np.array([1.21862371, -3.208321, -3.64520267, -1.44773399, 1.44773399, 0.5, -0.96076849,
                  0.47575201, -0.510451])
    sol = solve_qp(np.eye(1), np.array([0.3]), C=C, l=l, max_iter=2000, max_iter_in=50)
    assert not sol.found
    assert sol.iterations <= 2000 * 50


def test_iteration_cap_is_not_found():
    """A solve stopped by max_iter is rejected even if its x happens to be feasible."""
    rng = np.random.default_rng(0)
    B = rng.normal(size=(6, 6))
    C = rng.normal(size=(10, 6))
    sol = solve_qp(B @ B.T + 1e-3 * np.eye(6), rng.normal(size=6), C=C, l=-np.ones(10),
                   max_iter=1)
    assert sol.status == "PROXQP_MAX_ITER_REACHED"
    assert not sol.found


def test_violation_above_tolerance_is_not_found():
    """found requires the measured violation below feasibility_tol, whatever ProxQP reports."""
    kwargs = {"C": np.array([[1.0, 0.0]]), "l": np.array([0.2]), "A": np.array([[1.0, 1.0]]),
              "b": np.array([1.0])}
    solved = solve_qp(H_TARGET, G_TARGET, **kwargs)
    assert solved.found and solved.constraint_violation > 0.0
    tolerance = 0.5 * solved.constraint_violation
    strict = solve_qp(H_TARGET, G_TARGET, feasibility_tol=tolerance, **kwargs)
    assert strict.status == "PROXQP_SOLVED"
    assert not strict.found


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("H", np.array([[np.nan, 0.0], [0.0, 1.0]])),
        ("g", np.array([np.inf, 0.0])),
        ("A", np.array([[np.nan, 1.0]])),
        ("b", np.array([np.nan])),
        ("C", np.array([[1.0, np.inf]])),
        ("l", np.array([np.nan])),
        ("u", np.array([np.inf])),
        ("l", np.array([-np.inf])),
    ],
)
def test_non_finite_data_raise(field, value):
    data = {"H": np.eye(2), "g": np.zeros(2), "A": np.array([[1.0, 1.0]]), "b": np.array([1.0]),
            "C": np.array([[1.0, 0.0]]), "l": np.array([0.0]), "u": np.array([5.0])}
    data[field] = value
    H, g = data.pop("H"), data.pop("g")
    with pytest.raises(ConfigurationError) as info:  # the one-shot entry names the argument
        solve_qp(H, g, **data)
    assert str(info.value).startswith(f"{field} must be ")
    with pytest.raises(SolverError, match="non-finite values"):  # the persistent solver's check
        QPSolver(2, 1, 1).solve(H, g, **data)


# ---------------------------------------------------------------------- persistent warm start
def _perturbed_qps(seed: int, count: int = 10, scale: float = 1e-2):
    """A sequence of strictly convex, inequality-constrained QPs (n = 4, m = 10), each a small
    perturbation of the previous one (as along a control run): (H, g, C, l) per step."""
    rng = np.random.default_rng(seed)
    n, m = 4, 10
    R = rng.normal(size=(n, n))
    H = R @ R.T + 0.1 * np.eye(n)
    g = rng.normal(size=n)
    C = rng.normal(size=(m, n))
    l = rng.normal(size=m) - 1.0
    problems = []
    for _ in range(count):
        E = rng.normal(size=(n, n))
        H = H + scale * (E @ E.T) / n
        g = g + scale * rng.normal(size=n)
        C = C + scale * rng.normal(size=(m, n))
        l = l + scale * rng.normal(size=m)
        problems.append((H.copy(), g.copy(), C.copy(), l.copy()))
    return problems


@pytest.mark.parametrize("seed", range(8))
def test_warm_started_sequence_gives_the_cold_solutions(seed):
    """A persistent QPSolver starts every solve after the first from the previous one (its active
    set, exactly, or ProxQP warm-started) and returns the optimum of a cold solve_qp of the same
    problem; every solution is exact on its active set (agreement with the cold solve 1e-9)."""
    problems = _perturbed_qps(seed)
    solver = QPSolver(4, 0, 10)
    statuses = set()
    for k, (H, g, C, l) in enumerate(problems):
        cold = solve_qp(H, g, C=C, l=l)
        warm = solver.solve(H, g, C=C, l=l)
        assert cold.found and not cold.warm
        assert warm.found and warm.status in ("PROXQP_SOLVED", "ACTIVE_SET")
        assert warm.warm == (k > 0)
        assert warm.exact and cold.exact
        np.testing.assert_allclose(warm.x, cold.x, atol=1e-9)
        statuses.add(warm.status)
    assert "ACTIVE_SET" in statuses


def test_warm_started_sequence_with_equality_constraints():
    """The same with an equality row (n_eq = 1): x1 + x2 + x3 + x4 = 1 (the bounds moved so that
    x = (1/4, 1/4, 1/4, 1/4) keeps a slack in 0..1 on every row: feasible)."""
    problems = _perturbed_qps(11)
    A, b = np.ones((1, 4)), np.array([1.0])
    offsets = np.random.default_rng(12).uniform(0.0, 1.0, size=10)
    solver = QPSolver(4, 1, 10)
    for k, (H, g, C, _) in enumerate(problems):
        l = C @ np.full(4, 0.25) - offsets
        cold = solve_qp(H, g, A=A, b=b, C=C, l=l)
        warm = solver.solve(H, g, A=A, b=b, C=C, l=l)
        assert cold.found and warm.found
        assert warm.warm == (k > 0)
        np.testing.assert_allclose(warm.x, cold.x, atol=1e-6)
        assert abs(warm.x.sum() - 1.0) <= 1e-8


def test_solve_after_a_failed_solve_starts_cold():
    """A failed (infeasible) solve is no warm start: the next solve starts cold, and agrees with
    solve_qp."""
    H, g = np.eye(2), np.array([1.0, 1.0])
    C = np.array([[1.0, 0.0], [-1.0, 0.0]])
    solver = QPSolver(2, 0, 2, max_iter=500)
    first = solver.solve(H, g, C=C, l=np.array([0.0, -1.0]))  # 0 <= x1 <= 1
    assert first.found and not first.warm
    infeasible = solver.solve(H, g, C=C, l=np.array([1.0, 0.0]))  # x1 >= 1 and x1 <= 0
    assert not infeasible.found
    again = solver.solve(H, g, C=C, l=np.array([0.0, -1.0]))
    assert again.found and not again.warm
    np.testing.assert_allclose(again.x, solve_qp(H, g, C=C, l=np.array([0.0, -1.0])).x,
                               atol=1e-6)
    np.testing.assert_allclose(again.x, [0.0, -1.0], atol=1e-8)
