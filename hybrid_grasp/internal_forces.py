"""Contact forces under the control law, friction cones, and the internal-force optimiser
(Sec. VII).

**The force map.** Under the control law (36) the contact-equivalent torques are

    tau_c = (E~_P2 G_OJ)^+ E~_P2 w_O + Lambda f~,

and the contact forces f are the solution of J^T f = tau_c, G_O f = w_O (the torque balance and
the object's equation of motion), unique unless the grasp is hyperstatic (ker J^T ∩ ker G_O != 0).
The paper's eq. (50), f = G_O^+ w_O + (J^T)^+ Lambda f~,
is not that solution: it ignores the passive
forces in ker J^T that the structure adds, and for Lambda_ext it does not even balance the object
(its G_O f differs from w_O by G_O (J^T)^+ Lambda_ext f~ != 0). :func:`paper_force_map` keeps it for
comparison; everything that predicts forces uses :func:`contact_forces` / :class:`InternalForceMap`.

**Friction.** Point contacts with Coulomb friction (9): |t| <= mu n, n >= 0. The optimiser imposes
the cones with a safety factor (mu_s = safety * mu, as the paper advises) and a minimum normal
force: exactly in 2-D (two linear inequalities per contact), as an inscribed pyramid with
``facets`` faces in 3-D (facet j: mu_s cos(pi/k) n - t_j . f >= 0,
t_j = cos(2 pi j/k) t1 + sin(...) t2).

**The optimiser** (51): choose f~ minimising a criterion subject to those cones,
with f affine in f~.
Criteria: ``"force"`` ||f||^2, ``"torque"`` ||tau||^2, ``"margin"`` (maximise the smallest
friction margin, with normal forces bounded by ``max_normal_force`` so the problem is bounded).
Infeasibility raises :class:`~hybrid_grasp.exceptions.InfeasibleInternalForces` naming the contacts
that cannot be kept in their cones; ``fallback=True`` returns the maximum-margin solution instead,
with a :class:`~hybrid_grasp.exceptions.FrictionFallbackWarning`.
"""

from __future__ import annotations

import numbers
import warnings
from dataclasses import dataclass

import numpy as np

from .closure import ClosureDecomposition
from .contacts import ContactKinematics
from .exceptions import (
    ConfigurationError,
    DecompositionError,
    FrictionFallbackWarning,
    HyperstaticGraspError,
    InfeasibleInternalForces,
    ShapeError,
    SolverError,
)
from .qp import QPSolution, solve_qp

CRITERIA = ("force", "torque", "margin")

#: Regularisation added to the criterion's Hessian so every QP is strictly convex.
_REGULARISATION = 1e-10
#: Regularisation of the maximum-margin problem (an LP): large enough for ProxQP to converge when
#: some directions of f~ do not affect the limiting contact, small against newton-scale margins.
_MARGIN_REGULARISATION = 1e-7
#: Relative consistency tolerance of J^T f = tau_c, G_O f = w_O.
_CONSISTENCY_RTOL = 1e-8


# ---------------------------------------------------------------------- friction cones
def split_forces(kin: ContactKinematics, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normal (L,) and tangential (L, d-1) components [N] of stacked contact forces f (Ld,)."""
    L, d = kin.normals.shape[0], kin.tangents.shape[1] + 1
    fc = np.zeros((L, 3))
    fc[:, :d] = np.asarray(f, float).reshape(L, d)
    normal = np.einsum("ij,ij->i", kin.normals, fc)
    tangential = np.einsum("ikj,ij->ik", kin.tangents, fc)
    return normal, tangential


def friction_margins(kin: ContactKinematics, f: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """mu n - |t| per contact (L,) [N]: >= 0 inside the exact Coulomb cone."""
    normal, tangential = split_forces(kin, f)
    return mu * normal - np.linalg.norm(tangential, axis=1)


@dataclass(frozen=True)
class ConeConstraints:
    """Linear friction constraints C f >= l on stacked contact forces.

    Attributes:
        C: (m, Ld) rows; l: (m,) bounds [N].
        contact: (m,) index of the contact each row belongs to.
        is_normal_bound: (m,) True for the minimum-normal-force rows (n >= f_min).
    """

    C: np.ndarray
    l: np.ndarray
    contact: np.ndarray
    is_normal_bound: np.ndarray

    def margins_per_contact(self, f: np.ndarray, L: int) -> np.ndarray:
        """Smallest row slack (C f - l) of each contact (L,) [N]: >= 0 when its constraints hold.

        Rows come in equal, contiguous groups per contact (see :func:`cone_constraints`).
        """
        slack = self.C @ f - self.l
        return slack.reshape(L, -1).min(axis=1)


def cone_constraints(kin: ContactKinematics, mu: np.ndarray, *, safety: float = 1.0,
                     min_normal_force: float = 0.0, facets: int = 8) -> ConeConstraints:
    """Linearised friction cones (see the module docstring) for the contacts of ``kin``.

    Args:
        kin: the contact layer (normals (L, 3), tangents (L, d-1, 3), world axes).
        mu: (L,) friction coefficients.
        safety: the cones use safety * mu, in (0, 1].
        min_normal_force: lower bound of every normal force [N].
        facets: faces of the inscribed pyramid in 3-D (2-D cones are exact: two rows).
    Returns:
        k + 1 rows per contact, contact after contact (k = 2 in 2-D, ``facets`` in 3-D): the k
        cone faces (bound 0), then n . f_i >= min_normal_force.
    """
    L = kin.normals.shape[0]
    d = kin.tangents.shape[1] + 1
    mu = np.asarray(mu, float).reshape(-1)
    if mu.shape != (L,):
        raise ShapeError(f"mu must have one value per contact ({L}), got shape {mu.shape}")
    if not 0.0 < safety <= 1.0:
        raise ShapeError(f"safety factor must be in (0, 1], got {safety}")
    if d == 3 and facets < 3:
        raise ShapeError(f"a friction pyramid needs at least 3 facets, got {facets}")
    n = kin.normals[:, :d]  # (L, d)
    k = 2 if d == 2 else facets
    rows = k + 1
    blocks = np.empty((L, rows, d))  # per contact: k cone faces, then the normal row
    if d == 2:
        t = kin.tangents[:, 0, :2]
        slope = (safety * mu)[:, None] * n
        blocks[:, 0] = slope - t
        blocks[:, 1] = slope + t
    else:
        angles = 2.0 * np.pi * np.arange(facets) / facets
        directions = (np.cos(angles)[None, :, None] * kin.tangents[:, None, 0, :]
                      + np.sin(angles)[None, :, None] * kin.tangents[:, None, 1, :])
        slope = safety * mu * np.cos(np.pi / facets)
        blocks[:, :k] = slope[:, None, None] * n[:, None, :] - directions
    blocks[:, k] = n
    # block-diagonal: contact i's rows only touch its own d columns
    C = (blocks[:, :, None, :] * np.eye(L)[:, None, :, None]).reshape(L * rows, L * d)
    bounds = np.zeros(L * rows)
    bounds[k::rows] = min_normal_force
    is_normal = np.zeros(L * rows, dtype=bool)
    is_normal[k::rows] = True
    return ConeConstraints(C, bounds, np.arange(L * rows) // rows, is_normal)


# ---------------------------------------------------------------------- force map
def motion_torque(dec: ClosureDecomposition, w_O: np.ndarray) -> np.ndarray:
    """(E~_P2 G_OJ)^+ E~_P2 w_O (M,): the part of tau_c that produces the SAFC wrench [N m]."""
    return dec.motion_torque_map @ w_O


def controlled_torque(dec: ClosureDecomposition, Lambda: np.ndarray, w_O: np.ndarray,
                      f_tilde: np.ndarray) -> np.ndarray:
    """tau_c = (E~_P2 G_OJ)^+ E~_P2 w_O + Lambda f~ (M,): the contact torques under the law (36)."""
    return motion_torque(dec, w_O) + Lambda @ f_tilde


def _balance_solver(dec: ClosureDecomposition, least_norm: bool) -> np.ndarray:
    """Pseudo-inverse (Ld, M + D) of B = [J^T; G_O];
    raises if f is not unique and not least_norm."""
    hyper = dec.hyperstatic_forces.shape[1]
    if hyper and not least_norm:
        raise HyperstaticGraspError(hyper)
    return dec.balance_pinv


def contact_forces(dec: ClosureDecomposition, tau_c: np.ndarray, w_O: np.ndarray, *,
                   least_norm: bool = False) -> np.ndarray:
    """The contact forces f (Ld,) [N] with J^T f = tau_c and G_O f = w_O.

    Args:
        dec: decomposition at the state.
        tau_c: (M,) contact-equivalent joint torques [N m].
        w_O: (D,) wrench on the object about Sigma_O [N, N m].
        least_norm: for a hyperstatic grasp, pick the least-norm solution instead of raising.

    Raises:
        HyperstaticGraspError: the forces are not unique and ``least_norm`` is False.
        DecompositionError: no f satisfies both equations (tau_c or w_O inconsistent).
    """
    rhs = np.concatenate([tau_c, w_O])
    f = _balance_solver(dec, least_norm) @ rhs
    B_f = np.concatenate([dec.J.T @ f, dec.G_O @ f])
    residual = float(np.linalg.norm(B_f - rhs))
    if residual > _CONSISTENCY_RTOL * max(1.0, float(np.linalg.norm(rhs))):
        raise DecompositionError(
            f"no contact forces give these torques and this wrench (residual {residual:.3e}): "
            "tau_c must lie in Im J^T and w_O - G_OJ tau_c in Im Xi"
        )
    return f


def paper_force_map(dec: ClosureDecomposition, Lambda: np.ndarray, w_O: np.ndarray,
                    f_tilde: np.ndarray) -> np.ndarray:
    """The paper's eq. (50), f = G_O^+ w_O + (J^T)^+ Lambda f~ (Ld,): kept for comparison only."""
    return np.linalg.pinv(dec.G_O, rcond=dec.rtol) @ w_O + dec.J_T_pinv @ (Lambda @ f_tilde)


@dataclass(frozen=True)
class InternalForceMap:
    """Contact forces as an affine function of the internal-force coordinates: f = f0 + F f~.

    Attributes:
        f0: (Ld,) contact forces with f~ = 0 [N].
        F: (Ld, b) contact forces per unit f~ [N per unit].
        tau_c0: (M,) the motion torque (E~_P2 G_OJ)^+ E~_P2 w_O [N m].
        Lambda: (M, b) the internal-force basis.
    """

    f0: np.ndarray
    F: np.ndarray
    tau_c0: np.ndarray
    Lambda: np.ndarray

    def forces(self, f_tilde: np.ndarray) -> np.ndarray:
        return self.f0 + self.F @ f_tilde


def internal_force_map(dec: ClosureDecomposition, Lambda: np.ndarray, w_O: np.ndarray, *,
                       least_norm: bool = False) -> InternalForceMap:
    """The corrected force map at a state, for a required object wrench w_O (D,)."""
    solver = _balance_solver(dec, least_norm)
    M = dec.J.shape[1]
    tau_c0 = motion_torque(dec, w_O)
    f0 = contact_forces(dec, tau_c0, w_O, least_norm=least_norm)
    return InternalForceMap(f0, solver[:, :M] @ Lambda, tau_c0, Lambda)


# ---------------------------------------------------------------------- optimiser
@dataclass(frozen=True)
class InternalForceSolution:
    """The optimiser's choice of internal forces at one state.

    Attributes:
        f_tilde: (b,) internal-force coordinates (columns of Lambda).
        f: (Ld,) predicted contact forces [N].
        margins: (L,) friction margins mu n - |t| with the real mu [N].
        design_margins: (L,) smallest slack of the safety-scaled cone and minimum-normal rows [N].
        criterion: the criterion used (``"margin"`` when the fallback was taken).
        fallback: the maximum-margin fallback was used (constraints violated).
        qp: the QP solution (``None`` when b = 0).
    """

    f_tilde: np.ndarray
    f: np.ndarray
    margins: np.ndarray
    design_margins: np.ndarray
    criterion: str
    fallback: bool
    qp: QPSolution | None


@dataclass(frozen=True)
class InternalForceOptimizer:
    """Choice of desired internal forces f~_d, eq. (51), with friction cones (see module docstring).

    Attributes:
        criterion: ``"force"``, ``"torque"`` or ``"margin"``.
        safety: friction safety factor in (0, 1]: cones use safety * mu.
        min_normal_force: minimum normal force at every contact [N].
        max_normal_force: bound on normal forces for the ``"margin"`` criterion and the fallback
            [N] (raised to 1.5 x the largest normal force of the load alone if that is larger).
        facets: pyramid facets in 3-D.
        fallback: return the maximum-margin solution (with a warning) instead of raising.
    """

    criterion: str = "force"
    safety: float = 0.8
    min_normal_force: float = 0.5
    max_normal_force: float = 50.0
    facets: int = 8
    fallback: bool = False

    def __post_init__(self):
        if self.criterion not in CRITERIA:
            raise ConfigurationError("criterion", self.criterion, f"one of {', '.join(CRITERIA)}")
        if not 0.0 < self.safety <= 1.0:
            raise ConfigurationError("safety", self.safety, "in (0, 1]")
        if isinstance(self.facets, bool) or not isinstance(self.facets, numbers.Integral) \
                or self.facets < 3:
            raise ConfigurationError("facets", self.facets, "an integer >= 3")
        if not (0.0 <= self.min_normal_force < self.max_normal_force < np.inf):
            raise ConfigurationError("min_normal_force, max_normal_force",
                                     (self.min_normal_force, self.max_normal_force),
                                     "0 <= min_normal_force < max_normal_force < inf [N]")

    def solve(self, kin: ContactKinematics, mu: np.ndarray, force_map: InternalForceMap, *,
              torque_offset: np.ndarray | None = None, time: float | None = None,
              active_set: tuple[int, ...] | None = None) -> InternalForceSolution:
        """Choose f~ for the force map of one state.

        Args:
            kin: the contact layer (normals and tangents) at the state.
            mu: (L,) the real friction coefficients.
            force_map: f = f0 + F f~ from :func:`internal_force_map`.
            torque_offset: (M,) joint torques at f~ = 0, for the ``"torque"`` criterion [N m].
            time: instant reported in errors [s].
            active_set: the previous solution's active cone rows (``solution.qp.active_set``), to
                try first (exact when it is still optimal; see :func:`hybrid_grasp.qp.solve_qp`).
        """
        cones = cone_constraints(kin, mu, safety=self.safety,
                                 min_normal_force=self.min_normal_force, facets=self.facets)
        L = kin.normals.shape[0]
        b = force_map.F.shape[1]
        if b == 0:
            design = cones.margins_per_contact(force_map.f0, L)
            if design.min() < -1e-9:
                failing = [int(i) for i in np.nonzero(design < -1e-9)[0]]
                if not self.fallback:
                    raise InfeasibleInternalForces(failing, time, design.tolist())
                warnings.warn(f"no internal force to choose (b = 0) and contacts {failing} are "
                              "outside their cones", FrictionFallbackWarning, stacklevel=2)
            return self._finish(kin, mu, cones, force_map, np.zeros(0), None, self.criterion, time,
                                fallback=design.min() < -1e-9)
        if self.criterion == "margin":
            sol = self._max_margin(cones, force_map)
            if cones.margins_per_contact(force_map.forces(sol.x[:b]), L).min() >= -1e-9:
                return self._finish(kin, mu, cones, force_map, sol.x[:b], sol, "margin", time)
        else:
            H, g = self._objective(force_map, torque_offset)
            sol = solve_qp(H, g, C=cones.C @ force_map.F, l=cones.l - cones.C @ force_map.f0,
                           active_set=active_set)
            if sol.found:
                return self._finish(kin, mu, cones, force_map, sol.x, sol, self.criterion, time)
            sol = self._max_margin(cones, force_map)
        return self._infeasible(kin, mu, cones, force_map, sol, time)

    def _infeasible(self, kin, mu, cones, force_map, best: QPSolution, time):
        b = force_map.F.shape[1]
        design = cones.margins_per_contact(force_map.forces(best.x[:b]), kin.normals.shape[0])
        if design.min() >= -1e-9:
            # Feasible after all: the criterion's QP failed numerically, not the friction cones.
            warnings.warn(
                f"the {self.criterion!r} QP did not converge on a feasible problem; using the "
                "maximum-margin solution",
                FrictionFallbackWarning,
                stacklevel=3,
            )
            return self._finish(kin, mu, cones, force_map, best.x[:b], best, "margin", time,
                                fallback=True)
        failing = [int(i) for i in np.nonzero(design < -1e-9)[0]]
        if not self.fallback:
            raise InfeasibleInternalForces(failing, time, design.tolist())
        # No instant in the text, so that Python shows it once per place rather than every step.
        warnings.warn(
            f"internal forces infeasible for contacts {failing}; using the maximum-margin solution",
            FrictionFallbackWarning,
            stacklevel=3,
        )
        return self._finish(kin, mu, cones, force_map, best.x[:b], best, "margin", time,
                            fallback=True)

    def _objective(self, force_map: InternalForceMap,
                   torque_offset) -> tuple[np.ndarray, np.ndarray]:
        """Hessian and gradient of the force or torque criterion in f~."""
        F, b = force_map.F, force_map.F.shape[1]
        if self.criterion == "force":
            return F.T @ F + _REGULARISATION * np.eye(b), F.T @ force_map.f0
        Lam = force_map.Lambda
        offset = force_map.tau_c0 if torque_offset is None else np.asarray(torque_offset, float)
        return Lam.T @ Lam + _REGULARISATION * np.eye(b), Lam.T @ offset

    def _max_margin(self, cones: ConeConstraints, force_map: InternalForceMap) -> QPSolution:
        """maximise s subject to every cone row >= s and n <= max_normal_force;
        variables (f~, s)."""
        b = force_map.F.shape[1]
        H = _MARGIN_REGULARISATION * np.eye(b + 1)
        g = np.zeros(b + 1)
        g[-1] = -1.0
        CF = cones.C @ force_map.F
        rhs = cones.l - cones.C @ force_map.f0
        C = np.hstack([CF, -np.ones((CF.shape[0], 1))])
        normal_rows = cones.C[cones.is_normal_bound]
        upper = np.hstack([-normal_rows @ force_map.F, np.zeros((normal_rows.shape[0], 1))])
        n0 = normal_rows @ force_map.f0  # normal forces of the load alone (f~ = 0)
        # the bound only keeps the LP bounded: never below what the load alone needs
        bound = max(self.max_normal_force, 1.5 * float(np.max(n0, initial=0.0)))
        upper_rhs = n0 - bound
        sol = solve_qp(H, g, C=np.vstack([C, upper]), l=np.concatenate([rhs, upper_rhs]))
        if not sol.found:
            raise SolverError(f"the maximum-margin QP did not converge ({sol.status})")
        return sol

    def _finish(self, kin, mu, cones, force_map, f_tilde, sol, criterion, time, fallback=False):
        f = force_map.forces(f_tilde)
        L = kin.normals.shape[0]
        return InternalForceSolution(
            f_tilde=f_tilde,
            f=f,
            margins=friction_margins(kin, f, mu),
            design_margins=cones.margins_per_contact(f, L),
            criterion=criterion,
            fallback=fallback,
            qp=sol,
        )
