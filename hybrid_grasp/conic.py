"""The one boundary to Clarabel: linear and second-order-cone programs (interior point).

Problem solved:  min_x 1/2 x^T P x + q^T x   subject to   A x + s = b,   s in K,

with K a product of cones in order, each a :class:`Cone`: ``"zero"`` (s = 0: equalities),
``"nonnegative"`` (s >= 0: A x <= b) or ``"second_order"`` of dimension k (s = (s_0, s_1..k-1)
with ||s_1..k-1|| <= s_0). Linear programs (the maximum-margin internal force) and exact friction
cones belong here: ProxQP, an augmented-Lagrangian QP solver, needs thousands of iterations on a
bounded LP that an interior-point method solves in about ten.

A solution is accepted only when Clarabel reports ``Solved`` and the cone residual measured here
is below ``feasibility_tol``; otherwise ``found`` is False and ``status`` says why.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import clarabel
import numpy as np

from .exceptions import SolverError

ConeKind = Literal["zero", "nonnegative", "second_order"]

_CONES = {
    "zero": clarabel.ZeroConeT,
    "nonnegative": clarabel.NonnegativeConeT,
    "second_order": clarabel.SecondOrderConeT,
}


#: Cone residual above which a solution is rejected (the default of :class:`ConicProgram`).
FEASIBILITY_TOL = 1e-7
#: Clarabel's statuses after which a solve on updated data is repeated on a fresh set-up: no
#: convergence, or a proof of infeasibility only to its reduced accuracy.
_FAILED = ("NumericalError", "InsufficientProgress", "MaxIterations", "AlmostPrimalInfeasible",
           "AlmostDualInfeasible")


@dataclass(frozen=True)
class Cone:
    """One block of the cone K: its kind and its dimension (rows of A)."""

    kind: ConeKind
    dim: int


@dataclass(frozen=True)
class ConicSolution:
    """Result of :func:`solve_conic`.

    Attributes:
        x: (n,) the solution (meaningful only when ``found``).
        found: Clarabel solved it and the constraints hold to ``feasibility_tol``.
        status: Clarabel's status name (``Solved``, ``PrimalInfeasible``, ...).
        iterations: interior-point iterations.
        constraint_violation: largest cone residual of s = b - A x.
        objective: the objective value at x.
        solve_time: wall time of the solve (and of the set-up it repeated, if any) [s].
    """

    x: np.ndarray
    found: bool
    status: str
    iterations: int
    constraint_violation: float
    objective: float
    solve_time: float


def cone_violation(s: np.ndarray, cones: Sequence[Cone]) -> float:
    """Largest violation of s in K (0 when s lies in every cone)."""
    return _violation(s, _runs(cones))


def _violation(s: np.ndarray, runs: list[tuple[str, int, int]]) -> float:
    """:func:`cone_violation` with the cones as :func:`_runs`."""
    worst, start = 0.0, 0
    for kind, dim, count in runs:
        block = s[start:start + dim * count]
        start += dim * count
        if kind == "zero":
            worst = max(worst, float(np.max(np.abs(block), initial=0.0)))
        elif kind == "nonnegative":
            worst = max(worst, float(np.max(-block, initial=0.0)))
        else:  # count cones of one dimension at once
            block = block.reshape(count, dim)
            worst = max(worst, float(np.max(np.linalg.norm(block[:, 1:], axis=1) - block[:, 0])))
    return worst


def _runs(cones: Sequence[Cone]) -> list[tuple[str, int, int]]:
    """The cones as runs (kind, dim, count): consecutive second-order cones of one dimension
    together, any other cone alone."""
    runs: list[tuple[str, int, int]] = []
    for cone in cones:
        if runs and cone.kind == "second_order" and runs[-1][:2] == ("second_order", cone.dim):
            runs[-1] = ("second_order", cone.dim, runs[-1][2] + 1)
        else:
            runs.append((cone.kind, cone.dim, 1))
    return runs


@dataclass(frozen=True)
class _CscMatrix:
    """A compressed-sparse-column matrix as Clarabel's Python binding reads it (the attributes
    it takes from a ``scipy.sparse.csc_matrix``: ``shape``, ``indptr``, ``indices``, ``data``,
    ``nnz``, ``has_canonical_format``): built from a dense matrix and a fixed pattern by two
    gathers, where scipy's constructor costs as much as solving a small problem."""

    shape: tuple[int, int]
    indptr: np.ndarray
    indices: np.ndarray
    data: np.ndarray
    nnz: int
    has_canonical_format: bool = True


class _Pattern:
    """The nonzero pattern (m, n) of a matrix, in column-major order: the positions whose values
    a :class:`_CscMatrix` holds (explicit zeros included, so that updates keep the pattern)."""

    def __init__(self, mask: np.ndarray):
        self.mask = mask
        cols, rows = np.nonzero(mask.T)  # sorted by column, then row
        self.rows, self.cols = rows, cols
        self.indptr = np.zeros(mask.shape[1] + 1, dtype=np.int64)
        np.cumsum(np.count_nonzero(mask, axis=0), out=self.indptr[1:])

    def matrix(self, dense: np.ndarray) -> _CscMatrix:
        data = dense[self.rows, self.cols]
        return _CscMatrix(dense.shape, self.indptr, self.rows, data, data.size)

    def holds(self, dense: np.ndarray) -> bool:
        """Whether every nonzero of ``dense`` lies inside the pattern."""
        return not np.any(dense[~self.mask])


@functools.lru_cache(maxsize=64)
def _no_quadratic_cost(n: int) -> _CscMatrix:
    """The (n, n) zero P of a linear cost."""
    return _Pattern(np.zeros((n, n), dtype=bool)).matrix(np.zeros((n, n)))


class ConicProgram:
    """A conic program kept between solves (see the module docstring): Clarabel's solver is set
    up once (its KKT system's pattern, ordering and storage) and :meth:`update` changes q, A and b
    in place, as the iterations and the sweeps over directions of :mod:`hybrid_grasp.quality`
    do. Clarabel restarts its interior-point iterations at every :meth:`solve` (it has no warm
    start), but it keeps the equilibration (row and column scaling) of the data it was set up
    with; where that fails on updated data (neither a solution nor a full proof of
    infeasibility: seen as a ``NumericalError`` at a feasible but not optimal point), the solver
    is set up again on the current data and the solve repeated, so a solution is then the
    one-shot solve's.

    Args:
        q: (n,) linear cost.
        A: (m, n) constraint rows, m the sum of the cones' dimensions.
        b: (m,) their right-hand side.
        cones: the blocks of K, in the order of A's rows.
        P: (n, n) symmetric positive semi-definite quadratic cost, or None (a linear cost).
        pattern: (m, n) bool, the entries of A that updates may change (always with A's
            nonzeros); an update with a nonzero outside it sets the solver up again.
        tolerance: Clarabel's feasibility and duality-gap tolerances.
        feasibility_tol: cone residual above which a solution is rejected.
        max_iter: interior-point iterations.
    Raises:
        SolverError: inconsistent or non-finite data.
    """

    def __init__(self, q: np.ndarray, A: np.ndarray, b: np.ndarray, cones: Sequence[Cone], *,
                 P: np.ndarray | None = None, pattern: np.ndarray | None = None,
                 tolerance: float = 1e-10, feasibility_tol: float = FEASIBILITY_TOL,
                 max_iter: int = 200):
        self.q, self.A, self.b = _checked(q, A, b, cones, P)
        self.cones = tuple(cones)
        self.P = None if P is None else np.array(P, float)
        self.feasibility_tol = float(feasibility_tol)
        self._runs = _runs(self.cones)
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.max_iter = int(max_iter)
        for name in ("tol_feas", "tol_gap_abs", "tol_gap_rel"):
            setattr(settings, name, float(tolerance))
        self._settings = settings
        n = self.q.size
        self._P = (_no_quadratic_cost(n) if self.P is None
                   else _Pattern(np.triu(np.ones((n, n), dtype=bool))).matrix(self.P))
        self._setup(self.A != 0.0 if pattern is None else np.asarray(pattern, bool) | (self.A != 0))

    def _setup(self, mask: np.ndarray) -> None:
        self._pattern = _Pattern(mask)
        try:
            self._solver = clarabel.DefaultSolver(
                self._P, self.q, self._pattern.matrix(self.A), self.b,
                [_CONES[c.kind](c.dim) for c in self.cones], self._settings)
        except (RuntimeError, ValueError, TypeError) as exc:
            raise SolverError(f"Clarabel rejected the problem: {exc}") from exc
        self._updatable = self._solver.is_data_update_allowed()
        self._updated = False  # (whether the data changed since the set-up)

    def update(self, *, q: np.ndarray | None = None, A: np.ndarray | None = None,
               b: np.ndarray | None = None) -> None:
        """Replace q (n,), A (m, n) and b (m,) (each optional; shapes as at construction)."""
        q, A, b = _checked(self.q if q is None else q, self.A if A is None else A,
                           self.b if b is None else b, self.cones, self.P)
        if not self._updatable or not self._pattern.holds(A):
            self.q, self.A, self.b = q, A, b
            self._setup(self._pattern.mask | (A != 0.0))
            return
        self._solver.update(q=q, A=self._pattern.matrix(A).data, b=b)
        self.q, self.A, self.b = q, A, b
        self._updated = True

    def solve(self) -> ConicSolution:
        """Solve with the current data (see :class:`ConicSolution`)."""
        start = time.perf_counter()
        result = self._solver.solve()
        status = str(result.status)
        if self._updated and status in _FAILED:  # (the first data's scaling failed)
            self._setup(self._pattern.mask)
            result = self._solver.solve()
            status = str(result.status)
        elapsed = time.perf_counter() - start
        x = np.array(result.x, dtype=float)
        violation = (_violation(self.b - self.A @ x, self._runs) if np.all(np.isfinite(x))
                     else np.inf)
        found = status == "Solved" and violation <= self.feasibility_tol
        objective = float(self.q @ x + (0.0 if self.P is None else 0.5 * x @ self.P @ x))
        return ConicSolution(x, found, status, int(result.iterations), float(violation),
                             objective, elapsed)


def _checked(q, A, b, cones: Sequence[Cone], P) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q, A, b as float arrays (copies: the program's own), their shapes and values checked
    against the cones and P."""
    q = np.array(q, float)
    A = np.array(A, float)
    b = np.array(b, float)
    n, m = q.size, sum(c.dim for c in cones)
    if A.shape != (m, n) or b.shape != (m,) or (P is not None and np.shape(P) != (n, n)):
        raise SolverError(f"conic data have inconsistent shapes: q {q.shape}, A {A.shape}, "
                          f"b {b.shape}, P {None if P is None else np.shape(P)}, cone rows {m}")
    if not (np.isfinite(q).all() and np.isfinite(A).all() and np.isfinite(b).all()
            and (P is None or np.isfinite(P).all())):
        raise SolverError("conic data contain non-finite values")
    if any(c.kind not in _CONES or c.dim < 1 for c in cones):
        raise SolverError(f"unknown cone in {cones}")
    return q, A, b


def solve_conic(q: np.ndarray, A: np.ndarray, b: np.ndarray, cones: Sequence[Cone], *,
                P: np.ndarray | None = None, tolerance: float = 1e-10,
                feasibility_tol: float = FEASIBILITY_TOL, max_iter: int = 200) -> ConicSolution:
    """Solve a conic program once with Clarabel (see the module docstring; the arguments are
    :class:`ConicProgram`'s).

    Raises:
        SolverError: inconsistent or non-finite data.
    """
    return ConicProgram(q, A, b, cones, P=P, tolerance=tolerance,
                        feasibility_tol=feasibility_tol, max_iter=max_iter).solve()
