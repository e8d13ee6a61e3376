"""Tests of :mod:`hybrid_grasp.closure`: the canonical decomposition of Sec. IV-VI.

* Property tests over random planar and spatial grasps built from physical structure
  (:mod:`random_grasps`): every identity of eqs. (3)-(33) is checked against an independent
  computation (scipy null spaces and ranges, numpy pseudo-inverses). Bases are compared through
  their orthogonal projectors.
* Invariance of every subspace under reordering of contacts and of joints and under a change of
  world frame.
* The paper's grasp (Sec. VIII), with the subspaces derived by hand.
* Degenerate input (ShapeError) and near-singular input (RankWarning).

Tolerances (explicit, never chosen by the data):
    SPAN_TOL: ||P_X - P_Y||_2 of two projectors that should be equal.
    RES_TOL: a residual that should vanish, relative to the norm of the matrices involved.
    Ranks of the independent computations are decided at ``random_grasps.RANK_RTOL`` (1e-8)
    relative to the natural scale of each matrix; the random grasps have no singular value in
    ``random_grasps.GREY_ZONE`` (1e-11, 1e-5), so the decision is unambiguous.
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
import scipy.linalg
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hybrid_grasp.closure import DEFAULT_RTOL, ClosureDecomposition, decompose
from hybrid_grasp.exceptions import (
    ConditioningWarning,
    DecompositionError,
    HybridGraspError,
    RankWarning,
    ShapeError,
)
from hybrid_grasp.problems import load_problem
from hybrid_grasp.subspaces import projector
from tests.random_grasps import (
    RANK_RTOL,
    build_grasp,
    grasp_matrix,
    pinocchio_kinematics,
    random_grasps,
    rotations,
    wrench_transform,
)

SPAN_TOL = 1e-8
RES_TOL = 1e-10

PROPERTY_SETTINGS = settings(
    max_examples=60,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)


# ---------------------------------------------------------------------- independent references
def _norm(A: np.ndarray) -> float:
    return float(np.linalg.norm(A, 2)) if A.size else 0.0


def ref_rank(A: np.ndarray, scale: float | None = None) -> int:
    """Rank counting singular values above RANK_RTOL * scale (default ||A||)."""
    if A.size == 0:
        return 0
    s = np.linalg.svd(A, compute_uv=False)
    scale = float(s[0]) if scale is None else scale
    return int(np.count_nonzero(s > RANK_RTOL * scale)) if scale > 0 else 0


def ref_null(A: np.ndarray, scale: float | None = None) -> np.ndarray:
    """Orthonormal basis of ker A (scipy), rank decided relative to ``scale`` (default ||A||)."""
    n = A.shape[1]
    top = _norm(A)
    scale = top if scale is None else scale
    if A.shape[0] == 0 or top <= RANK_RTOL * scale:
        return np.eye(n)
    return scipy.linalg.null_space(A, rcond=RANK_RTOL * scale / top)


def ref_orth(A: np.ndarray, scale: float | None = None) -> np.ndarray:
    """Orthonormal basis of Im A (scipy), rank decided relative to ``scale`` (default ||A||)."""
    top = _norm(A)
    scale = top if scale is None else scale
    if A.shape[1] == 0 or top <= RANK_RTOL * scale:
        return np.zeros((A.shape[0], 0))
    return scipy.linalg.orth(A, rcond=RANK_RTOL * scale / top)


class Reference:
    """Every subspace of the decomposition, computed directly from its definition.

    Joint-space bases are (M, k), force-space (Ld, k), object-space (D, k): orthonormal columns.
    """

    def __init__(self, J: np.ndarray, G_O: np.ndarray):
        Ld, M = J.shape
        D = G_O.shape[0]
        self.M, self.Ld, self.D = M, Ld, D
        self.norm_J, self.norm_G = _norm(J), _norm(G_O)
        J_pinv = np.linalg.pinv(J, rcond=RANK_RTOL)
        self.J_T_pinv = np.linalg.pinv(J.T, rcond=RANK_RTOL)  # (Ld, M)
        self.G_OJ = G_O @ self.J_T_pinv  # (D, M)
        self.norm_GOJ = _norm(self.G_OJ)
        self.A_O = np.hstack([J, -G_O.T])
        self.rank_J = ref_rank(J)
        self.rank_G_O = ref_rank(G_O)
        self.rank_A_O = ref_rank(self.A_O)
        self.a = M + D - self.rank_A_O  # dim ker A_O, eq. (4)
        self.ker_A_O = ref_null(self.A_O)
        self.ker_J = ref_null(J)
        self.im_J_T = ref_orth(J.T)
        self.ker_J_T = ref_null(J.T)
        self.ker_G_O = ref_null(G_O)
        self.ker_G_O_T = ref_null(G_O.T)
        # SAFC = {v : G_O^T v in Im J} = ker((I - J J^+) G_O^T), eq. (28)
        self.safc = ref_null((np.eye(Ld) - J @ J_pinv) @ G_O.T, self.norm_G)
        # Xi spans G_O (I - (J^T)^+ J^T), eq. (8)
        self.Xi = ref_orth(G_O @ (np.eye(Ld) - self.J_T_pinv @ J.T), self.norm_G)
        stacked = np.vstack([J.T / self.norm_J if self.norm_J else J.T, G_O / self.norm_G])
        self.hyperstatic = ref_null(stacked, 1.0)  # ker J^T ∩ ker G_O
        self.K = self.safc.T @ self.G_OJ  # E~_P2 G_OJ in the reference's SAFC basis
        self.rank_G_OJ = ref_rank(self.G_OJ)
        self.rank_K = ref_rank(self.K, self.norm_GOJ)
        self.Phi = ref_null(self.K, self.norm_GOJ)
        im_G_OJ = ref_orth(self.G_OJ)
        both = np.hstack([im_G_OJ, self.Xi])
        #: dim(Im G_OJ ∩ Im Xi) = dim U + dim V - dim(U + V)
        self.overlap = im_G_OJ.shape[1] + self.Xi.shape[1] - ref_rank(both, 1.0)

    @property
    def a_tilde(self) -> int:
        return self.safc.shape[1]

    @property
    def p(self) -> int:
        return self.Xi.shape[1]


def assert_same_span(X: np.ndarray, Y: np.ndarray, what: str, tol: float = SPAN_TOL) -> None:
    """Orthonormal column bases X, Y span the same space: equal dimension and projectors."""
    assert X.shape == Y.shape, f"{what}: shapes {X.shape} vs {Y.shape}"
    gap = float(np.linalg.norm(projector(X) - projector(Y), 2)) if X.size else 0.0
    assert gap <= tol, f"{what}: ||P_X - P_Y|| = {gap:.3e} > {tol:.0e}"


def assert_orthonormal_columns(X: np.ndarray, what: str, tol: float = RES_TOL) -> None:
    err = float(np.linalg.norm(X.T @ X - np.eye(X.shape[1]), 2)) if X.size else 0.0
    assert err <= tol, f"{what}: ||X^T X - I|| = {err:.3e} > {tol:.0e}"


def assert_small(A: np.ndarray, scale: float, what: str, tol: float = RES_TOL) -> None:
    value = float(np.linalg.norm(A, 2)) if A.size else 0.0
    bound = tol * max(1.0, scale)
    assert value <= bound, f"{what}: {value:.3e} > {bound:.3e}"


def decompose_strict(J: np.ndarray, G_O: np.ndarray) -> ClosureDecomposition:
    """decompose() with RankWarning turned into an error: random grasps are clear-cut (some are
    ill-conditioned, which is reported, not an error)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", RankWarning)
        warnings.simplefilter("ignore", ConditioningWarning)
        return decompose(J, G_O)


# ---------------------------------------------------------------------- identity checks
# Each check takes (decomposition, reference) and asserts one group of identities; the property
# test below runs every check over random grasps, the Pinocchio test over a few fixed grasps.
def check_admissible_motions(dec: ClosureDecomposition, ref: Reference) -> None:
    """Eq. (4): A_O E_P^T = 0, orthonormal rows, a = M + D - rank A_O; E_P_canonical same span."""
    assert dec.E_P.shape == (ref.a, ref.M + ref.D)
    assert_small(ref.A_O @ dec.E_P.T, _norm(ref.A_O), "A_O E_P^T")
    assert_orthonormal_columns(dec.E_P.T, "E_P^T")
    assert_same_span(dec.E_P.T, ref.ker_A_O, "E_P vs ker A_O")
    assert dec.E_P_canonical.shape == dec.E_P.shape
    assert_same_span(dec.E_P.T, ref_orth(dec.E_P_canonical.T), "E_P vs E_P_canonical")
    assert dec.dims["a"] == ref.a
    assert dec.dims["a"] == dec.dims["dim_ker_J"] + dec.dims["a_tilde"]  # eq. (16)


def check_orthogonality(dec: ClosureDecomposition, ref: Reference) -> None:
    """Eqs. (27)-(28): ||E~_P2 Xi|| <= 1e-10 and rank [Xi, E~_P2^T] = D."""
    assert dec.orthogonality_residual <= 1e-10
    assert_small(dec.E_P2_tilde @ dec.Xi, 1.0, "E~_P2 Xi")
    assert ref_rank(np.hstack([dec.Xi, dec.E_P2_tilde.T])) == ref.D
    assert dec.rank_Xi_E_P2 == ref.D
    assert dec.dims["a_tilde"] + dec.dims["p"] == ref.D


def check_joint_motions(dec: ClosureDecomposition, ref: Reference) -> None:
    """Before (41): E~_P1^T = G_OJ^T E~_P2^T, G_OJ = G_O (J^T)^+ (numpy pinv)."""
    assert_small(dec.J_T_pinv - ref.J_T_pinv, _norm(ref.J_T_pinv), "(J^T)^+ vs numpy pinv")
    assert_small(dec.G_OJ - ref.G_OJ, ref.norm_GOJ, "G_OJ vs G_O pinv(J^T)")
    assert_small(dec.E_P1_tilde.T - ref.G_OJ.T @ dec.E_P2_tilde.T, ref.norm_GOJ,
                 "E~_P1^T - G_OJ^T E~_P2^T")
    assert_small(dec.E_P2_G_OJ - dec.E_P1_tilde, ref.norm_GOJ, "E_P2_G_OJ property")
    # J E~_P1^T = G_O^T E~_P2^T: the joint motions produce the SAFC motions.
    assert_small(dec.J @ dec.E_P1_tilde.T - dec.G_O.T @ dec.E_P2_tilde.T,
                 ref.norm_J * ref.norm_GOJ + ref.norm_G, "J E~_P1^T - G_O^T E~_P2^T")


def check_safc(dec: ClosureDecomposition, ref: Reference) -> None:
    """SAFC = {v : G_O^T v in Im J} = null((I - J J^+) G_O^T); E~_P2 orthonormal rows."""
    assert_orthonormal_columns(dec.E_P2_tilde.T, "E~_P2^T")
    assert_same_span(dec.E_P2_tilde.T, ref.safc, "SAFC")
    assert dec.dims["a_tilde"] == ref.a_tilde


def check_spfc(dec: ClosureDecomposition, ref: Reference) -> None:
    """Eq. (8): Xi spans G_O (I - (J^T)^+ J^T), orthonormal columns."""
    assert_orthonormal_columns(dec.Xi, "Xi")
    assert_same_span(dec.Xi, ref.Xi, "Xi")
    assert dec.dims["p"] == ref.p


def check_null_spaces(dec: ClosureDecomposition, ref: Reference) -> None:
    """ker J^T, ker G_O, ker G_O^T, E_P11 = ker J, hyperstatic forces: residual and dimension."""
    J, G_O = dec.J, dec.G_O
    cases = [
        ("ker J^T", dec.ker_J_T, J.T, ref.norm_J, ref.Ld - ref.rank_J, ref.ker_J_T),
        ("ker G_O", dec.ker_G_O, G_O, ref.norm_G, ref.Ld - ref.rank_G_O, ref.ker_G_O),
        ("ker G_O^T", dec.ker_G_O_T, G_O.T, ref.norm_G, ref.D - ref.rank_G_O, ref.ker_G_O_T),
        ("E_P11^T = ker J", dec.E_P11.T, J, ref.norm_J, ref.M - ref.rank_J, ref.ker_J),
    ]
    for what, basis, A, scale, dim, expected in cases:
        assert basis.shape[1] == dim, f"{what}: dimension {basis.shape[1]} != {dim}"
        assert_small(A @ basis, scale, what)
        assert_orthonormal_columns(basis, what)
        assert_same_span(basis, expected, what)
    H = dec.hyperstatic_forces
    assert_small(J.T @ H, ref.norm_J, "J^T (hyperstatic forces)")
    assert_small(G_O @ H, ref.norm_G, "G_O (hyperstatic forces)")
    assert_orthonormal_columns(H, "hyperstatic forces")
    assert_same_span(H, ref.hyperstatic, "ker J^T ∩ ker G_O")
    assert dec.dims["rank_J"] == ref.rank_J and dec.dims["rank_G_O"] == ref.rank_G_O


def check_internal_forces(dec: ClosureDecomposition, ref: Reference) -> None:
    """Eq. (33): Lambda ⊂ Im J^T ∩ ker G_OJ, Lambda ⊂ Lambda_ext ⊂ Im J^T ∩ ker E~_P2 G_OJ.

    Dimensions: G_OJ's rows lie in Im J^T, so b = rank J - rank G_OJ and b' = rank J - rank K;
    b' - b = dim(Im G_OJ ∩ Im Xi) (computed from a rank of stacked ranges).
    """
    Lam, Ext = dec.Lambda, dec.Lambda_ext
    P_row = projector(ref.im_J_T)
    for what, basis in (("Lambda", Lam), ("Lambda_ext", Ext)):
        assert_orthonormal_columns(basis, what)
        assert_small(P_row @ basis - basis, 1.0, f"{what} ⊂ Im J^T")
    assert_small(ref.G_OJ @ Lam, ref.norm_GOJ, "G_OJ Lambda")
    assert_small(projector(Ext) @ Lam - Lam, 1.0, "Lambda ⊂ Lambda_ext")
    assert_small(dec.E_P2_tilde @ ref.G_OJ @ Ext, ref.norm_GOJ, "E~_P2 G_OJ Lambda_ext")
    assert Lam.shape[1] == ref.rank_J - ref.rank_G_OJ
    assert Ext.shape[1] == ref.rank_J - ref.rank_K
    assert Ext.shape[1] - Lam.shape[1] == ref.overlap
    assert dec.dims["b"] == Lam.shape[1] and dec.dims["b_ext"] == Ext.shape[1]


def check_phi(dec: ClosureDecomposition, ref: Reference) -> None:
    """Eq. (31): Phi spans ker(E~_P2 G_OJ); it has M - a~ + dim ker G_O^T columns."""
    assert_orthonormal_columns(dec.Phi, "Phi")
    assert_small(dec.E_P2_G_OJ @ dec.Phi, ref.norm_GOJ, "E~_P2 G_OJ Phi")
    assert_same_span(dec.Phi, ref.Phi, "Phi")
    assert dec.Phi.shape[1] == ref.M - ref.a_tilde + ref.ker_G_O_T.shape[1]
    assert dec.dims["rank_E_P2_G_OJ"] == ref.rank_K


def check_classes(dec: ClosureDecomposition, ref: Reference) -> None:
    """Grasp classes from the reference dimensions; failed_assumptions as specified."""
    expected = {
        "redundant": ref.rank_J < ref.M,
        "indeterminate": ref.rank_G_O < ref.D,
        "hyperstatic": ref.hyperstatic.shape[1] > 0,
        "hybrid": ref.a_tilde > 0 and ref.p > 0,
        "purely_active": ref.p == 0,
        "purely_passive": ref.a_tilde == 0,
    }
    assert dec.classes.to_dict() == expected
    fails = ref.rank_K < ref.a_tilde or ref.ker_G_O_T.shape[1] > 0
    assert bool(dec.failed_assumptions) == fails, dec.failed_assumptions
    # Each failed assumption is reported with its numbers (both fail together, see below).
    indeterminate = ref.ker_G_O_T.shape[1]
    if indeterminate:
        rank_fails, kernel_fails = dec.failed_assumptions
        assert f"rank {ref.rank_K} < a~ = {ref.a_tilde}" in rank_fails
        assert f"ker G_O^T has dimension {indeterminate}" in kernel_fails
        assert f"Phi has {ref.Phi.shape[1]} columns instead of M - a~ = {ref.M - ref.a_tilde}" \
            in kernel_fails


IDENTITY_CHECKS = (
    check_admissible_motions,
    check_orthogonality,
    check_joint_motions,
    check_safc,
    check_spfc,
    check_null_spaces,
    check_internal_forces,
    check_phi,
    check_classes,
)


@pytest.mark.parametrize("check", IDENTITY_CHECKS, ids=lambda c: c.__name__)
@PROPERTY_SETTINGS
@given(grasp=random_grasps())
def test_identities_on_random_grasps(check, grasp):
    check(decompose_strict(grasp.J, grasp.G_O), Reference(grasp.J, grasp.G_O))


def _condition(A: np.ndarray, scale: float | None = None) -> float | None:
    """sigma_max / sigma_min over the singular values above the decomposition's threshold
    (rtol times ``scale``, default sigma_max), from numpy's SVD (the reference)."""
    s = np.linalg.svd(A, compute_uv=False)
    scale = (s[0] if s.size else 0.0) if scale is None else scale
    kept = s[s > DEFAULT_RTOL * scale] if scale > 0 else s[:0]
    return float(kept[0] / kept[-1]) if kept.size else None


@PROPERTY_SETTINGS
@given(grasp=random_grasps())
def test_condition_numbers_match_numpy(grasp):
    dec = decompose_strict(grasp.J, grasp.G_O)
    expected = {"J": _condition(grasp.J), "G_O": _condition(grasp.G_O),
                # its rank is decided relative to ||G_OJ||_F (see ClosureDecomposition)
                "E~_P2 G_OJ": _condition(dec.E_P1_tilde, np.linalg.norm(dec.G_OJ))}
    for name, value in dec.condition_numbers.items():
        if expected[name] is None:
            assert value is None, name
        else:
            assert value == pytest.approx(expected[name], rel=1e-8), name


def test_an_ill_conditioned_grasp_warns_with_its_condition_number():
    """The paper's J with its smallest singular value set to 1e-5 of the largest."""
    grasp = load_problem("paper")
    s = grasp.initial_state()
    J = s.J.copy()
    U, sv, Vt = np.linalg.svd(J, full_matrices=False)
    sv[-1] = sv[0] * 1e-5  # the same subspaces, sigma_min / sigma_max = 1e-5
    with pytest.warns(ConditioningWarning, match=r"^J is ill-conditioned: condition number "
                                                 r"1e\+05 > 10000"):
        dec = decompose((U * sv) @ Vt, s.G_O)
    assert dec.condition_numbers["J"] == pytest.approx(1e5, rel=1e-9)
    assert dec.to_dict()["condition_numbers"]["J"] == dec.condition_numbers["J"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert decompose(s.J, s.G_O).condition_numbers["J"] < 1e4  # the paper's grasp: quiet


# Grasps built through hybrid_grasp (Pinocchio, URDF written from the random chain at q = 0).
PINOCCHIO_GRASPS = [
    # kind, D, finger sizes, contact links, seed
    ("generic", 3, (2, 3), ((0, 1), None, (1, 2), (1, 0), (1, 0)), 1),
    ("pivot", 3, (2, 3), ((0, 1), (1, 2), None), 2),
    ("generic", 6, (3, 4), ((0, 2), (1, 3), (1, 1), None), 3),
    ("redundant", 6, (3, 2, 5), ((0, 2), (1, 1)), 4),
]


@pytest.mark.parametrize("kind, D, sizes, links, seed", PINOCCHIO_GRASPS)
def test_identities_on_pinocchio_grasps(tmp_path, kind, D, sizes, links, seed):
    grasp = build_grasp(kind, D, sizes, links, seed)
    J, G_O = pinocchio_kinematics(grasp, tmp_path)
    # Pinocchio's LOCAL_WORLD_ALIGNED Jacobians agree with the analytic axis x (p - o) columns.
    np.testing.assert_allclose(J, grasp.J, rtol=0, atol=1e-12)
    np.testing.assert_allclose(G_O, grasp.G_O, rtol=0, atol=1e-12)
    dec, ref = decompose_strict(J, G_O), Reference(J, G_O)
    for check in IDENTITY_CHECKS:
        check(dec, ref)


@PROPERTY_SETTINGS
@given(grasp=random_grasps())
def test_failed_assumptions_exactly_for_indeterminate_grasps(grasp):
    """rank E~_P2 G_OJ < a~ iff ker G_O^T != 0 (in exact arithmetic).

    ker G_O^T ⊂ SAFC and, for v in the SAFC, G_OJ^T v = J^+ G_O^T v vanishes iff G_O^T v = 0 (J^+
    is injective on Im J). So rank E~_P2 G_OJ = a~ - dim ker G_O^T, and the two conditions of
    ``failed_assumptions`` coincide.
    """
    ref = Reference(grasp.J, grasp.G_O)
    dec = decompose_strict(grasp.J, grasp.G_O)
    indeterminate = ref.ker_G_O_T.shape[1] > 0
    assert ref.rank_K == ref.a_tilde - ref.ker_G_O_T.shape[1]
    assert bool(dec.failed_assumptions) == indeterminate


# ---------------------------------------------------------------------- engineered classes
@PROPERTY_SETTINGS
@given(grasp=random_grasps())
def test_engineered_grasps_have_their_classes(grasp):
    classes = decompose_strict(grasp.J, grasp.G_O).classes.to_dict()
    for name, value in grasp.guaranteed.items():
        assert classes[name] == value, (grasp.kind, name, classes)


@PROPERTY_SETTINGS
@given(grasp=random_grasps(kinds=("indeterminate",)))
def test_indeterminate_grasp_rank(grasp):
    """All contacts at one point (planar): rank G_O = 2; on one line (spatial): 5 (3 if L = 1)."""
    dec = decompose_strict(grasp.J, grasp.G_O)
    if grasp.D == 3:
        expected = 2
    else:
        expected = 3 if grasp.L == 1 else 5
    assert dec.dims["rank_G_O"] == expected
    assert dec.dims["dim_ker_G_O_T"] == grasp.D - expected
    assert dec.failed_assumptions


@PROPERTY_SETTINGS
@given(grasp=random_grasps(kinds=("pivot",)))
def test_pivot_grasp_safc_is_rotation_about_palm_point(grasp):
    """Fingertips of full-rank fingers + one palm contact at c: the object can only turn about c.

    SAFC = {(v, w) : v + w x (c - p_O) = 0}: basis (r_y, -r_x, 1) planar, [[r x]; I] spatial,
    r = c - p_O. SPFC = the wrenches of a force at c: {(f, r x f)}.
    """
    dec = decompose_strict(grasp.J, grasp.G_O)
    c = grasp.contact_points[grasp.contact_links.index(None)]
    r = c - grasp.object_origin
    if grasp.D == 3:
        safc = np.array([[r[1]], [-r[0]], [1.0]])
        spfc = np.array([[1.0, 0.0], [0.0, 1.0], [-r[1], r[0]]])
    else:
        safc = np.vstack([_skew(r), np.eye(3)])
        spfc = np.vstack([np.eye(3), _skew(r)])
    assert_same_span(dec.E_P2_tilde.T, scipy.linalg.orth(safc), "pivot SAFC")
    assert_same_span(dec.Xi, scipy.linalg.orth(spfc), "pivot SPFC")
    assert dec.dims["p"] == grasp.d and dec.dims["a_tilde"] == grasp.D - grasp.d


@PROPERTY_SETTINGS
@given(grasp=random_grasps(kinds=("active", "power")))
def test_purely_active_and_power_grasps(grasp):
    """Active: J full row rank -> SAFC = R^D, no Xi. Power (palm fixes the object): the reverse."""
    dec = decompose_strict(grasp.J, grasp.G_O)
    full, none = np.eye(grasp.D), np.zeros((grasp.D, 0))
    if grasp.kind == "active":
        assert_same_span(dec.E_P2_tilde.T, full, "SAFC")
        assert_same_span(dec.Xi, none, "Xi")
        assert dec.Lambda_ext.shape[1] == dec.dims["rank_J"] - dec.dims["rank_E_P2_G_OJ"]
    else:
        assert_same_span(dec.E_P2_tilde.T, none, "SAFC")
        assert_same_span(dec.Xi, full, "Xi")
        # no SAFC: every torque direction in Im J^T is an (extended) internal force
        assert dec.Lambda_ext.shape[1] == dec.dims["rank_J"]


def _skew(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


# ---------------------------------------------------------------------- invariance
def _assert_transformed(dec, dec2, S_joint, S_force, S_object):
    """dec2 is dec after x -> S_joint x (joints), f -> S_force f (forces), v -> S_object v (object).

    Every basis' projector must transform as P -> S P S^T; the maps G_OJ (object <- joint),
    (J^T)^+ (force <- joint) and E~_P1^T E~_P2 (joint <- object, basis-independent) as
    X -> S_out X S_in^T.
    """
    M, D = S_joint.shape[0], S_object.shape[0]
    S_EP = np.block([[S_joint, np.zeros((M, D))], [np.zeros((D, M)), S_object]])
    bases = [
        ("E_P^T", dec.E_P.T, dec2.E_P.T, S_EP),
        ("E_P11^T", dec.E_P11.T, dec2.E_P11.T, S_joint),
        ("E~_P2^T", dec.E_P2_tilde.T, dec2.E_P2_tilde.T, S_object),
        ("Xi", dec.Xi, dec2.Xi, S_object),
        ("ker G_O^T", dec.ker_G_O_T, dec2.ker_G_O_T, S_object),
        ("ker J^T", dec.ker_J_T, dec2.ker_J_T, S_force),
        ("ker G_O", dec.ker_G_O, dec2.ker_G_O, S_force),
        ("hyperstatic", dec.hyperstatic_forces, dec2.hyperstatic_forces, S_force),
        ("Lambda", dec.Lambda, dec2.Lambda, S_joint),
        ("Lambda_ext", dec.Lambda_ext, dec2.Lambda_ext, S_joint),
        ("Phi", dec.Phi, dec2.Phi, S_joint),
    ]
    for what, X, X2, S in bases:
        assert X.shape == X2.shape, what
        gap = float(np.linalg.norm(S @ projector(X) @ S.T - projector(X2), 2)) if X.size else 0.0
        assert gap <= SPAN_TOL, f"{what}: {gap:.3e}"
    scale = max(1.0, _norm(dec.G_OJ), _norm(dec.J_T_pinv))
    maps = [
        ("G_OJ", dec.G_OJ, dec2.G_OJ, S_object, S_joint),
        ("(J^T)^+", dec.J_T_pinv, dec2.J_T_pinv, S_force, S_joint),
        ("E~_P1^T E~_P2", dec.E_P1_tilde.T @ dec.E_P2_tilde, dec2.E_P1_tilde.T @ dec2.E_P2_tilde,
         S_joint, S_object),
    ]
    for what, X, X2, S_out, S_in in maps:
        assert_small(S_out @ X @ S_in.T - X2, scale, what)
    assert dec.dims == dec2.dims
    assert dec.classes == dec2.classes
    assert len(dec.failed_assumptions) == len(dec2.failed_assumptions)


@PROPERTY_SETTINGS
@given(grasp=random_grasps(), data=st.data())
def test_invariance_under_contact_reordering(grasp, data):
    order = data.draw(st.permutations(range(grasp.L)))
    rows = [c * grasp.d + k for c in order for k in range(grasp.d)]
    Pi = np.eye(grasp.Ld)[rows]  # f' = Pi f
    dec = decompose_strict(grasp.J, grasp.G_O)
    dec2 = decompose_strict(grasp.J[rows], grasp.G_O[:, rows])
    _assert_transformed(dec, dec2, np.eye(grasp.M), Pi, np.eye(grasp.D))


@PROPERTY_SETTINGS
@given(grasp=random_grasps(), data=st.data())
def test_invariance_under_joint_reordering(grasp, data):
    order = list(data.draw(st.permutations(range(grasp.M))))
    S_joint = np.eye(grasp.M)[order]  # J' = J[:, order], x' = x[order]
    dec = decompose_strict(grasp.J, grasp.G_O)
    dec2 = decompose_strict(grasp.J[:, order], grasp.G_O)
    _assert_transformed(dec, dec2, S_joint, np.eye(grasp.Ld), np.eye(grasp.D))


@PROPERTY_SETTINGS
@given(grasp=random_grasps(), data=st.data())
def test_invariance_under_change_of_world_frame(grasp, data):
    """World p -> R p + t: J -> B J, G_O -> T G_O B^T (B = blockdiag(R), T = wrench transform)."""
    R = data.draw(rotations(grasp.D))
    t = data.draw(st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3))
    t = np.array(t) if grasp.D == 6 else np.array([t[0], t[1], 0.0])
    d = grasp.d
    B = np.kron(np.eye(grasp.L), R[:d, :d])
    T = wrench_transform(R, grasp.D)
    J2, G2 = B @ grasp.J, T @ grasp.G_O @ B.T
    # The matrix transformation is the grasp rebuilt in the new frame (translation drops out).
    moved = grasp.transformed(R, t)
    np.testing.assert_allclose(moved.J, J2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(moved.G_O, G2, rtol=0, atol=1e-12)
    dec = decompose_strict(grasp.J, grasp.G_O)
    dec2 = decompose_strict(J2, G2)
    _assert_transformed(dec, dec2, np.eye(grasp.M), B, T)


# ---------------------------------------------------------------------- the paper's grasp
LINK = 0.1  # [m], every link of the Sec. VIII hand
Q0 = np.radians([135.0, -90.0, 71.22773259516757, 105.72298684267436])


def _direction(angle):
    return np.array([np.cos(angle), np.sin(angle), 0.0])


def paper_geometry():
    """Joint positions and contact points of Sec. VIII from the link lengths and q0, by hand.

    Finger 1 (root at Sigma_O = origin): link 1 at 135 deg, link 2 at 45 deg; C11 at 0.025 m on
    link 1, C12 at 0.075 m on link 2. Finger 2 (root at (0.15, 0)): C21 at its tip.
    """
    o1 = np.zeros(3)
    o2 = o1 + LINK * _direction(Q0[0])
    o3 = np.array([0.15, 0.0, 0.0])
    o4 = o3 + LINK * _direction(Q0[2])
    c11 = o1 + 0.025 * _direction(Q0[0])
    c12 = o2 + 0.075 * _direction(Q0[0] + Q0[1])
    c21 = o4 + LINK * _direction(Q0[2] + Q0[3])
    joints = np.array([o1, o2, o3, o4])
    upstream = {0: (0,), 1: (0, 1), 2: (2, 3)}  # contact -> moving joints
    return joints, np.array([c11, c12, c21]), upstream


def _z_cross(p):
    return np.array([-p[1], p[0]])


def paper_jacobian():
    joints, points, upstream = paper_geometry()
    J = np.zeros((6, 4))
    for c, p in enumerate(points):
        for k in upstream[c]:
            J[2 * c : 2 * c + 2, k] = _z_cross(p - joints[k])
    return J


@pytest.fixture(scope="module")
def paper():
    kin = load_problem("paper").initial_state()
    return kin, decompose_strict(kin.J, kin.G_O)


def paper_rotation_joint_motion():
    """q' accompanying the object's rotation about Sigma_O at unit rate, derived by hand.

    Finger 1 moves with the object: joint 1 (at Sigma_O) turns at the object's rate, joint 2 is
    still. Finger 2's tip follows C21's velocity z x p21 through its invertible 2x2 Jacobian.
    """
    _, points, _ = paper_geometry()
    J = paper_jacobian()
    q2 = np.linalg.solve(J[4:6, 2:4], _z_cross(points[2]))
    return np.concatenate([[1.0, 0.0], q2])


def test_paper_grasp_matrices_match_the_hand_geometry(paper):
    kin, _ = paper
    _, points, _ = paper_geometry()
    np.testing.assert_allclose(kin.points, points, rtol=0, atol=1e-12)
    np.testing.assert_allclose(kin.J, paper_jacobian(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(kin.G_O, grasp_matrix(points, np.zeros(3), 3), rtol=0, atol=1e-12)


def test_paper_grasp_dimensions(paper):
    _, dec = paper
    dims = dec.dims
    expected = {"M": 4, "Ld": 6, "D": 3, "rank_J": 4, "rank_G_O": 3, "a": 1, "a_tilde": 1, "p": 2,
                "b": 1, "b_ext": 3, "dim_ker_J": 0, "dim_ker_G_O_T": 0, "dim_hyperstatic": 0}
    assert {k: dims[k] for k in expected} == expected
    assert dec.orthogonality_residual < 1e-14
    assert dec.rank_Xi_E_P2 == 3
    assert dec.failed_assumptions == ()
    c = dec.classes
    assert c.hybrid and not (c.redundant or c.indeterminate or c.hyperstatic)


def test_paper_safc_is_rotation_about_sigma_O(paper):
    """(q', v_O) = (q_rot, (0, 0, 1)) solves A_O (q', v_O) = 0; rank A_O = 6 = M + D - 1, so it is
    the only admissible motion: SAFC = span{(0, 0, 1)} and E~_P1 = ±q_rot^T."""
    kin, dec = paper
    q_rot = paper_rotation_joint_motion()
    motion = np.concatenate([q_rot, [0.0, 0.0, 1.0]])
    assert np.linalg.norm(kin.A_O @ motion) < 1e-15
    assert np.linalg.matrix_rank(kin.A_O) == 6
    e3 = np.array([[0.0], [0.0], [1.0]])
    assert_same_span(dec.E_P2_tilde.T, e3, "SAFC", tol=1e-12)
    assert_same_span(dec.E_P.T, (motion / np.linalg.norm(motion))[:, None], "E_P", tol=1e-12)
    sign = dec.E_P2_tilde[0, 2]
    np.testing.assert_allclose(dec.E_P1_tilde[0], sign * q_rot, rtol=0, atol=1e-12)


def test_paper_spfc_is_the_force_plane(paper):
    """Joint 1 sits at Sigma_O, so the moment about Sigma_O of finger 1's forces is tau_1;
    finger 2's 2x2 Jacobian is invertible, so a force in ker J^T vanishes at C21. Hence every
    wrench of Xi has zero moment, and with p = D - a~ = 2, Xi = {(f_x, f_y, 0)}."""
    kin, dec = paper
    np.testing.assert_allclose(kin.G_O[2, :4], kin.J[:4, 0], rtol=0, atol=1e-15)
    assert abs(np.linalg.det(kin.J[4:6, 2:4])) > 1e-3
    np.testing.assert_allclose(dec.ker_J_T[4:6], 0.0, rtol=0, atol=1e-12)
    assert_same_span(dec.Xi, np.eye(3)[:, :2], "Xi", tol=1e-12)


def test_paper_internal_force_spaces(paper):
    """J has full column rank, so Im J^T = R^4 and Lambda_ext = ker(E~_P2 G_OJ) = Phi.

    G_OJ^T e3 = J^+ G_O^T e3 = J^+ J q_rot = q_rot (the moment row of G_O is J q_rot, the contact
    velocities of the rotation), so Lambda_ext is the orthogonal complement of q_rot, which is the
    complement of Im (E~_P2 G_OJ)^T. Lambda = ker G_OJ (rank G_OJ = 3, so b = 1).
    """
    kin, dec = paper
    q_rot = paper_rotation_joint_motion()
    np.testing.assert_allclose(kin.G_O[2], kin.J @ q_rot, rtol=0, atol=1e-15)
    complement = np.eye(4) - np.outer(q_rot, q_rot) / (q_rot @ q_rot)
    np.testing.assert_allclose(projector(dec.Lambda_ext), complement, rtol=0, atol=1e-12)
    assert_same_span(dec.Lambda_ext, scipy.linalg.null_space(dec.E_P2_G_OJ), "Lambda_ext", 1e-12)
    assert_same_span(dec.Phi, dec.Lambda_ext, "Phi", tol=1e-12)
    G_OJ = kin.G_O @ np.linalg.pinv(kin.J.T)
    np.testing.assert_allclose(dec.G_OJ, G_OJ, rtol=0, atol=1e-12)
    assert_same_span(dec.Lambda, scipy.linalg.null_space(G_OJ), "Lambda", tol=1e-12)


def test_paper_report(paper):
    _, dec = paper
    text = dec.summary()
    for fragment in ("planar", "hybrid active/passive", "rank J = 4", "rank G_O = 3", "a = 1",
                     "a~ = 1", "SPFC (Xi, 2 directions)", "b = 1", "b' = 3"):
        assert fragment in text, fragment
    data = json.loads(json.dumps(dec.to_dict(), allow_nan=False))
    assert data["dims"] == dec.dims
    assert data["classes"]["hybrid"] is True
    np.testing.assert_allclose(np.array(data["Xi"]), dec.Xi, rtol=0, atol=0)


# ---------------------------------------------------------------------- reports and containers
@settings(max_examples=15, derandomize=True, deadline=None, database=None)
@given(grasp=random_grasps())
def test_reports_are_json_and_mention_the_dims(grasp):
    dec = decompose_strict(grasp.J, grasp.G_O)
    data = json.loads(json.dumps(dec.to_dict(), allow_nan=False))
    assert data["dims"] == dec.dims
    assert len(data["rank_decisions"]) == len(dec.rank_decisions)
    assert np.array(data["E_P2_tilde"]).reshape(-1, grasp.D).shape[0] == dec.dims["a_tilde"]
    d = dec.dims
    text = dec.summary()
    for fragment in (f"rank J = {d['rank_J']}", f"a = {d['a']}", f"a~ = {d['a_tilde']}",
                     f"SPFC (Xi, {d['p']} directions)", f"b = {d['b']}", f"b' = {d['b_ext']}",
                     f"D = {d['D']}", f"M = {d['M']}"):
        assert fragment in text, fragment


def test_stored_arrays_are_read_only_copies():
    grasp = build_grasp("generic", 3, (2, 2), ((0, 1), (1, 1), None), seed=7)
    J, G_O = grasp.J, grasp.G_O
    dec = decompose_strict(J, G_O)
    J[0, 0] += 1.0
    G_O[0, 0] += 1.0
    np.testing.assert_array_equal(dec.J, grasp.J)
    np.testing.assert_array_equal(dec.G_O, grasp.G_O)
    for name in ("J", "G_O", "G_OJ", "E_P", "E_P2_tilde", "Xi", "Lambda_ext", "Phi"):
        with pytest.raises(ValueError):
            getattr(dec, name)[...] = 0.0


def test_lambda_basis_choices():
    grasp = build_grasp("pivot", 3, (2, 3), ((0, 1), (1, 2), None), seed=5)
    dec = decompose_strict(grasp.J, grasp.G_O)
    assert dec.lambda_basis("ext") is dec.Lambda_ext
    assert dec.lambda_basis("paper") is dec.Lambda
    with pytest.raises(DecompositionError, match="'ext' or 'paper'"):
        dec.lambda_basis("both")


def test_rank_thresholds_follow_rtol():
    """Each decision's threshold is rtol times the norm of the matrix it belongs to."""
    grasp = build_grasp("generic", 6, (3, 3), ((0, 2), (1, 2), None), seed=11)
    for rtol in (DEFAULT_RTOL, 1e-6):
        dec = decompose(grasp.J, grasp.G_O, rtol=rtol)
        by_name = {r.name: r for r in dec.rank_decisions}
        assert dec.rtol == rtol
        assert by_name["J"].threshold == pytest.approx(rtol * _norm(grasp.J), rel=1e-12)
        assert by_name["G_O"].threshold == pytest.approx(rtol * _norm(grasp.G_O), rel=1e-12)
        # decisions on products are relative to the Frobenius norm of their parent matrix
        passive = by_name["G_O (ker J^T)"]
        assert passive.threshold == pytest.approx(rtol * np.linalg.norm(grasp.G_O), rel=1e-12)


# ---------------------------------------------------------------------- degenerate input
_J_OK = np.ones((4, 2))
_G_OK = np.ones((3, 4))
_NAN_J = _J_OK.copy()
_NAN_J[1, 1] = np.nan
_INF_G = _G_OK.copy()
_INF_G[2, 3] = np.inf

DEGENERATE_INPUTS = [
    # id, J, G_O, message fragment
    ("empty contact set", np.zeros((0, 2)), np.zeros((3, 0)), "empty"),
    ("empty lists", [], np.zeros((6, 0)), "empty"),
    ("NaN in J", _NAN_J, _G_OK, "non-finite entry at (1, 1)"),
    ("inf in G_O", _J_OK, _INF_G, "non-finite entry at (2, 3)"),
    ("rows of J != columns of G_O", np.ones((6, 2)), _G_OK, "6 rows but G_O has 4 columns"),
    ("D = 4", _J_OK, np.ones((4, 4)), "D = 3 (planar) or 6 (spatial)"),
    ("D = 2", _J_OK, np.ones((2, 4)), "D = 3 (planar) or 6 (spatial)"),
    ("Ld not a multiple of d = 2", np.ones((5, 2)), np.ones((3, 5)), "not a multiple of d = 2"),
    ("Ld not a multiple of d = 3", _J_OK, np.ones((6, 4)), "not a multiple of d = 3"),
    ("J without joints", np.zeros((4, 0)), _G_OK, "no joints"),
    ("J is 3-D", np.ones((4, 2, 1)), _G_OK, "must be matrices"),
]


@pytest.mark.parametrize("J, G_O, fragment", [c[1:] for c in DEGENERATE_INPUTS],
                         ids=[c[0] for c in DEGENERATE_INPUTS])
def test_degenerate_input_raises_shape_error(J, G_O, fragment):
    with pytest.raises(ShapeError, match=fragment.replace("(", r"\(").replace(")", r"\)")) as info:
        decompose(J, G_O)
    assert isinstance(info.value, HybridGraspError)


# ---------------------------------------------------------------------- near-singular input
def _matrix_with_singular_values(values, rows, cols, seed):
    rng = np.random.default_rng(seed)
    U = np.linalg.qr(rng.normal(size=(rows, rows)))[0]
    V = np.linalg.qr(rng.normal(size=(cols, cols)))[0]
    S = np.zeros((rows, cols))
    S[: len(values), : len(values)] = np.diag(values)
    return U @ S @ V.T


def _stretched_finger_jacobian():
    """A 2-link planar finger 1e-9 rad from straight, contact at its tip (links of 1 m)."""
    q2 = 1e-9
    tip = np.array([1.0 + np.cos(q2), np.sin(q2), 0.0])
    return np.column_stack([_z_cross(tip), _z_cross(tip - np.array([1.0, 0.0, 0.0]))])


NEAR_SINGULAR = [
    # id, J (4, 2) or (2, 2), expected rank of J
    ("kept within 100x of the threshold",
     _matrix_with_singular_values([1.0, 3e-9], 4, 2, seed=0), 2),
    ("dropped within 100x of the threshold",
     _matrix_with_singular_values([1.0, 5e-10], 4, 2, seed=1), 1),
    ("finger nearly stretched", _stretched_finger_jacobian(), 1),
]


@pytest.mark.parametrize(
    "J, rank", [c[1:] for c in NEAR_SINGULAR], ids=[c[0] for c in NEAR_SINGULAR]
)
def test_near_singular_jacobian_warns_with_its_rank_decision(J, rank):
    points = np.array([[0.3, 0.5, 0.0], [-0.4, 0.2, 0.0]])[: J.shape[0] // 2]
    G_O = grasp_matrix(points, np.array([0.1, -0.2, 0.0]), 3)
    s = np.linalg.svd(J, compute_uv=False)
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        dec = decompose(J, G_O)
    messages = [str(w.message) for w in record if issubclass(w.category, RankWarning)]
    about_J = [m for m in messages if m.startswith("rank decision for J is not clear-cut")]
    assert len(about_J) == 1, messages
    decision = {r.name: r for r in dec.rank_decisions}["J"]
    assert decision.rank == rank and dec.dims["rank_J"] == rank
    assert not decision.clear_cut and decision.margin < 100
    assert decision.threshold == pytest.approx(DEFAULT_RTOL * s[0], rel=1e-12)
    assert decision.smallest_kept == pytest.approx(s[rank - 1], rel=1e-6)
    assert decision.largest_dropped == pytest.approx(s[rank] if rank < s.size else 0.0, rel=1e-6)
    assert f"smallest kept {decision.smallest_kept:.3e}" in about_J[0]
    assert f"largest dropped {decision.largest_dropped:.3e}" in about_J[0]
    assert "NOT clear-cut: J" in dec.summary()
    with warnings.catch_warnings():
        warnings.simplefilter("error", RankWarning)
        decompose(J, G_O, warn=False)  # no warning when asked not to
