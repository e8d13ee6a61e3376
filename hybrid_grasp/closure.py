"""Closure analysis: the canonical decomposition of Sec. IV-VI, SAFC and SPFC, internal forces.

Given the hand Jacobian J (Ld x M) and the grasp matrix G_O (D x Ld) of
:mod:`hybrid_grasp.contacts`, :func:`decompose` returns every subspace the paper builds on:

* eq. (4):  E_P, orthonormal rows spanning ker A_O, A_O = [J, -G_O^T] (the admissible motions);
* eq. (15)-(18): its canonical split. E_P11 spans ker J (redundant finger motions);
  E~_P2^T spans the SAFC = {v_O : G_O^T v_O in Im J} (the object motions the constraint allows,
  including the indeterminate ones ker G_O^T); E~_P1 = E~_P2 G_OJ (eq. before (41)) are the
  least-norm joint motions that accompany them;
* eq. (8):  G_OJ = G_O (J^T)^+, and Xi, an orthonormal basis of
  Im G_O (I - (J^T)^+ J^T) = G_O ker J^T
  (the SPFC: wrenches held by the structure without any torque change);
* eq. (27)-(28): E~_P2 Xi = 0 and rank [Xi, E~_P2^T] = D. In fact SAFC = (Im Xi)^⊥, so a~ + p = D;
* eq. (31): Phi, a basis of ker(E~_P2 G_OJ);
* eq. (33): Lambda, a basis of Im J^T ∩ ker G_OJ (the paper's internal forces, b of them), and
  Lambda_ext, a basis of Im J^T ∩ ker(E~_P2 G_OJ)
  (b' >= b; b' - b = dim(Im G_OJ ∩ Im Xi)): the torque
  directions that change the contact forces without moving the object, including those that push
  against the passive structure. See the docs' notes on the paper (docs/paper-notes.md).

Bases are not unique; compare them through projectors (:func:`hybrid_grasp.subspaces.projector`).
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass

import numpy as np

from . import _core, validation
from .exceptions import ConditioningWarning, DecompositionError, RankWarning, ShapeError
from .subspaces import RankDecision, canonical_signs, intersect_with_null, svd_subspaces

#: Default relative tolerance of every rank decision (relative to the norm of J, G_O or G_OJ).
DEFAULT_RTOL = 1e-9
#: Where :func:`decompose` computes: ``"python"``, the readable reference (numpy and LAPACK), or
#: ``"compiled"``, the same rules in C++ (``cpp/closure_decomposition.cpp``, Eigen's SVD).
BACKENDS = ("python", "compiled")


#: J's and G_O's largest entries must lie within [1 / MAX_ENTRY, MAX_ENTRY] (or the matrix be 0):
#: then every product and pseudo-inverse the decomposition forms stays finite and its relative
#: rank decisions stay exact (beyond, e.g. G_O * 1e160, they would silently change).
MAX_ENTRY = 1e100
#: Condition numbers (of J on its range, G_O, E~_P2 G_OJ) above this draw a ConditioningWarning:
#: at 1e4 a 1e-4 relative error in a torque or a force becomes an error of the size of the
#: quantity itself.
CONDITION_WARNING = 1e4


def _identity(basis: np.ndarray) -> np.ndarray:
    return basis


def _frobenius(A: np.ndarray) -> float:
    """||A||_F."""
    flat = A.ravel()
    return math.sqrt(float(flat @ flat))


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class GraspClasses:
    """Grasp classes in the sense of Prattichizzo and Trinkle, and the hybrid character.

    Attributes:
        redundant: ker J != 0 (finger motions that do not move the object).
        indeterminate: ker G_O^T != 0 (object motions the contacts do not resist).
        hyperstatic: ker J^T ∩ ker G_O != 0 (contact forces not determined by torques and wrench).
        hybrid: a~ > 0 and p > 0 (both active and passive closure directions exist).
        purely_active: p = 0 (no wrench is held passively).
        purely_passive: a~ = 0 (the object cannot move at all: a power grasp).
    """

    redundant: bool
    indeterminate: bool
    hyperstatic: bool
    hybrid: bool
    purely_active: bool
    purely_passive: bool

    def to_dict(self) -> dict:
        return dict(self.__dict__)


class ClosureDecomposition:
    """The subspaces of a grasp at one configuration (see the module docstring for the maths).

    Row bases (orthonormal rows): ``E_P`` (a, M+D), ``E_P11`` (a-a~, M), ``E_P2_tilde`` (a~, D).
    ``E_P1_tilde`` (a~, M) = E~_P2 G_OJ (not orthonormal).
    Column bases (orthonormal columns): ``Xi`` (D, p), ``ker_J_T`` (Ld, Ld - rank J),
    ``ker_G_O`` (Ld, Ld - rank G_O), ``ker_G_O_T`` (D, D - rank G_O), ``hyperstatic_forces``
    (Ld, ·) = ker J^T ∩ ker G_O, ``Lambda`` (M, b), ``Lambda_ext`` (M, b'), ``Phi`` (M, ·).
    ``G_OJ`` (D, M) and ``J_T_pinv`` = (J^T)^+ (Ld, M).

    ``passive_force_map`` (Ld, D) = N (G_O N)^+ with N = ker J^T: the least-norm passive contact
    forces that produce a given wrench in Im Xi.

    Built by :func:`decompose`. The SVDs of J and of G_O ker J^T are made at construction; every
    other subspace is computed on first access and then kept (the object is immutable), so a
    controller that needs only the SAFC, Lambda_ext and the force map pays for nothing else.
    Built from the compiled core instead (:meth:`from_core`), every subspace is already there.
    """

    def __init__(self, J: np.ndarray, G_O: np.ndarray, rtol: float, canonical: bool):
        D = G_O.shape[0]
        sign = canonical_signs if canonical else _identity
        J_sub = svd_subspaces(J, "J", rtol)
        V_J, N_JT = J_sub.corange, J_sub.left_null  # Im J^T (M, r), ker J^T (Ld, Ld - r)
        J_T_pinv = (J_sub.range / J_sub.singular_values) @ V_J.T  # (J^T)^+ = U S^-1 V^T
        G_OJ = G_O @ J_T_pinv
        # Xi = range(G_O N_JT); its left null space is the SAFC (v_O with G_O^T v_O ⊥ ker J^T, i.e.
        # in Im J); its null space gives the hyperstatic forces ker J^T ∩ ker G_O. The scale of the
        # rank decision is ||G_O||_F (not the product's norm, so that a zero product has rank 0).
        norm_G = _frobenius(G_O)
        passive = svd_subspaces(G_O @ N_JT, "G_O (ker J^T)", rtol, norm_G)
        E_P2_tilde = sign(passive.left_null).T  # (a~, D)
        self._set(
            J=_readonly(J), G_O=_readonly(G_O), rtol=rtol, D=D, _sign=sign, _V_J=V_J,
            _J_singular_values=J_sub.singular_values,
            _N_JT=N_JT, _J_decision=J_sub.decision, _passive=passive,
            passive_force_map=_readonly(N_JT @ passive.pinv()),
            J_T_pinv=_readonly(J_T_pinv), G_OJ=_readonly(G_OJ),
            E_P11=_readonly(sign(J_sub.null).T),
            E_P2_tilde=_readonly(E_P2_tilde),
            E_P1_tilde=_readonly(E_P2_tilde @ G_OJ),
            dim_hyperstatic=passive.null.shape[1],
            _norm_G=norm_G,
            _norm_GOJ=_frobenius(G_OJ),  # the scale of G_OJ's rank decisions
        )

    @classmethod
    def from_core(cls, J: np.ndarray, G_O: np.ndarray, rtol: float, canonical: bool,
                  core: dict) -> ClosureDecomposition:
        """The decomposition whose subspaces the compiled core computed: ``core`` is the dict of
        ``_core.decompose(J, G_O, rtol, canonical)`` for the same J (Ld, M) and G_O (D, Ld)
        (world-aligned, as :func:`decompose` takes them). The core's arrays fill what the
        reference computes, on first access or at construction, so every derived quantity and
        report is the reference's own code. Use :func:`decompose` with ``backend="compiled"``,
        which checks the inputs first."""
        self = cls.__new__(cls)
        arrays = dict(core)
        decisions = tuple(RankDecision(*r) for r in arrays.pop("rank_decisions"))
        self._set(J=_readonly(J), G_O=_readonly(G_O), rtol=rtol, D=G_O.shape[0],
                  _sign=canonical_signs if canonical else _identity,
                  dim_hyperstatic=arrays["hyperstatic_forces"].shape[1],
                  rank_decisions=decisions, _K_rank=decisions[-1].rank,
                  _spectra=arrays.pop("spectra"), **arrays)
        return self

    def _set(self, **values) -> None:
        self.__dict__.update(values)

    def __setattr__(self, name, value):
        raise AttributeError(f"ClosureDecomposition is immutable (cannot set {name!r})")

    # ------------------------------------------------------------------ lazily computed subspaces
    @functools.cached_property
    def _G_O_subspaces(self):
        return svd_subspaces(self.G_O, "G_O", self.rtol)

    @functools.cached_property
    def _Lambda_pair(self):
        return intersect_with_null(self._V_J, self.G_OJ, "G_OJ (Im J^T)", self.rtol, self._norm_GOJ)

    @functools.cached_property
    def _K_on_image(self):
        """SVD of K V_J, K = E~_P2 G_OJ restricted to Im J^T (where its rows lie): gives both
        Lambda_ext = V_J ker(K V_J) and K^+ = V_J (K V_J)^+ from one decomposition."""
        return svd_subspaces(self.E_P1_tilde @ self._V_J, "E~_P2 G_OJ (Im J^T)", self.rtol,
                             self._norm_GOJ)

    @functools.cached_property
    def _K_rank(self) -> int:
        """rank E~_P2 G_OJ."""
        return self._K_on_image.rank

    @functools.cached_property
    def _spectra(self) -> dict[str, np.ndarray]:
        """The kept singular values of J, G_O and E~_P2 G_OJ (descending)."""
        return {"J": self._J_singular_values, "G_O": self._G_O_subspaces.singular_values,
                "E~_P2 G_OJ": self._K_on_image.singular_values}

    @functools.cached_property
    def _Lambda_ext_pair(self):
        sub = self._K_on_image
        return self._V_J @ sub.null, sub.decision

    @functools.cached_property
    def Xi(self) -> np.ndarray:
        """(D, p): the SPFC, an orthonormal basis of Im G_O (I - (J^T)^+ J^T) = G_O ker J^T."""
        return _readonly(self._sign(self._passive.range))

    @functools.cached_property
    def ker_J_T(self) -> np.ndarray:
        """(Ld, Ld - rank J): passive contact forces (no joint torque)."""
        return _readonly(self._sign(self._N_JT))

    @functools.cached_property
    def hyperstatic_forces(self) -> np.ndarray:
        """(Ld, dim_hyperstatic): ker J^T ∩ ker G_O, forces neither torques nor the object feel."""
        return _readonly(self._sign(self._N_JT @ self._passive.null))

    @functools.cached_property
    def ker_G_O(self) -> np.ndarray:
        """(Ld, Ld - rank G_O): all internal forces (eq. (49)'s Omega)."""
        return _readonly(self._sign(self._G_O_subspaces.null))

    @functools.cached_property
    def ker_G_O_T(self) -> np.ndarray:
        """(D, D - rank G_O): indeterminate object motions."""
        return _readonly(self._sign(self._G_O_subspaces.left_null))

    @functools.cached_property
    def Lambda(self) -> np.ndarray:
        """(M, b): Im J^T ∩ ker G_OJ, the paper's internal-force basis (eq. (33))."""
        return _readonly(self._sign(self._Lambda_pair[0]))

    @functools.cached_property
    def Lambda_ext(self) -> np.ndarray:
        """(M, b'): Im J^T ∩ ker(E~_P2 G_OJ), every internal force the torques can command."""
        return _readonly(self._sign(self._Lambda_ext_pair[0]))

    @functools.cached_property
    def Phi(self) -> np.ndarray:
        """(M, ·): ker(E~_P2 G_OJ) (eq. (31)) = ker J ⊕ Lambda_ext.

        The rows of E~_P2 G_OJ lie in Im J^T, so its kernel is ker J plus the part of Im J^T it
        annihilates, which is Lambda_ext; both bases are orthonormal and mutually orthogonal.
        """
        return _readonly(np.hstack([self.E_P11.T, self.Lambda_ext]))

    @functools.cached_property
    def E_P(self) -> np.ndarray:
        """(a, M + D): orthonormal rows spanning ker A_O (eq. (4)), from the canonical blocks."""
        blocks = self.E_P_canonical
        E_P = np.linalg.qr(blocks.T)[0].T if blocks.size else blocks
        return _readonly(self._sign(E_P.T).T)

    @functools.cached_property
    def rank_Xi_E_P2(self) -> int:
        """rank [Xi, E~_P2^T]: D when eq. (28) holds."""
        both = np.hstack([self.Xi, self.E_P2_tilde.T])
        return int(np.linalg.matrix_rank(both, tol=1e-8)) if both.size else 0

    @functools.cached_property
    def rank_decisions(self) -> tuple[RankDecision, ...]:
        """Every rank decision: J, G_O, G_O ker J^T, G_OJ and E~_P2 G_OJ on Im J^T (the ranks of
        Lambda and of Lambda_ext; the latter is also the rank of E~_P2 G_OJ)."""
        return (self._J_decision, self._G_O_subspaces.decision, self._passive.decision,
                self._Lambda_pair[1], self._Lambda_ext_pair[1])

    @functools.cached_property
    def failed_assumptions(self) -> tuple[str, ...]:
        """The paper's full-rank assumptions that this grasp violates, in words."""
        failed = []
        a_tilde = self.E_P2_tilde.shape[0]
        rank_K = self._K_rank
        dim_indeterminate = self.ker_G_O_T.shape[1]
        if rank_K < a_tilde:
            failed.append(
                f"E~_P2 G_OJ has rank {rank_K} < a~ = {a_tilde} (eq. (39) assumes full row rank): "
                "the SAFC contains object motions that no joint torque can drive"
                + (" (the grasp is indeterminate, ker G_O^T != 0)" if dim_indeterminate else "")
            )
        if dim_indeterminate:
            failed.append(
                f"ker G_O^T has dimension {dim_indeterminate} != 0: Phi has "
                f"{self.Phi.shape[1]} columns instead of M - a~ = "
                f"{self.J.shape[1] - a_tilde}"
            )
        return tuple(failed)

    # ------------------------------------------------------------------ sizes
    @property
    def dims(self) -> dict[str, int]:
        """All dimensions: M, Ld, D, rank J, rank G_O, a, a~, p, b, b', kernels, rank E~_P2 G_OJ."""
        ranks = {r.name: r.rank for r in self.rank_decisions}
        return {
            "M": self.J.shape[1],
            "Ld": self.J.shape[0],
            "D": self.G_O.shape[0],
            "rank_J": ranks["J"],
            "rank_G_O": ranks["G_O"],
            "a": self.E_P11.shape[0] + self.E_P2_tilde.shape[0],  # (E_P's rows: eq. (18))
            "a_tilde": self.E_P2_tilde.shape[0],
            "p": self.Xi.shape[1],
            "b": self.Lambda.shape[1],
            "b_ext": self.Lambda_ext.shape[1],
            "dim_ker_J": self.E_P11.shape[0],
            "dim_ker_J_T": self.ker_J_T.shape[1],
            "dim_ker_G_O_T": self.ker_G_O_T.shape[1],
            "dim_ker_G_O": self.ker_G_O.shape[1],
            "dim_hyperstatic": self.dim_hyperstatic,
            "rank_E_P2_G_OJ": ranks["E~_P2 G_OJ (Im J^T)"],
        }

    @property
    def E_P_canonical(self) -> np.ndarray:
        """The canonical form (18) as rows (a, M+D): [[E_P11, 0], [E~_P1, E~_P2]]; spans ker A_O."""
        D = self.G_O.shape[0]
        top = np.hstack([self.E_P11, np.zeros((self.E_P11.shape[0], D))])
        return np.vstack([top, np.hstack([self.E_P1_tilde, self.E_P2_tilde])])

    @functools.cached_property
    def condition_numbers(self) -> dict[str, float | None]:
        """sigma_max / sigma_min over the kept singular values of J (on its range), G_O and
        E~_P2 G_OJ (the map from torques to SAFC wrenches): how much a torque or force error is
        amplified. ``None`` for a zero matrix (rank 0)."""
        return {name: float(s[0] / s[-1]) if s.size else None
                for name, s in self._spectra.items()}

    def warn_if_ill_conditioned(self, stacklevel: int = 2) -> None:
        """A :class:`~hybrid_grasp.exceptions.ConditioningWarning` for each condition number
        above :data:`CONDITION_WARNING`."""
        for name, value in self.condition_numbers.items():
            if value is not None and value > CONDITION_WARNING:
                warnings.warn(
                    f"{name} is ill-conditioned: condition number {value:.3g} > "
                    f"{CONDITION_WARNING:g}; torques and forces are amplified by about that "
                    "factor (a grasp near a singular configuration)",
                    ConditioningWarning, stacklevel=stacklevel + 1)

    def warn_if_doubtful(self, stacklevel: int = 2) -> None:
        """:meth:`warn_if_ill_conditioned`, and a :class:`~hybrid_grasp.exceptions.RankWarning`
        for each rank decision that is not clear-cut (what :func:`decompose` does with
        ``warn=True``)."""
        self.warn_if_ill_conditioned(stacklevel=stacklevel + 1)
        for r in self.rank_decisions:
            if not r.clear_cut:
                warnings.warn(
                    f"rank decision for {r.name} is not clear-cut: rank {r.rank}, smallest kept "
                    f"{r.smallest_kept:.3e}, largest dropped {r.largest_dropped:.3e}, threshold "
                    f"{r.threshold:.3e}",
                    RankWarning,
                    stacklevel=stacklevel + 1,
                )

    @property
    def safc_fully_driven(self) -> bool:
        """Whether E~_P2 G_OJ has full row rank a~ (eq. (39)): every SAFC direction is driven by
        some joint torque. False exactly for indeterminate grasps."""
        return self._K_rank == self.E_P2_tilde.shape[0]

    @property
    def E_P2_G_OJ(self) -> np.ndarray:
        """E~_P2 G_OJ (a~, M) of eqs. (30)-(31) and (39); the same array as E_P1_tilde."""
        return self.E_P1_tilde

    @functools.cached_property
    def motion_torque_map(self) -> np.ndarray:
        """(E~_P2 G_OJ)^+ E~_P2 (M, D): maps a wrench to the torques that produce its SAFC part.

        Independent of the choice of basis E~_P2 (an orthogonal change of basis cancels).
        """
        # K = (K V_J) V_J^T since the rows of G_OJ lie in Im J^T, so K^+ = V_J (K V_J)^+.
        return _readonly(self._V_J @ (self._K_on_image.pinv() @ self.E_P2_tilde))

    @functools.cached_property
    def balance_pinv(self) -> np.ndarray:
        """(Ld, M + D): the least-norm f with J^T f = tau_c and G_O f = w_O is
        balance_pinv (tau_c, w_O).

        f = (J^T)^+ tau_c + N y with N = ker J^T and (G_O N) y = w_O - G_OJ tau_c; the two parts are
        orthogonal, so taking the least-norm y (from the SVD of G_O N made at construction) gives
        the least-norm f. Unique when the grasp is not hyperstatic.
        """
        N_P = self.passive_force_map
        return _readonly(np.hstack([self.J_T_pinv - N_P @ self.G_OJ, N_P]))

    @property
    def orthogonality_residual(self) -> float:
        """||E~_P2 Xi||_F of eq. (27) (Frobenius, >= the spectral norm): zero up to round-off."""
        if self.E_P2_tilde.size == 0 or self.Xi.size == 0:
            return 0.0
        return float(np.linalg.norm(self.E_P2_tilde @ self.Xi))

    @property
    def classes(self) -> GraspClasses:
        d = self.dims
        return GraspClasses(
            redundant=d["dim_ker_J"] > 0,
            indeterminate=d["dim_ker_G_O_T"] > 0,
            hyperstatic=d["dim_hyperstatic"] > 0,
            hybrid=d["a_tilde"] > 0 and d["p"] > 0,
            purely_active=d["p"] == 0,
            purely_passive=d["a_tilde"] == 0,
        )

    def lambda_basis(self, choice: str) -> np.ndarray:
        """``"ext"`` -> Lambda_ext (the default of the controller), ``"paper"`` -> Lambda of
        eq. (33)."""
        if choice == "ext":
            return self.Lambda_ext
        if choice == "paper":
            return self.Lambda
        raise DecompositionError(f"Lambda choice must be 'ext' or 'paper', got {choice!r}")

    # ------------------------------------------------------------------ reports
    def to_dict(self) -> dict:
        """Plain-data view for JSON: dims, residuals, classes, rank decisions and the bases."""
        return {
            "dims": self.dims,
            "condition_numbers": self.condition_numbers,
            "orthogonality_residual": self.orthogonality_residual,
            "rank_Xi_E_P2": self.rank_Xi_E_P2,
            "classes": self.classes.to_dict(),
            "failed_assumptions": list(self.failed_assumptions),
            "rank_decisions": [r.to_dict() for r in self.rank_decisions],
            "E_P2_tilde": self.E_P2_tilde.tolist(),
            "E_P1_tilde": self.E_P1_tilde.tolist(),
            "E_P11": self.E_P11.tolist(),
            "Xi": self.Xi.tolist(),
            "Lambda": self.Lambda.tolist(),
            "Lambda_ext": self.Lambda_ext.tolist(),
            "Phi": self.Phi.tolist(),
            "G_OJ": self.G_OJ.tolist(),
        }

    def summary(self) -> str:
        """A readable report of the decomposition."""
        d = self.dims
        c = self.classes
        D = d["D"]
        kind = "hybrid active/passive" if c.hybrid else (
            "purely passive (power grasp)" if c.purely_passive else "purely active")
        lines = [
            f"Closure decomposition ({'planar' if D == 3 else 'spatial'}, D = {D}): {kind} closure",
            f"  joints M = {d['M']}, contact rows Ld = {d['Ld']}, rank J = {d['rank_J']}, "
            f"rank G_O = {d['rank_G_O']}",
            f"  admissible motions a = {d['a']} = redundant finger motions {d['dim_ker_J']} "
            f"+ object motions a~ = {d['a_tilde']}",
            f"  SAFC (E~_P2^T, {d['a_tilde']} directions): "
            "object velocities the fingers can produce",
        ]
        lines += [f"      {_fmt(row)}" for row in self.E_P2_tilde]
        lines.append(f"  SPFC (Xi, {d['p']} directions): "
                     "wrenches the structure holds with no torque change")
        lines += [f"      {_fmt(col)}" for col in self.Xi.T]
        lines += [
            f"  internal forces: b = {d['b']} (eq. (33), Im J^T ∩ ker G_OJ), "
            f"b' = {d['b_ext']} (Im J^T ∩ ker E~_P2 G_OJ); all internal forces dim ker G_O = "
            f"{d['dim_ker_G_O']}",
            f"  orthogonality ||E~_P2 Xi|| = {self.orthogonality_residual:.3e}; "
            f"rank [Xi, E~_P2^T] = {self.rank_Xi_E_P2} (D = {D})",
            "  classes: " + ", ".join(f"{k}={v}" for k, v in c.to_dict().items()),
        ]
        lines.append("  condition numbers: " + ", ".join(
            f"{name} {'-' if value is None else format(value, '.3g')}"
            for name, value in self.condition_numbers.items()))
        unclear = [r for r in self.rank_decisions if not r.clear_cut]
        lines.append(
            "  rank decisions: all clear-cut" if not unclear
            else "  rank decisions NOT clear-cut: " + ", ".join(r.name for r in unclear)
        )
        for text in self.failed_assumptions:
            lines.append(f"  assumption fails: {text}")
        return "\n".join(lines)


def _fmt(vector: np.ndarray) -> str:
    return "[" + ", ".join(f"{x: .4f}" for x in vector) + "]"


def _check_inputs(J, G_O) -> tuple[np.ndarray, np.ndarray]:
    J = np.array(validation.array(J, "J", finite=False, what="a matrix of numbers"), ndmin=2)
    G_O = np.array(validation.array(G_O, "G_O", finite=False, what="a matrix of numbers"),
                   ndmin=2)
    if J.ndim != 2 or G_O.ndim != 2:
        raise ShapeError(f"J and G_O must be matrices, got shapes {J.shape} and {G_O.shape}")
    D, Ld = G_O.shape
    if D not in (3, 6):
        raise ShapeError(f"G_O must have D = 3 (planar) or 6 (spatial) rows, got {D}")
    d = 2 if D == 3 else 3
    if Ld == 0 or J.shape[0] == 0:
        raise ShapeError("the contact set is empty: J and G_O need at least one contact")
    if J.shape[0] != Ld:
        raise ShapeError(f"J has {J.shape[0]} rows but G_O has {Ld} columns; "
                         "they must be equal (Ld)")
    if Ld % d:
        raise ShapeError(f"Ld = {Ld} is not a multiple of d = {d} (D = {D})")
    if J.shape[1] == 0:
        raise ShapeError("J has no columns: the hand has no joints")
    for name, A in (("J", J), ("G_O", G_O)):
        largest = float(np.abs(A).max())  # (nan or inf when an entry is)
        if not math.isfinite(largest):
            bad = np.argwhere(~np.isfinite(A))[0]
            raise ShapeError(f"{name} has a non-finite entry at {tuple(int(i) for i in bad)}")
        if largest > MAX_ENTRY or 0.0 < largest < 1.0 / MAX_ENTRY:
            raise ShapeError(f"{name}'s largest entry is {largest:.3e}: outside "
                             f"[{1 / MAX_ENTRY:g}, {MAX_ENTRY:g}] the decomposition's products "
                             "leave floating-point range (express lengths in metres)")
    return J, G_O


def decompose(J, G_O, *, rtol: float = DEFAULT_RTOL, warn: bool = True,
              canonical: bool = True, checked: bool = False,
              backend: str = "python") -> ClosureDecomposition:
    """Canonical decomposition of a grasp from its matrices alone (planar or spatial).

    Args:
        J: (Ld, M) hand Jacobian, world-aligned contact-point velocities.
        G_O: (D, Ld) grasp matrix about Sigma_O; D = 3 (planar) or 6 (spatial).
        rtol: relative tolerance of every rank decision (see :mod:`hybrid_grasp.subspaces`).
        warn: emit a :class:`~hybrid_grasp.exceptions.RankWarning` when a decision is not
            clear-cut, and a :class:`~hybrid_grasp.exceptions.ConditioningWarning` for a
            condition number above :data:`CONDITION_WARNING`.
        canonical: make every basis's signs deterministic
            (:func:`~hybrid_grasp.subspaces.canonical_signs`);
            a controller that aligns bases to the previous step's skips it.
        checked: J and G_O come from a :class:`~hybrid_grasp.grasp.GraspState` (finite float
            arrays of consistent shapes, read-only), so their checks and copies are skipped.
        backend: ``"python"`` (the readable reference) or ``"compiled"`` (the same rules in
            C++: every subspace at once, in about half the reference's time on a hand of a few
            dozen contact rows; the bases of spaces of dimension > 1 may differ from the
            reference's by a rotation within the space, as two SVD implementations' do).

    Returns:
        An immutable :class:`ClosureDecomposition` (with ``warn=False`` its secondary subspaces are
        computed on first use).
    """
    if not checked:
        J, G_O = _check_inputs(J, G_O)
        rtol = validation.real(rtol, "rtol", low=0.0, high=1.0, low_open=True, high_open=True)
    if validation.choice(backend, "backend", BACKENDS) == "compiled":
        dec = ClosureDecomposition.from_core(J, G_O, rtol, canonical,
                                             _core.decompose(J, G_O, rtol, canonical))
    else:
        dec = ClosureDecomposition(J, G_O, rtol, canonical)
    if warn:
        dec.warn_if_doubtful(stacklevel=2)
    return dec
