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
from scipy import sparse

from .exceptions import SolverError

ConeKind = Literal["zero", "nonnegative", "second_order"]

_CONES = {
    "zero": clarabel.ZeroConeT,
    "nonnegative": clarabel.NonnegativeConeT,
    "second_order": clarabel.SecondOrderConeT,
}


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
        solve_time: wall time of setup and solve [s].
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
    worst, start = 0.0, 0
    for kind, dim, count in _runs(cones):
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


@functools.lru_cache(maxsize=64)
def _no_quadratic_cost(n: int) -> sparse.csc_matrix:
    """The (n, n) zero P of a linear cost (Clarabel only reads it, and building one costs about
    as much as solving a small problem)."""
    return sparse.csc_matrix((n, n))


def solve_conic(q: np.ndarray, A: np.ndarray, b: np.ndarray, cones: Sequence[Cone], *,
                P: np.ndarray | None = None, tolerance: float = 1e-10,
                feasibility_tol: float = 1e-7, max_iter: int = 200) -> ConicSolution:
    """Solve a conic program with Clarabel (see the module docstring).

    Args:
        q: (n,) linear cost.
        A: (m, n) constraint rows, m the sum of the cones' dimensions.
        b: (m,) their right-hand side.
        cones: the blocks of K, in the order of A's rows.
        P: (n, n) symmetric positive semi-definite quadratic cost, or None (a linear cost).
        tolerance: Clarabel's feasibility and duality-gap tolerances.
        feasibility_tol: cone residual above which the solution is rejected.
        max_iter: interior-point iterations.
    Raises:
        SolverError: inconsistent or non-finite data.
    """
    q = np.asarray(q, float)
    A = np.asarray(A, float)
    b = np.asarray(b, float)
    n, m = q.size, sum(c.dim for c in cones)
    if A.shape != (m, n) or b.shape != (m,) or (P is not None and np.shape(P) != (n, n)):
        raise SolverError(f"conic data have inconsistent shapes: q {q.shape}, A {A.shape}, "
                          f"b {b.shape}, P {None if P is None else np.shape(P)}, cone rows {m}")
    if not (np.isfinite(q).all() and np.isfinite(A).all() and np.isfinite(b).all()
            and (P is None or np.isfinite(P).all())):
        raise SolverError("conic data contain non-finite values")
    if any(c.kind not in _CONES or c.dim < 1 for c in cones):
        raise SolverError(f"unknown cone in {cones}")
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.max_iter = int(max_iter)
    for name in ("tol_feas", "tol_gap_abs", "tol_gap_rel"):
        setattr(settings, name, float(tolerance))
    P_upper = (_no_quadratic_cost(n) if P is None
               else sparse.triu(sparse.csc_matrix(np.asarray(P, float)), format="csc"))
    start = time.perf_counter()
    try:
        solver = clarabel.DefaultSolver(P_upper, q, sparse.csc_matrix(A), b,
                                        [_CONES[c.kind](c.dim) for c in cones], settings)
        result = solver.solve()
    except (RuntimeError, ValueError, TypeError) as exc:
        raise SolverError(f"Clarabel rejected the problem: {exc}") from exc
    elapsed = time.perf_counter() - start
    x = np.array(result.x, dtype=float)
    status = str(result.status)
    violation = cone_violation(b - A @ x, cones) if np.all(np.isfinite(x)) else np.inf
    found = status == "Solved" and violation <= feasibility_tol
    objective = float(q @ x + (0.0 if P is None else 0.5 * x @ np.asarray(P) @ x))
    return ConicSolution(x, found, status, int(result.iterations), float(violation), objective,
                         elapsed)
