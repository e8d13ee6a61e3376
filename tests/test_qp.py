"""Tests of hybrid_grasp.qp: the ProxQP adapter (solutions, infeasibility, bad data)."""

from __future__ import annotations

import numpy as np
import pytest

from hybrid_grasp.exceptions import SolverError
from hybrid_grasp.qp import QPSolution, solve_qp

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
    with pytest.raises(SolverError):
        solve_qp(H, g, **data)


# ---------------------------------------------------------------------- active-set warm start
@pytest.mark.parametrize("seed", range(8))
def test_active_set_guess_gives_the_cold_solution(seed):
    """With the previous active set the KKT path returns the same optimum as ProxQP, and a wrong
    guess (a row that is not active, or a missing one) falls back to ProxQP with the same result."""
    rng = np.random.default_rng(seed)
    n, m = 4, 10
    R = rng.normal(size=(n, n))
    H = R @ R.T + 0.1 * np.eye(n)
    g = rng.normal(size=n)
    C = rng.normal(size=(m, n))
    l = rng.normal(size=m) - 1.0
    cold = solve_qp(H, g, C=C, l=l)
    assert cold.found
    warm = solve_qp(H, g, C=C, l=l, active_set=cold.active_set)
    assert warm.found and warm.status == "ACTIVE_SET"
    # ProxQP's x is accurate to about 1e-6 here; the KKT point is exact, so never worse
    np.testing.assert_allclose(warm.x, cold.x, atol=1e-6)

    def objective(x):
        return 0.5 * x @ H @ x + g @ x

    assert objective(warm.x) <= objective(cold.x) + 1e-9  # ProxQP may be 1e-11 infeasible
    inactive = [i for i in range(m) if i not in cold.active_set]
    for guess in (tuple(sorted(cold.active_set + (inactive[0],))), cold.active_set[1:]):
        other = solve_qp(H, g, C=C, l=l, active_set=guess)
        assert other.found
        np.testing.assert_allclose(other.x, cold.x, atol=1e-6)
        if guess != cold.active_set:
            # a guess whose KKT point is not optimal must not be accepted as it is
            assert other.status != "ACTIVE_SET" or set(other.active_set) == set(cold.active_set)


def test_active_set_guess_from_another_problem_is_ignored():
    """Indices beyond the problem's rows (e.g. from a larger fallback QP) fall back to ProxQP."""
    H, g = np.eye(2), np.array([1.0, 1.0])
    C, l = np.eye(2), np.zeros(2)
    sol = solve_qp(H, g, C=C, l=l, active_set=(0, 5))
    assert sol.found and sol.status == "PROXQP_SOLVED"
    np.testing.assert_allclose(sol.x, [0.0, 0.0], atol=1e-8)
