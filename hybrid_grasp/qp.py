"""The one boundary to ProxSuite: dense convex QPs solved with ProxQP.

Problem solved:  min_x 1/2 x^T H x + g^T x   subject to   A x = b,   l <= C x <= u.

ProxQP returns a finite but meaningless x when a problem is infeasible, and often reports
``MAX_ITER_REACHED`` rather than ``PRIMAL_INFEASIBLE``: a solution is therefore accepted only if
the status is ``PROXQP_SOLVED`` *and* the constraint violation measured here is below
``feasibility_tol``. Each solve builds a fresh problem (cold start): warm starts with the previous
result were measured to report false infeasibility on sequences of similar friction-cone QPs.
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
    """

    x: np.ndarray
    found: bool
    status: str
    iterations: int
    constraint_violation: float
    solve_time: float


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
        if array is not None and not np.all(np.isfinite(array)):
            raise SolverError("QP data contain non-finite values")
    start = time.perf_counter()
    qp = proxqp.dense.QP(n, n_eq, n_in)
    qp.settings.eps_abs = eps_abs
    qp.settings.eps_rel = 0.0
    qp.settings.max_iter = max_iter
    qp.settings.max_iter_in = max_iter_in
    qp.settings.verbose = False
    qp.init(H, g, A, b, C, l, u)
    qp.solve()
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
    return QPSolution(x, found, status.name, int(qp.results.info.iter), violation, elapsed)
