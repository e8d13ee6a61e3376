"""Orthonormal bases of ranges, null spaces and intersections, with recorded rank decisions.

Every subspace of the closure analysis (Sec. IV-VI of the paper) is a range, a null space or an
intersection of those. All of them are computed here from singular value decompositions, with one
rule for the rank: a singular value counts when it exceeds ``rtol * scale``, where ``scale`` is the
norm of the matrix the subspace belongs to: the 2-norm of J or G_O for their own ranks, the
Frobenius norm of G_O or G_OJ for products built from them (not the norm of the product, so that an
identically zero product has rank 0). Each decision is kept as a :class:`RankDecision` so that a
user can see how clear-cut it was.

Bases are returned as matrices whose *columns* are orthonormal, in the order the SVD gives them;
:func:`canonical_signs` makes their signs deterministic
(the entry of largest magnitude of each column
positive). Bases are still not unique when a space has dimension > 1: compare them through
:func:`projector`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from .exceptions import DecompositionError

#: A rank decision is "unclear" when a kept or a dropped singular value is within this factor of
#: the threshold ``rtol * scale``.
CLEAR_CUT_RATIO = 100.0


@dataclass(frozen=True)
class RankDecision:
    """How one rank was decided.

    Attributes:
        name: what was ranked (e.g. ``"J"``, ``"G_O (ker J^T)"``).
        rank: the rank decided.
        threshold: singular values above this count [units of the matrix].
        smallest_kept: smallest singular value counted (``nan`` when the rank is 0).
        largest_dropped: largest singular value not counted (0 when none was dropped).
    """

    name: str
    rank: int
    threshold: float
    smallest_kept: float
    largest_dropped: float

    @property
    def margin(self) -> float:
        """min(smallest_kept / threshold, threshold / largest_dropped); large means clear-cut."""
        kept = self.smallest_kept / self.threshold if self.rank > 0 else np.inf
        dropped = self.threshold / self.largest_dropped if self.largest_dropped > 0 else np.inf
        return float(min(kept, dropped))

    @property
    def clear_cut(self) -> bool:
        """Whether both the kept and the dropped singular values are far from the threshold."""
        return self.margin >= CLEAR_CUT_RATIO

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "rank": self.rank,
            "threshold": self.threshold,
            "smallest_kept": None if self.rank == 0 else self.smallest_kept,
            "largest_dropped": self.largest_dropped,
            "clear_cut": self.clear_cut,
        }


def svd(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Full SVD A = U diag(s) Vt of a small dense matrix (m, n): U (m, m), s (min(m, n),)
    descending, Vt (n, n).

    LAPACK's divide-and-conquer ``dgesdd`` called directly: the same routine as
    ``numpy.linalg.svd``, without its wrapper's overhead (2-3x on the few-by-few matrices of a
    grasp). Raises DecompositionError if it does not converge.
    """
    U, s, Vt, info = lapack.dgesdd(A, compute_uv=1, full_matrices=1)
    if info != 0:
        raise DecompositionError(f"the SVD of a {A.shape[0]}x{A.shape[1]} matrix did not converge "
                                 f"(LAPACK dgesdd info = {info})")
    return U, s, Vt


def canonical_signs(basis: np.ndarray) -> np.ndarray:
    """Flip each column so that its entry of largest magnitude is positive. Shape unchanged.

    Entries within a relative 1e-8 of the largest count as ties, and the first of them decides,
    so that round-off cannot flip the sign of, e.g., (0.7071, -0.7071).
    """
    if basis.shape[1] == 0:
        return basis
    magnitude = np.abs(basis)
    first = np.argmax(magnitude >= (1.0 - 1e-8) * magnitude.max(axis=0), axis=0)
    pivots = basis[first, np.arange(basis.shape[1])]
    return basis * np.where(pivots < 0.0, -1.0, 1.0)


@dataclass(frozen=True)
class SVDSubspaces:
    """Range and null-space bases of a matrix A (m x n) from one SVD.

    Attributes:
        range: (m, r) orthonormal basis of Im A.
        corange: (n, r) orthonormal basis of Im A^T, paired with ``range``:
            A = range diag(singular_values) corange^T (signs as the SVD gives them).
        null: (n, n - r) orthonormal basis of ker A.
        left_null: (m, m - r) orthonormal basis of ker A^T.
        singular_values: (r,) the kept singular values, descending.
        decision: the rank decision.
    """

    range: np.ndarray
    corange: np.ndarray
    null: np.ndarray
    left_null: np.ndarray
    singular_values: np.ndarray
    decision: RankDecision

    @property
    def rank(self) -> int:
        return self.decision.rank

    def pinv(self) -> np.ndarray:
        """Moore-Penrose pseudo-inverse A^+ (n x m) with this rank decision."""
        return (self.corange / self.singular_values) @ self.range.T


def svd_subspaces(A: np.ndarray, name: str, rtol: float,
                  scale: float | None = None) -> SVDSubspaces:
    """Decompose A (m x n) into its four fundamental subspaces with a recorded rank decision.

    Args:
        A: the matrix.
        name: label of the rank decision.
        rtol: relative tolerance; singular values above ``rtol * scale`` count.
        scale: the size that ``rtol`` is relative to; defaults to the largest singular value of A.
    """
    m, n = A.shape
    if m == 0 or n == 0:
        decision = RankDecision(name, 0, 0.0, np.nan, 0.0)
        return SVDSubspaces(
            np.zeros((m, 0)), np.zeros((n, 0)), np.eye(n), np.eye(m), np.zeros(0), decision
        )
    U, s, Vt = svd(A)
    if scale is None:
        scale = float(s[0]) if s.size else 0.0
    threshold = rtol * scale if scale > 0 else np.finfo(float).tiny
    r = int(np.count_nonzero(s > threshold))
    decision = RankDecision(
        name=name,
        rank=r,
        threshold=float(threshold),
        smallest_kept=float(s[r - 1]) if r > 0 else np.nan,
        largest_dropped=float(s[r]) if r < s.size else 0.0,
    )
    return SVDSubspaces(
        range=U[:, :r],
        corange=Vt[:r].T,
        null=Vt[r:].T,
        left_null=U[:, r:],
        singular_values=s[:r],
        decision=decision,
    )


def projector(basis: np.ndarray) -> np.ndarray:
    """Orthogonal projector onto the span of the orthonormal columns of ``basis`` (n x k)
    -> (n x n)."""
    return basis @ basis.T


def intersect_with_null(
    basis: np.ndarray, B: np.ndarray, name: str, rtol: float, scale: float
) -> tuple[np.ndarray, RankDecision]:
    """Orthonormal basis of Im(basis) ∩ ker B.

    Args:
        basis: (n, k) orthonormal columns spanning a subspace S.
        B: (m, n) matrix.
    Returns:
        (n, j) orthonormal basis of {x in S : B x = 0}, and the rank decision on ``B @ basis``.
    """
    sub = svd_subspaces(B @ basis, name, rtol, scale)
    return basis @ sub.null, sub.decision


def subspace_intersection_dim(U: np.ndarray, V: np.ndarray, tol: float = 1e-8) -> int:
    """dim(Im U ∩ Im V) for orthonormal column bases U (n x k), V (n x l), via principal angles."""
    if U.shape[1] == 0 or V.shape[1] == 0:
        return 0
    cosines = np.linalg.svd(U.T @ V, compute_uv=False)
    return int(np.count_nonzero(cosines > 1.0 - tol))


def align_basis(basis: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Rotate an orthonormal basis within its span to be closest to a reference basis.

    Solves the orthogonal Procrustes problem min_Q ||basis Q - reference||_F over orthogonal Q, so
    that a basis recomputed at every control step changes continuously (no sign flips, no
    in-subspace rotation): the discrete counterpart of transporting the basis without rotation.

    Args:
        basis: (n, k) orthonormal columns.
        reference: (n, k) the previous basis.
    Returns:
        (n, k) orthonormal columns spanning the same space as ``basis``.
    """
    if basis.shape != reference.shape or basis.shape[1] == 0:
        return basis
    if basis.shape[1] == 1:  # the orthogonal 1x1 matrices are +-1
        return basis if float(basis[:, 0] @ reference[:, 0]) >= 0.0 else -basis
    U, _, Vt = svd(basis.T @ reference)
    return basis @ (U @ Vt)
