"""Tests of :mod:`hybrid_grasp.subspaces`: SVD subspaces, rank decisions, intersections, alignment.

Random matrices come from numpy generators seeded by hypothesis, with singular values designed to be
either clearly kept (>= 1e-3 relative) or exactly zero, so that every rank is unambiguous.

Tolerances: SPAN_TOL (1e-10) for projector differences, RES_TOL (1e-12) for residuals of
O(1)-sized matrices.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from hybrid_grasp.subspaces import (
    CLEAR_CUT_RATIO,
    RankDecision,
    align_basis,
    canonical_signs,
    intersect_with_null,
    projector,
    subspace_intersection_dim,
    svd_subspaces,
)

SPAN_TOL = 1e-10
RES_TOL = 1e-12

SETTINGS = settings(max_examples=60, derandomize=True, deadline=None, database=None)


def random_orthonormal(rng: np.random.Generator, n: int, k: int) -> np.ndarray:
    """(n, k) orthonormal columns, uniformly distributed."""
    if k == 0:
        return np.zeros((n, 0))
    Q, R = np.linalg.qr(rng.normal(size=(n, k)))
    return Q * np.sign(np.diag(R))


def matrix_of_rank(rng: np.random.Generator, m: int, n: int, r: int) -> np.ndarray:
    """(m, n) of rank r, nonzero singular values in [1e-3, 1] * 10^U(-2, 2) (well separated)."""
    scale = 10.0 ** rng.uniform(-2, 2)
    s = scale * np.sort(rng.uniform(1e-3, 1.0, r))[::-1]
    return random_orthonormal(rng, m, r) @ np.diag(s) @ random_orthonormal(rng, n, r).T


def assert_same_span(X: np.ndarray, Y: np.ndarray, what: str) -> None:
    assert X.shape == Y.shape, f"{what}: {X.shape} vs {Y.shape}"
    gap = float(np.linalg.norm(projector(X) - projector(Y), 2)) if X.size else 0.0
    assert gap <= SPAN_TOL, f"{what}: {gap:.3e}"


def assert_orthonormal_columns(X: np.ndarray, what: str) -> None:
    err = float(np.linalg.norm(X.T @ X - np.eye(X.shape[1]), 2)) if X.size else 0.0
    assert err <= RES_TOL * 10, f"{what}: {err:.3e}"


def assert_canonical(X: np.ndarray, what: str) -> None:
    """The entry of largest magnitude of every column is positive."""
    for j in range(X.shape[1]):
        column = X[:, j]
        assert column[np.argmax(np.abs(column))] > 0, f"{what}: column {j} {column}"


@st.composite
def ranked_matrices(draw, max_size: int = 7):
    m = draw(st.integers(1, max_size))
    n = draw(st.integers(1, max_size))
    r = draw(st.integers(0, min(m, n)))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    return matrix_of_rank(rng, m, n, r), r


# ---------------------------------------------------------------------- RankDecision
MARGINS = [
    # id, rank, threshold, smallest kept, largest dropped, margin, clear-cut
    ("both far", 2, 1e-9, 1e-6, 1e-13, 1e3, True),
    ("kept is the closer", 2, 1e-9, 1e-6, 1e-16, 1e3, True),
    ("dropped is the closer", 2, 1e-9, 1.0, 1e-12, 1e3, True),
    ("nothing dropped", 1, 1e-9, 3e-9, 0.0, 3.0, False),
    ("dropped near", 1, 1e-9, 1.0, 5e-10, 2.0, False),
    ("rank 0 ignores kept", 0, 1e-9, math.nan, 1e-12, 1e3, True),
    ("empty matrix", 0, 0.0, math.nan, 0.0, math.inf, True),
    ("exactly the clear-cut ratio", 1, 1.0, 100.0, 0.0, 100.0, True),
    ("just below the ratio", 1, 1.0, 99.0, 0.0, 99.0, False),
]


@pytest.mark.parametrize("rank, threshold, kept, dropped, margin, clear",
                         [c[1:] for c in MARGINS], ids=[c[0] for c in MARGINS])
def test_rank_decision_margin(rank, threshold, kept, dropped, margin, clear):
    decision = RankDecision("A", rank, threshold, kept, dropped)
    assert decision.margin == pytest.approx(margin, rel=1e-12)
    assert decision.clear_cut is clear
    assert CLEAR_CUT_RATIO == 100.0
    data = json.loads(json.dumps(decision.to_dict(), allow_nan=False))
    assert data["rank"] == rank and data["clear_cut"] is clear
    assert data["smallest_kept"] == (None if rank == 0 else kept)
    assert data["largest_dropped"] == dropped


# ---------------------------------------------------------------------- svd_subspaces
@SETTINGS
@given(case=ranked_matrices())
def test_svd_subspaces_four_fundamental_subspaces(case):
    A, r = case
    m, n = A.shape
    sub = svd_subspaces(A, "A", 1e-9)
    assert sub.rank == r and sub.decision.name == "A"
    shapes = {"range": (m, r), "corange": (n, r), "null": (n, n - r), "left_null": (m, m - r)}
    for name, shape in shapes.items():
        basis = getattr(sub, name)
        assert basis.shape == shape, name
        assert_orthonormal_columns(basis, name)
    scale = float(np.linalg.norm(A, 2))
    assert np.linalg.norm(A @ sub.null) <= RES_TOL * max(1.0, scale)
    assert np.linalg.norm(A.T @ sub.left_null) <= RES_TOL * max(1.0, scale)
    if r:
        assert_same_span(sub.range, scipy.linalg.orth(A, rcond=1e-9), "range")
        assert_same_span(sub.corange, scipy.linalg.orth(A.T, rcond=1e-9), "corange")
    # The pairing survives the sign normalisation: A = range diag(s) corange^T, pinv is right.
    rebuilt = sub.range @ np.diag(sub.singular_values) @ sub.corange.T
    np.testing.assert_allclose(rebuilt, A, rtol=0, atol=1e-12 * max(1.0, scale))
    np.testing.assert_allclose(sub.pinv(), np.linalg.pinv(A, rcond=1e-9), rtol=0,
                               atol=1e-9 * max(1.0, np.linalg.norm(np.linalg.pinv(A), 2)))


def test_svd_subspaces_threshold_rule():
    """Singular values strictly above rtol * scale count; ``scale`` defaults to ||A||."""
    A = np.diag([1.0, 1e-9, 0.0])
    assert svd_subspaces(A, "A", 1e-9).rank == 1  # 1e-9 equals the threshold: dropped
    assert svd_subspaces(A, "A", 0.99e-9).rank == 2
    decision = svd_subspaces(A, "A", 1e-9, scale=1e-3).decision
    assert decision.rank == 2 and decision.threshold == pytest.approx(1e-12)
    assert decision.smallest_kept == 1e-9 and decision.largest_dropped == 0.0


def test_svd_subspaces_zero_and_empty_matrices():
    zero = svd_subspaces(np.zeros((3, 2)), "zero", 1e-9)
    assert zero.rank == 0 and zero.null.shape == (2, 2) and zero.left_null.shape == (3, 3)
    assert zero.pinv().shape == (2, 3) and not np.any(zero.pinv())
    # a product that is zero relative to its owner's scale has rank 0
    tiny = svd_subspaces(np.full((2, 2), 1e-20), "tiny", 1e-9, scale=1.0)
    assert tiny.rank == 0
    for shape in ((0, 3), (3, 0)):
        empty = svd_subspaces(np.zeros(shape), "empty", 1e-9)
        assert empty.rank == 0
        assert empty.null.shape == (shape[1], shape[1])
        assert empty.left_null.shape == (shape[0], shape[0])
        assert empty.range.shape == (shape[0], 0) and empty.corange.shape == (shape[1], 0)
        assert empty.decision.clear_cut


# ---------------------------------------------------------------------- projector, signs
@SETTINGS
@given(n=st.integers(1, 6), k=st.integers(0, 6), seed=st.integers(0, 2**32 - 1))
def test_projector(n, k, seed):
    k = min(k, n)
    X = random_orthonormal(np.random.default_rng(seed), n, k)
    P = projector(X)
    assert P.shape == (n, n)
    np.testing.assert_allclose(P @ P, P, rtol=0, atol=RES_TOL)
    np.testing.assert_allclose(P, P.T, rtol=0, atol=0)
    np.testing.assert_allclose(P @ X, X, rtol=0, atol=RES_TOL)
    assert np.trace(P) == pytest.approx(k, abs=1e-12)


@SETTINGS
@given(n=st.integers(1, 6), k=st.integers(0, 5), seed=st.integers(0, 2**32 - 1))
def test_canonical_signs(n, k, seed):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, k))
    Y = canonical_signs(X)
    assert Y.shape == X.shape
    assert_canonical(Y, "canonical_signs")
    # only whole columns are flipped
    np.testing.assert_array_equal(np.abs(Y), np.abs(X))
    for j in range(k):
        assert np.array_equal(Y[:, j], X[:, j]) or np.array_equal(Y[:, j], -X[:, j])
    # idempotent, and blind to the input's signs
    np.testing.assert_array_equal(canonical_signs(Y), Y)
    flips = rng.choice([-1.0, 1.0], size=k)
    np.testing.assert_array_equal(canonical_signs(X * flips), Y)


def test_canonical_signs_edge_cases():
    assert canonical_signs(np.zeros((3, 0))).shape == (3, 0)
    X = np.array([[0.0, -2.0], [0.0, 1.0]])
    np.testing.assert_array_equal(canonical_signs(X), [[0.0, 2.0], [0.0, -1.0]])


# ---------------------------------------------------------------------- intersections
@st.composite
def intersection_cases(draw):
    """(S basis (n, k), B (m, n), expected dim of Im S ∩ ker B).

    ker B has dimension n - rank B; S is spanned by j vectors of ker B and k - j generic ones.
    """
    n = draw(st.integers(2, 7))
    rank_B = draw(st.integers(0, n - 1))
    m = draw(st.integers(max(rank_B, 1), 7))
    j = draw(st.integers(0, n - rank_B))
    k = draw(st.integers(j, min(n, j + rank_B)))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    B = matrix_of_rank(rng, m, n, rank_B)
    kernel = scipy.linalg.null_space(B, rcond=1e-9) if rank_B else np.eye(n)
    inside = kernel @ random_orthonormal(rng, kernel.shape[1], j)
    generic = rng.normal(size=(n, k - j))
    S = scipy.linalg.orth(np.hstack([inside, generic])) if k else np.zeros((n, 0))
    assert S.shape[1] == k
    return S, B, j


@SETTINGS
@given(case=intersection_cases())
def test_intersect_with_null(case):
    S, B, expected = case
    scale = max(float(np.linalg.norm(B, 2)), 1e-300)
    X, decision = intersect_with_null(S, B, "B S", 1e-9, scale)
    assert X.shape == (S.shape[0], expected)
    assert decision.name == "B S" and decision.rank == S.shape[1] - expected
    assert_orthonormal_columns(X, "S ∩ ker B")
    np.testing.assert_allclose(projector(S) @ X, X, rtol=0, atol=1e-10)
    assert np.linalg.norm(B @ X) <= 1e-10 * max(1.0, scale)
    # independently: dim(S ∩ ker B) = dim S + dim ker B - dim(S + ker B)
    kernel = scipy.linalg.null_space(B, rcond=1e-9)
    both = np.hstack([S, kernel])
    independent = S.shape[1] + kernel.shape[1] - (
        np.linalg.matrix_rank(both, tol=1e-8) if both.size else 0)
    assert independent == expected


@SETTINGS
@given(n=st.integers(2, 7), data=st.data())
def test_subspace_intersection_dim(n, data):
    """U = span(C, A), V = span(C, W + A G) with C, A, W orthonormal blocks: U ∩ V = span C."""
    j = data.draw(st.integers(0, n))
    k1 = data.draw(st.integers(j, n))
    k2 = data.draw(st.integers(j, j + n - k1))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    Q = random_orthonormal(rng, n, n)
    common, only_1, only_2 = Q[:, :j], Q[:, j:k1], Q[:, k1 : k1 + k2 - j]
    U = np.hstack([common, only_1]) @ random_orthonormal(rng, k1, k1)
    tilted = only_2 + only_1 @ rng.normal(size=(k1 - j, k2 - j))
    V = scipy.linalg.orth(np.hstack([common, tilted])) if k2 else np.zeros((n, 0))
    assert V.shape[1] == k2
    assert subspace_intersection_dim(U, V) == j
    assert subspace_intersection_dim(V, U) == j


@pytest.mark.parametrize(
    "angle, counted",
    [(0.0, True), (1e-6, True), (1e-4, True), (2e-4, False), (1e-3, False), (0.5, False)],
)
def test_subspace_intersection_dim_tolerance(angle, counted):
    """Lines at principal angle theta count as one when cos(theta) > 1 - 1e-8 (theta < ~1.4e-4)."""
    U = np.array([[1.0], [0.0]])
    V = np.array([[np.cos(angle)], [np.sin(angle)]])
    assert subspace_intersection_dim(U, V) == int(counted)
    assert subspace_intersection_dim(U, np.zeros((2, 0))) == 0


# ---------------------------------------------------------------------- align_basis
@st.composite
def alignment_cases(draw):
    n = draw(st.integers(1, 7))
    k = draw(st.integers(1, n))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    return random_orthonormal(rng, n, k), random_orthonormal(rng, n, k), rng


@SETTINGS
@given(case=alignment_cases())
def test_align_basis_is_the_procrustes_solution(case):
    basis, reference, rng = case
    aligned = align_basis(basis, reference)
    assert aligned.shape == basis.shape
    assert_orthonormal_columns(aligned, "aligned")
    assert_same_span(aligned, basis, "aligned vs basis")
    Q, _ = scipy.linalg.orthogonal_procrustes(basis, reference)
    best = float(np.linalg.norm(basis @ Q - reference))
    assert float(np.linalg.norm(aligned - reference)) <= best + 1e-10
    # no other orthogonal recombination of the basis is closer to the reference
    for _ in range(5):
        other = random_orthonormal(rng, basis.shape[1], basis.shape[1])
        other_distance = float(np.linalg.norm(basis @ other - reference))
        assert float(np.linalg.norm(aligned - reference)) <= other_distance + 1e-10


@SETTINGS
@given(case=alignment_cases())
def test_align_basis_recovers_a_reference_of_the_same_span(case):
    """A basis re-expressed with any rotation or sign flips within its span aligns back exactly."""
    basis, _, rng = case
    k = basis.shape[1]
    mixed = basis @ random_orthonormal(rng, k, k) @ np.diag(rng.choice([-1.0, 1.0], size=k))
    np.testing.assert_allclose(align_basis(mixed, basis), basis, rtol=0, atol=1e-10)


@SETTINGS
@given(case=alignment_cases(), eps=st.sampled_from([1e-8, 1e-5, 1e-3]))
def test_align_basis_follows_a_slowly_moving_subspace(case, eps):
    """A slightly perturbed subspace, with an arbitrary basis, aligns to within O(eps)."""
    reference, _, rng = case
    n, k = reference.shape
    moved = scipy.linalg.orth(reference + eps * rng.normal(size=(n, k)))
    scrambled = moved @ random_orthonormal(rng, k, k)
    aligned = align_basis(scrambled, reference)
    assert_same_span(aligned, moved, "aligned vs moved")
    assert float(np.linalg.norm(aligned - reference)) <= 10.0 * eps * np.sqrt(n * k)


def test_align_basis_leaves_mismatched_or_empty_bases_alone():
    basis = np.eye(4)[:, :2]
    reference = np.eye(4)[:, :3]
    assert align_basis(basis, reference) is basis
    empty = np.zeros((4, 0))
    assert align_basis(empty, empty) is empty


def test_canonical_signs_do_not_flip_on_round_off_ties():
    """(0.7071, -0.7071): the first of the tied entries decides, whatever the last bit says."""
    base = np.array([[np.sqrt(0.5)], [-np.sqrt(0.5)]])
    for eps in (0.0, 1e-15, -1e-15):
        perturbed = base + np.array([[0.0], [eps]])
        assert canonical_signs(perturbed)[0, 0] > 0
        assert canonical_signs(-perturbed)[0, 0] > 0
