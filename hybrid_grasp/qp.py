"""The one boundary to ProxSuite: dense convex QPs solved with ProxQP, persistently.

Problem solved:  min_x 1/2 x^T H x + g^T x   subject to   A x = b,   l <= C x <= u.

A control loop solves one QP of the same sizes per step, each close to the previous one. A
:class:`QPSolver` keeps one ``proxqp.dense.QP`` for its sizes: the first solve initialises it, the
following ones ``update()`` its data and warm-start from the previous primal-dual result
(``WARM_START_WITH_PREVIOUS_RESULT``). ProxQP stops on its residuals (``eps_abs = 1e-8``; at 1e-10
warm starts on these friction-cone sequences end in MAX_ITER or a false infeasibility, a
tolerance effect), which can leave x up to 1e-4 from the optimum of a well-conditioned QP (its
duality gap still open); each solution is therefore polished: the KKT system of the rows ProxQP
holds active is solved exactly and its solution kept when it is optimal (checked). A warm solve
that fails is repeated cold at once, and after a failed solve the next one starts cold.

ProxQP returns a finite but meaningless x when a problem is infeasible, and often reports
``MAX_ITER_REACHED`` rather than ``PRIMAL_INFEASIBLE``: a solution is therefore accepted only if
the status is ``PROXQP_SOLVED`` *and* the constraint violation measured here is below
``feasibility_tol``. ProxQP is not used for linear programs (see :mod:`hybrid_grasp.conic`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from proxsuite import proxqp

from .exceptions import SolverError

#: ProxSuite's own infinity for bounds is sqrt(DBL_MAX); a smaller value keeps the scaling sane.
_INFINITY = 1e20


@dataclass(frozen=True)
class QPSolution:
    """Result of one QP solve.

    Attributes:
        x: (n,) the solution (meaningful only when ``found``).
        found: the solver converged and the constraints hold to ``feasibility_tol``.
        status: the solver's status name.
        iterations: solver iterations.
        constraint_violation: max violation of A x = b and l <= C x <= u.
        solve_time: wall time of setup and solve [s].
        warm: the solve started from the previous result.
        polished: x is the exact optimum on ProxQP's active set (:func:`_polish`), not ProxQP's
            approximate one.
    """

    x: np.ndarray
    found: bool
    status: str
    iterations: int
    constraint_violation: float
    solve_time: float
    warm: bool = False
    polished: bool = False


class QPSolver:
    """A persistent ProxQP problem of fixed sizes, warm-started from solve to solve.

    Args:
        n: number of variables.
        n_eq: number of equality rows.
        n_in: number of inequality rows.
        eps_abs: ProxQP's absolute accuracy on the primal and dual residuals.
        max_iter: ProxQP's outer iterations.
        max_iter_in: its inner iterations per outer one.
            ProxQP's default caps (10^4 outer, 1500 inner) let an infeasible friction-cone QP run
            about 10^6 iterations (seconds) before MAX_ITER_REACHED; feasible ones here need fewer
            than 30 outer and 80 iterations in all.
        feasibility_tol: constraint violation above which a solution is rejected.
    """

    def __init__(self, n: int, n_eq: int = 0, n_in: int = 0, *, eps_abs: float = 1e-8,
                 max_iter: int = 200, max_iter_in: int = 50, feasibility_tol: float = 1e-7):
        self.n, self.n_eq, self.n_in = int(n), int(n_eq), int(n_in)
        self.feasibility_tol = float(feasibility_tol)
        qp = proxqp.dense.QP(self.n, self.n_eq, self.n_in)
        qp.settings.eps_abs = float(eps_abs)
        qp.settings.eps_rel = 0.0
        qp.settings.max_iter = int(max_iter)
        qp.settings.max_iter_in = int(max_iter_in)
        qp.settings.verbose = False
        self._qp = qp
        self._ready = False  # initialised, and its last result is a good warm start

    def solve(self, H: np.ndarray, g: np.ndarray, *, A: np.ndarray | None = None,
              b: np.ndarray | None = None, C: np.ndarray | None = None,
              l: np.ndarray | None = None, u: np.ndarray | None = None) -> QPSolution:
        """Solve the QP with these data (see the module docstring).

        Args:
            H: (n, n) symmetric positive semi-definite.
            g: (n,).
            A: (n_eq, n) equality rows.
            b: (n_eq,) their right-hand side.
            C: (n_in, n) inequality rows.
            l: (n_in,) lower bounds (missing: -inf).
            u: (n_in,) upper bounds (missing: +inf).
        Raises:
            SolverError: inconsistently shaped or non-finite data, or data ProxQP rejects.
        """
        H, g, A, b, C, l, u = self._checked(H, g, A, b, C, l, u)
        start = time.perf_counter()
        solution = self._run(H, g, A, b, C, l, u, warm=self._ready, start=start)
        if solution.warm and not solution.found:  # a warm start that failed: retry cold once
            solution = self._run(H, g, A, b, C, l, u, warm=False, start=start)
        self._ready = solution.found
        return solution

    def _run(self, H, g, A, b, C, l, u, *, warm: bool, start: float) -> QPSolution:
        qp = self._qp
        try:
            if warm:
                qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
                qp.update(H, g, A, b, C, l, u)
            else:
                qp.settings.initial_guess = proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS
                qp.init(H, g, A, b, C, l, u)
            qp.solve()
        except (RuntimeError, ValueError, TypeError) as exc:  # ProxQP's own argument checks
            self._ready = False
            raise SolverError(f"ProxQP rejected the problem: {exc}") from exc
        results = qp.results
        x = np.array(results.x, dtype=float)
        status = results.info.status
        violation = _violation(x, A, b, C, l, u)  # NaN in x makes it NaN: not found
        found = status == proxqp.QPSolverOutput.PROXQP_SOLVED and violation <= self.feasibility_tol
        polished = False
        if found:
            exact = _polish(H, g, A, b, C, l, u, x, np.asarray(results.z), self.feasibility_tol)
            if exact is not None:
                x, violation, polished = exact[0], exact[1], True
        return QPSolution(x, found, status.name, int(results.info.iter), violation,
                          time.perf_counter() - start, warm, polished)

    def _checked(self, H, g, A, b, C, l, u):
        n, n_eq, n_in = self.n, self.n_eq, self.n_in
        H = np.asarray(H, float)
        g = np.asarray(g, float)
        if n_in:
            l = np.full(n_in, -_INFINITY) if l is None else np.asarray(l, float)
            u = np.full(n_in, _INFINITY) if u is None else np.asarray(u, float)
        shapes_ok = (H.shape == (n, n) and g.shape == (n,)
                     and (n_eq == 0 or (np.shape(A) == (n_eq, n) and np.shape(b) == (n_eq,)))
                     and (n_in == 0 or (np.shape(C) == (n_in, n) and l.shape == (n_in,)
                                        and u.shape == (n_in,))))
        if not shapes_ok:
            raise SolverError(
                f"QP data have inconsistent shapes for (n, n_eq, n_in) = {(n, n_eq, n_in)}: "
                f"H {H.shape}, g {g.shape}, A {np.shape(A)}, b {np.shape(b)}, C {np.shape(C)}, "
                f"l {np.shape(l)}, u {np.shape(u)}")
        arrays = (H, g, A, b, C, l, u)
        # one sum per array: finite data have a finite sum (bounds are at most 1e20 in size)
        if not math.isfinite(sum(float(a.sum()) for a in arrays if a is not None)):
            bad = [name for name, a in zip("HgAbClu", arrays, strict=True)
                   if a is not None and not np.isfinite(a).all()]
            raise SolverError(f"QP data contain non-finite values (in {', '.join(bad)}; "
                              f"infinite bounds are written as +-{_INFINITY:g})")
        return H, g, A, b, C, l, u


def _polish(H, g, A, b, C, l, u, x, z, feasibility_tol):
    """The exact optimum on the active set ProxQP found, if it is optimal (else None).

    ProxQP stops on its residuals (1e-8), which can leave x 1e-4 from the optimum when the
    duality gap is still open. The rows it holds active (multiplier z_i != 0: z_i < 0 at the lower
    bound, > 0 at the upper) define one symmetric linear system, the KKT conditions with those rows
    as equalities: H x + g + A^T y + C_A^T z_A = 0, A x = b, C_A x = bound_A. Its solution is
    the QP's optimum if it satisfies every other row (to ``feasibility_tol``) and keeps the
    multipliers' signs; this is checked, so a wrong guess of the active set costs one small solve
    and changes nothing. Returns (x, violation) or None.
    """
    n = H.shape[0]
    scale = max(1.0, float(np.abs(z).max(initial=0.0)))
    active = np.flatnonzero(np.abs(z) > 1e-9 * scale) if C is not None and C.size else \
        np.zeros(0, dtype=int)
    rows = [A] if A is not None and A.size else []
    rhs = [b] if rows else []
    if active.size:
        rows.append(C[active])
        rhs.append(np.where(z[active] < 0.0, l[active], u[active]))
    if not rows:
        return None
    K_rows = np.vstack(rows)
    m = K_rows.shape[0]
    K = np.zeros((n + m, n + m))
    K[:n, :n], K[:n, n:], K[n:, :n] = H, K_rows.T, K_rows
    try:
        solution = np.linalg.solve(K, np.concatenate([-g, *rhs]))
    except np.linalg.LinAlgError:  # a degenerate active set: keep ProxQP's answer
        return None
    x_exact, multipliers = solution[:n], solution[n:]
    z_active = multipliers[m - active.size:]
    if active.size and np.any(z_active * np.sign(z[active]) < -1e-9 * scale):
        return None
    violation = _violation(x_exact, A, b, C, l, u)
    if not violation <= feasibility_tol:
        return None
    return x_exact, violation


def _violation(x, A, b, C, l, u) -> float:
    """Largest violation of A x = b and l <= C x <= u (NaN when anything involved is NaN)."""
    parts = [0.0 if math.isfinite(x.dot(x)) else math.nan]
    if A is not None and A.size:
        parts.append(float(np.abs(A @ x - b).max()))
    if C is not None and C.size:
        Cx = C @ x
        parts += [float((l - Cx).max()), float((Cx - u).max())]
    return math.nan if any(map(math.isnan, parts)) else max(parts)


def solve_qp(H: np.ndarray, g: np.ndarray, *, A: np.ndarray | None = None,
             b: np.ndarray | None = None, C: np.ndarray | None = None,
             l: np.ndarray | None = None, u: np.ndarray | None = None,
             **settings) -> QPSolution:
    """Solve one QP cold (a fresh :class:`QPSolver`; ``settings`` are its keyword arguments)."""
    n = np.shape(g)[0] if np.ndim(g) == 1 else -1
    if n < 0:
        raise SolverError(f"g must be a vector, got shape {np.shape(g)}")
    solver = QPSolver(n, 0 if A is None else np.shape(A)[0], 0 if C is None else np.shape(C)[0],
                      **settings)
    return solver.solve(H, g, A=A, b=b, C=C, l=l, u=u)
