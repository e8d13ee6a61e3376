"""The one boundary to ProxSuite: dense convex QPs solved with ProxQP.

Problem solved:  min_x 1/2 x^T H x + g^T x   subject to   A x = b,   l <= C x <= u.

ProxQP returns a finite but meaningless x when a problem is infeasible, and often reports
``MAX_ITER_REACHED`` rather than ``PRIMAL_INFEASIBLE``: a solution is therefore accepted only if
the status is ``PROXQP_SOLVED`` *and* the constraint violation measured here is below
``feasibility_tol``. Each ProxQP solve builds a fresh problem (cold start): warm starts with the
previous result were measured to report false infeasibility on sequences of similar
friction-cone QPs.

A sequence of similar QPs (one per control step) usually keeps its active set. Given the previous
active set, :func:`solve_qp` first solves the equality-constrained KKT system
of that set and accepts
the result only if it satisfies every optimality condition (primal feasibility, non-negative
multipliers): then it *is* the optimum, found without an iterative solve. Otherwise ProxQP runs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from proxsuite import proxqp

from .exceptions import SolverError

_INFINITY = 1e20


@dataclass(frozen=True)
class QPSolution:
    """Result of :func:`solve_qp`.

    Attributes:
        x: (n,) the solution (meaningful only when ``found``).
        found: the solver converged and the constraints hold to ``feasibility_tol``.
        status: ProxQP's status name.
        iterations: ProxQP iterations.
        constraint_violation: max violation of A x = b and l <= C x <= u.
        solve_time: wall time of setup and solve [s].
        active_set: indices of the inequality rows at their lower bound (C_i x = l_i).
    """

    x: np.ndarray
    found: bool
    status: str
    iterations: int
    constraint_violation: float
    solve_time: float
    active_set: tuple[int, ...] = ()


def solve_qp(
    H: np.ndarray,
    g: np.ndarray,
    *,
    A: np.ndarray | None = None,
    b: np.ndarray | None = None,
    C: np.ndarray | None = None,
    l: np.ndarray | None = None,
    u: np.ndarray | None = None,
    eps_abs: float = 1e-10,
    max_iter: int = 200,
    max_iter_in: int = 50,
    feasibility_tol: float = 1e-7,
    active_set: tuple[int, ...] | None = None,
) -> QPSolution:
    """Solve a dense convex QP with ProxQP (see the module docstring for the problem).

    Args:
        H: (n, n) symmetric positive semi-definite; g: (n,).
        A, b: equality constraints (m_eq, n), (m_eq,), optional.
        C, l, u: inequality constraints (m_in, n), (m_in,), (m_in,); ``u`` defaults to +inf.
        eps_abs: ProxQP's absolute accuracy.
        max_iter, max_iter_in: ProxQP's outer iterations and inner iterations per outer one.
            ProxQP's default caps (10^4 outer, 1500 inner) let an infeasible friction-cone QP run
            about 10^6 iterations (seconds) before MAX_ITER_REACHED; feasible ones here need fewer
            than 30 outer and 80 iterations in all.
        feasibility_tol: constraint violation above which the solution is rejected.
        active_set: a guess of the inequality rows active at the optimum (e.g. the previous
            solution's ``active_set``); used only for problems without equalities and with
            ``u = +inf``, and only if its KKT point is optimal.
    """
    H = np.asarray(H, float)
    g = np.asarray(g, float)
    n = g.size
    n_eq = 0 if A is None else A.shape[0]
    n_in = 0 if C is None else C.shape[0]
    if C is not None:
        l = np.full(n_in, -_INFINITY) if l is None else np.asarray(l, float)
        u = np.full(n_in, _INFINITY) if u is None else np.asarray(u, float)
    for array in (H, g, A, b, C, l, u):
        if array is not None and not np.isfinite(array).all():
            raise SolverError("QP data contain non-finite values")
    shapes_ok = H.shape == (n, n) and (A is None) == (b is None) and (
        A is None or (A.shape == (n_eq, n) and np.shape(b) == (n_eq,))) and (
        C is None or (C.shape == (n_in, n) and l.shape == (n_in,) and u.shape == (n_in,)))
    if not shapes_ok:
        raise SolverError(
            f"QP data have inconsistent shapes: H {H.shape}, g {g.shape}, "
            f"A {None if A is None else A.shape}, b {None if b is None else np.shape(b)}, "
            f"C {None if C is None else C.shape}, l {None if l is None else l.shape}")
    start = time.perf_counter()
    if active_set is not None and n_eq == 0 and C is not None and np.all(u >= _INFINITY):
        warm = _solve_on_active_set(H, g, C, l, active_set, feasibility_tol)
        if warm is not None:
            x, violation, active = warm
            return QPSolution(x, True, "ACTIVE_SET", 0, violation, time.perf_counter() - start,
                              active)
    qp = proxqp.dense.QP(n, n_eq, n_in)
    qp.settings.eps_abs = eps_abs
    qp.settings.eps_rel = 0.0
    qp.settings.max_iter = max_iter
    qp.settings.max_iter_in = max_iter_in
    qp.settings.verbose = False
    try:
        qp.init(H, g, A, b, C, l, u)
        qp.solve()
    except (RuntimeError, ValueError, TypeError) as exc:  # ProxQP's own argument checks
        raise SolverError(f"ProxQP rejected the problem: {exc}") from exc
    elapsed = time.perf_counter() - start
    x = np.array(qp.results.x, dtype=float)
    status = qp.results.info.status
    violation = 0.0
    if A is not None and n_eq:
        violation = max(violation, float(np.max(np.abs(A @ x - b))))
    if C is not None and n_in:
        Cx = C @ x
        violation = max(violation, float(np.max(np.maximum(l - Cx, 0.0))),
                        float(np.max(np.maximum(Cx - u, 0.0))))
    found = (
        status == proxqp.QPSolverOutput.PROXQP_SOLVED
        and bool(np.all(np.isfinite(x)))
        and violation <= feasibility_tol
    )
    # Rows at their lower bound carry negative multipliers in ProxQP's convention.
    active = tuple(int(i) for i in np.nonzero(np.asarray(qp.results.z) < -1e-10)[0]) if n_in else ()
    return QPSolution(x, found, status.name, int(qp.results.info.iter), violation, elapsed, active)


def _solve_on_active_set(H, g, C, l, active, feasibility_tol):
    """The KKT point of min 1/2 x^T H x + g^T x s.t. C_A x = l_A, if it is optimal for C x >= l.

    Optimal means C x >= l (to ``feasibility_tol``) and multipliers lambda >= 0 in
    H x + g = C_A^T lambda. Returns (x, violation, rows with lambda > 0) or None.
    """
    idx = np.asarray(active, dtype=int)
    if idx.size and (idx.min() < 0 or idx.max() >= C.shape[0]):
        return None  # a guess from another problem
    n = H.shape[0]
    k = idx.size
    CA = C[idx]
    K = np.zeros((n + k, n + k))
    K[:n, :n] = H
    K[:n, n:] = -CA.T
    K[n:, :n] = CA
    rhs = np.concatenate([-g, l[idx]])
    try:
        sol = np.linalg.solve(K, rhs)
    except np.linalg.LinAlgError:
        return None
    x, lam = sol[:n], sol[n:]
    if not np.all(np.isfinite(sol)):
        return None
    residual = np.abs(K @ sol - rhs).max(initial=0.0)
    violation = float(np.max(np.maximum(l - C @ x, 0.0), initial=0.0))
    scale = max(1.0, float(np.abs(rhs).max(initial=0.0)))
    if residual > 1e-9 * scale or violation > feasibility_tol or np.any(lam < -1e-9 * scale):
        return None
    return x, violation, tuple(int(i) for i in idx[lam > 1e-12])
