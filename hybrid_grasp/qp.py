"""The one boundary to ProxSuite: dense convex QPs solved with ProxQP, persistently.

Problem solved:  min_x 1/2 x^T H x + g^T x   subject to   A x = b,   l <= C x <= u.

A control loop solves one QP of the same sizes per step, each close to the previous one. A
:class:`QPSolver` keeps one ``proxqp.dense.QP`` for its sizes: the first solve initialises it, the
following ones ``update()`` its data and warm-start from the previous primal-dual result
(``WARM_START_WITH_PREVIOUS_RESULT``); ``eps_abs = 1e-8`` (at 1e-10 warm starts on these
friction-cone sequences end in MAX_ITER or a false infeasibility, a tolerance effect). A warm
solve that fails is repeated cold at once, and after a failed solve the next one starts cold.

ProxQP stops on its residuals, which can leave x up to 1e-4 from the optimum of a
well-conditioned QP whose duality gap is still open. Every solution is therefore made exact on
its active set: the KKT system of the rows ProxQP holds at their bounds is solved directly, and
its solution kept when it is optimal (checked: every row holds, every multiplier has its sign).
A sequence of similar QPs usually keeps its active set, so each solve first tries the previous
one that way and runs ProxQP only when it no longer gives the optimum. Measured on the paper's
301 design QPs along 0.3 s of its run: 298 solved on the previous active set, 3 by ProxQP (warm)
and its polish; every solution exact to round-off; in instructions, 1.6 times fewer than ProxQP's
warm solves followed by the polish, about as many as ProxQP's warm solves alone (which are exact
only to their tolerance).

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
from scipy.linalg import lapack

from . import validation
from .exceptions import ConfigurationError, SolverError

#: ProxSuite's own infinity for bounds is sqrt(DBL_MAX); a smaller value keeps the scaling sane.
_INFINITY = 1e20
#: Largest problem dimension of the dense solver, and largest iteration cap accepted.
_MAX_SIZE = 10_000
_MAX_ITERATIONS = 10**6
#: A multiplier counts as non-zero (its row active) above this [units of the rows' duals]; in the
#: KKT check, a multiplier of the wrong sign below this relative size is round-off.
_ACTIVE_TOL = 1e-9
#: The defaults of :class:`QPSolver` (see its arguments).
EPS_ABS = 1e-8
MAX_ITER = 200
MAX_ITER_IN = 50
FEASIBILITY_TOL = 1e-7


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
        exact: x is the exact optimum on its active set (the KKT system of the rows at their
            bounds, solved directly), not an iterative approximation.
    """

    x: np.ndarray
    found: bool
    status: str
    iterations: int
    constraint_violation: float
    solve_time: float
    warm: bool = False
    exact: bool = False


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

    def __init__(self, n: int, n_eq: int = 0, n_in: int = 0, *, eps_abs: float = EPS_ABS,
                 max_iter: int = MAX_ITER, max_iter_in: int = MAX_ITER_IN,
                 feasibility_tol: float = FEASIBILITY_TOL):
        self.n = validation.integer(n, "n", minimum=1, maximum=_MAX_SIZE)
        self.n_eq = validation.integer(n_eq, "n_eq", minimum=0, maximum=_MAX_SIZE)
        self.n_in = validation.integer(n_in, "n_in", minimum=0, maximum=_MAX_SIZE)
        self.feasibility_tol = validation.real(feasibility_tol, "feasibility_tol", positive=True)
        qp = proxqp.dense.QP(self.n, self.n_eq, self.n_in)
        qp.settings.eps_abs = validation.real(eps_abs, "eps_abs", positive=True)
        qp.settings.eps_rel = 0.0
        qp.settings.max_iter = validation.integer(max_iter, "max_iter", minimum=1,
                                                  maximum=_MAX_ITERATIONS)
        qp.settings.max_iter_in = validation.integer(max_iter_in, "max_iter_in", minimum=1,
                                                     maximum=_MAX_ITERATIONS)
        qp.settings.verbose = False
        self._qp = qp
        self._ready = False  # initialised, and its last result is a good warm start
        self._no_upper = np.full(self.n_in, _INFINITY)  # the default u: no upper bounds
        self._upper_given = False
        #: the rows at a bound in the last ProxQP solution, and whether each is at its upper one
        self._active: tuple[np.ndarray, np.ndarray] | None = None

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
        if self._ready and self._active is not None:  # the previous active set, if still optimal
            x = _kkt_point(H, g, A, b, C, l, u, *self._active, self._upper_given)
            if x is not None:
                violation = _violation(x, A, b, C, l, u, self._upper_given)
                if violation <= self.feasibility_tol:
                    return QPSolution(x, True, "ACTIVE_SET", 0, violation,
                                      time.perf_counter() - start, True, True)
        solution = self._run(H, g, A, b, C, l, u, warm=self._ready, start=start)
        if not solution.found:
            # Non-finite data give a non-finite (or rejected) result: checked only then, so a
            # warm solve of finite data costs no check. A warm start that failed is retried cold.
            self._check_finite((H, g, A, b, C, l, u))
            if solution.warm:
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
        solved = status == proxqp.QPSolverOutput.PROXQP_SOLVED
        exact = False
        if solved and self.n_in:  # polish: the exact optimum on the rows ProxQP holds active
            z = np.asarray(results.z)
            rows = np.flatnonzero(np.abs(z) > _ACTIVE_TOL)
            self._active = (rows, z[rows] > 0.0)
            polished = _kkt_point(H, g, A, b, C, l, u, *self._active, self._upper_given)
            if polished is not None:
                violation = _violation(polished, A, b, C, l, u, self._upper_given)
                exact = violation <= self.feasibility_tol
                if exact:
                    x = polished
        if not exact:
            violation = _violation(x, A, b, C, l, u, self._upper_given)  # NaN in x: NaN
        found = solved and violation <= self.feasibility_tol
        return QPSolution(x, found, status.name, int(results.info.iter), violation,
                          time.perf_counter() - start, warm, exact)

    def _checked(self, H, g, A, b, C, l, u):
        n, n_eq, n_in = self.n, self.n_eq, self.n_in
        self._upper_given = u is not None
        try:
            H = np.asarray(H, float)
            g = np.asarray(g, float)
            if n_eq:
                A, b = np.asarray(A, float), np.asarray(b, float)
            if n_in:
                C = np.asarray(C, float)
                l = -self._no_upper if l is None else np.asarray(l, float)
                u = self._no_upper if u is None else np.asarray(u, float)
        except (TypeError, ValueError, OverflowError) as exc:
            raise SolverError(f"QP data must be real arrays ({exc})") from exc
        shapes_ok = (H.shape == (n, n) and g.shape == (n,)
                     and (n_eq == 0 or (np.shape(A) == (n_eq, n) and np.shape(b) == (n_eq,)))
                     and (n_in == 0 or (np.shape(C) == (n_in, n) and l.shape == (n_in,)
                                        and u.shape == (n_in,))))
        if not shapes_ok:
            raise SolverError(
                f"QP data have inconsistent shapes for (n, n_eq, n_in) = {(n, n_eq, n_in)}: "
                f"H {H.shape}, g {g.shape}, A {np.shape(A)}, b {np.shape(b)}, C {np.shape(C)}, "
                f"l {np.shape(l)}, u {np.shape(u)}")
        if n_in and not (math.isfinite(float(l.sum())) and math.isfinite(float(u.sum()))):
            self._check_finite((H, g, A, b, C, l, u))  # infinite bounds would pass unnoticed
        return H, g, A, b, C, l, u

    @staticmethod
    def _check_finite(arrays) -> None:
        """SolverError naming the non-finite arrays among (H, g, A, b, C, l, u)."""
        bad = [name for name, a in zip("HgAbClu", arrays, strict=True)
               if a is not None and not np.isfinite(a).all()]
        if bad:
            raise SolverError(f"QP data contain non-finite values (in {', '.join(bad)}; "
                              f"infinite bounds are written as +-{_INFINITY:g})")


def _kkt_point(H, g, A, b, C, l, u, rows, upper, with_upper: bool = True) -> np.ndarray | None:
    """The minimiser of the QP with the inequality ``rows`` held at their bounds (``upper``:
    u, else l) as equalities, if its multipliers have the signs of an optimum; else None.

    One linear system, the KKT conditions of those equalities:
    [[H, E^T], [E, 0]] (x, z) = (-g, e) with E = [A; C_rows], e = [b; bounds]. Its solution is
    the QP's optimum when every other row holds (the caller checks) and each active row's
    multiplier has its sign (<= 0 at a lower bound, >= 0 at an upper one). None also for a
    singular system (a degenerate active set). ``with_upper`` False: no row has an upper bound.
    """
    n = H.shape[0]
    E_rows = C[rows]
    e = np.where(upper, u[rows], l[rows]) if with_upper else l[rows]
    if A is not None and A.size:
        E_rows, e = np.vstack([A, E_rows]), np.concatenate([b, e])
    m = e.size
    if m == 0 or m > n:
        return None
    K = np.zeros((n + m, n + m))
    K[:n, :n] = H
    K[:n, n:] = E_rows.T
    K[n:, :n] = E_rows
    _, _, solution, info = lapack.dgesv(K, np.concatenate([-g, e]))
    if info != 0:
        return None
    z = solution[n + m - rows.size:]
    if rows.size:
        tolerance = _ACTIVE_TOL * max(1.0, float(np.abs(z).max()))
        wrong = (z > tolerance) if not with_upper else \
            ((z > tolerance) & ~upper) | ((z < -tolerance) & upper)
        if wrong.any():
            return None
    return solution[:n]


def _violation(x, A, b, C, l, u, upper: bool = True) -> float:
    """Largest violation of A x = b and l <= C x <= u (``upper``: check u too) [units of the
    rows]; NaN when anything involved is NaN."""
    parts = [0.0 if math.isfinite(x.dot(x)) else math.nan]
    if A is not None and A.size:
        parts.append(float(np.abs(A @ x - b).max()))
    if C is not None and C.size:
        Cx = C @ x
        parts.append(float((l - Cx).max()))
        if upper:
            parts.append(float((Cx - u).max()))
    return math.nan if any(map(math.isnan, parts)) else max(parts)


def solve_qp(H: np.ndarray, g: np.ndarray, *, A: np.ndarray | None = None,
             b: np.ndarray | None = None, C: np.ndarray | None = None,
             l: np.ndarray | None = None, u: np.ndarray | None = None,
             **settings) -> QPSolution:
    """Solve one QP cold (a fresh :class:`QPSolver`; ``settings`` are its keyword arguments).

    The data are checked first (:mod:`hybrid_grasp.validation`: real, finite, of consistent
    shapes; infinite bounds are written as +-1e20); see :meth:`QPSolver.solve` for their shapes.
    """
    g = validation.array(g, "g", shape=(None,))
    n = g.size
    H = validation.array(H, "H", shape=(n, n))
    rows = {}
    for matrix, rhs, names in ((A, (b,), ("A", "b")), (C, (l, u), ("C", "l", "u"))):
        if matrix is None:
            if any(v is not None for v in rhs):
                raise ConfigurationError(names[1], rhs[0], f"None when {names[0]} is None")
            continue
        matrix = validation.array(matrix, names[0], shape=(None, n))
        rows[names[0]] = matrix
        for name, value in zip(names[1:], rhs, strict=True):
            if value is not None:
                rows[name] = validation.array(value, name, shape=(matrix.shape[0],))
    solver = QPSolver(n, rows["A"].shape[0] if "A" in rows else 0,
                      rows["C"].shape[0] if "C" in rows else 0, **settings)
    return solver.solve(H, g, **rows)
