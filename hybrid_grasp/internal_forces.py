"""Contact forces under the control law, and the internal-force optimiser of Sec. VII.

**The force map.** Under the control law (36) the contact-equivalent torques are

    tau_c = (E~_P2 G_OJ)^+ E~_P2 w_O + Lambda f~,

and the contact forces f are the solution of J^T f = tau_c, G_O f = w_O (the torque balance and
the object's equation of motion), unique unless the grasp is hyperstatic (ker J^T ∩ ker G_O != 0).
The paper's eq. (50), f = G_O^+ w_O + (J^T)^+ Lambda f~, is not that solution: it ignores the
passive forces in ker J^T that the structure adds, and for Lambda_ext it does not even balance the
object (its G_O f differs from w_O by G_O (J^T)^+ Lambda_ext f~ != 0). :func:`paper_force_map`
keeps it for comparison; everything that predicts forces uses :func:`contact_forces` /
:class:`InternalForceMap`.

**The optimiser** (51): choose f~ minimising a criterion subject to the friction cones of
:mod:`hybrid_grasp.friction` (safety-scaled, with a minimum normal force), with f affine in f~.
Criteria: ``"force"`` ||f||^2, ``"torque"`` ||tau||^2, ``"margin"`` (maximise the smallest
friction margin, with normal forces bounded by ``max_normal_force`` so the problem is bounded).
Cones: ``"pyramid"`` (exact in 2-D, an inscribed pyramid with ``facets`` faces in 3-D; the QP goes
to ProxQP, persistent and warm-started, :mod:`hybrid_grasp.qp`) or ``"exact"`` (second-order
cones; the problem goes to Clarabel, :mod:`hybrid_grasp.conic`). The maximum-margin problem is a
linear (pyramid) or second-order-cone (exact) program and always goes to Clarabel.
Infeasibility raises :class:`~hybrid_grasp.exceptions.InfeasibleInternalForces` naming the contacts
that cannot be kept in their cones; ``fallback=True`` returns the maximum-margin solution instead,
with a :class:`~hybrid_grasp.exceptions.FrictionFallbackWarning`.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from . import validation
from .closure import ClosureDecomposition
from .conic import FEASIBILITY_TOL as CONE_RESIDUAL_TOL
from .conic import Cone, ConicSolution, solve_conic
from .exceptions import (
    ConfigurationError,
    DecompositionError,
    FrictionFallbackWarning,
    HyperstaticGraspError,
    InfeasibleInternalForces,
    SolverError,
)
from .friction import (
    ConeConstraints,
    SecondOrderCones,
    friction_margins,
    pyramid_constraints,
    second_order_cones,
)
from .qp import QPSolution, QPSolver

CRITERIA = ("force", "torque", "margin")
CONE_MODELS = ("pyramid", "exact")
#: The solvers of the pyramid criterion.
QP_SOLVERS = ("proxqp", "clarabel")

#: Most facets accepted for an inscribed friction pyramid (64 already approximates the cone to
#: 0.1 %).
MAX_FACETS = 1024

#: Regularisation added to the criterion's Hessian so every QP is strictly convex.
CRITERION_REGULARISATION = 1e-10
#: Regularisation of the maximum-margin problem: picks the least-norm point of its optimal face,
#: small against newton-scale margins.
_MARGIN_REGULARISATION = 1e-7


def normal_force_bound(max_normal_force: float, load_normal_forces: np.ndarray) -> float:
    """The bound on normal forces [N] of a bounded design (the maximum margin, mu*): the given
    one, raised to 1.5 x the largest normal force (L,) [N] of the load alone if that is larger
    (a bound exists only to keep a squeeze finite, never to forbid holding the load)."""
    return max(float(max_normal_force), 1.5 * float(np.max(load_normal_forces, initial=0.0)))
#: Relative consistency tolerance of J^T f = tau_c, G_O f = w_O.
_CONSISTENCY_RTOL = 1e-8
#: A design margin above -FEASIBILITY_TOL [N] counts as inside the (safety-scaled) cone.
FEASIBILITY_TOL = 1e-7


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
    hyper = dec.dim_hyperstatic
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
    residual = float(np.linalg.norm(np.concatenate([dec.J.T @ f, dec.G_O @ f]) - rhs))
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
    """The corrected force map at a state, for a required object wrench w_O (D,).

    f0 solves J^T f = tau_c0, G_O f = w_O with tau_c0 the motion torque. When E~_P2 G_OJ has full
    row rank (every SAFC direction driven: the controller's requirement) the pair is consistent by
    construction (tau_c0 in Im J^T, and E~_P2 (w_O - G_OJ tau_c0) = 0, i.e. w_O - G_OJ tau_c0 in
    Im Xi), so no residual is computed; otherwise :func:`contact_forces` checks it.
    F = B^+ [Lambda; 0].
    """
    solver = _balance_solver(dec, least_norm)
    M = dec.J.shape[1]
    tau_c0 = motion_torque(dec, w_O)
    if dec.safc_fully_driven:
        f0 = solver @ np.concatenate([tau_c0, w_O])
    else:
        f0 = contact_forces(dec, tau_c0, w_O, least_norm=least_norm)
    return InternalForceMap(f0, solver[:, :M] @ Lambda, tau_c0, Lambda)


# ---------------------------------------------------------------------- optimiser
@dataclass(frozen=True)
class InternalForceSettings:
    """Settings of the internal-force design, eq. (51) (validated on construction).

    Attributes:
        criterion: ``"force"`` (||f||^2), ``"torque"`` (||tau||^2) or ``"margin"`` (maximise the
            smallest friction margin).
        safety: friction safety factor in (0, 1]: the cones use safety * mu (the paper's advice).
        min_normal_force: minimum normal force at every contact [N].
        max_normal_force: bound on normal forces for the ``"margin"`` criterion and the fallback
            [N] (raised to 1.5 x the largest normal force of the load alone if that is larger).
        facets: faces of the inscribed friction pyramid in 3-D (``cones = "pyramid"``).
        cones: ``"pyramid"`` (linear rows: ProxQP or Clarabel, ``qp_solver``) or ``"exact"``
            (second-order cones, Clarabel).
        fallback: return the maximum-margin solution (with a warning) instead of raising when no
            internal force satisfies the cones.
        qp_solver: the solver of the pyramid criterion: ``"proxqp"`` (persistent and
            warm-started: a control loop's) or ``"clarabel"`` (interior point: one-off designs,
            such as a dataset's rows, where a cold ProxQP takes 1 ms when it succeeds and 10-35 ms
            to give up on an infeasible problem, and Clarabel about 0.8 ms either way).
    """

    criterion: str = "force"
    safety: float = 0.8
    min_normal_force: float = 0.5
    max_normal_force: float = 50.0
    facets: int = 8
    cones: str = "pyramid"
    fallback: bool = False
    qp_solver: str = "proxqp"

    def __post_init__(self):
        validation.choice(self.criterion, "criterion", CRITERIA)
        validation.choice(self.cones, "cones", CONE_MODELS)
        validation.choice(self.qp_solver, "qp_solver", QP_SOLVERS)
        fields = {
            "safety": validation.real(self.safety, "safety", low=0.0, high=1.0, low_open=True),
            "min_normal_force": validation.real(self.min_normal_force, "min_normal_force",
                                                nonnegative=True, unit="[N]"),
            "max_normal_force": validation.real(self.max_normal_force, "max_normal_force",
                                                positive=True, unit="[N]"),
            "facets": validation.integer(self.facets, "facets", minimum=3,
                                         maximum=MAX_FACETS),
            "fallback": validation.boolean(self.fallback, "fallback"),
        }
        if not fields["min_normal_force"] < fields["max_normal_force"]:
            raise ConfigurationError("max_normal_force", self.max_normal_force,
                                     f"> min_normal_force = {self.min_normal_force} [N]")
        for name, value in fields.items():
            object.__setattr__(self, name, value)


@dataclass(frozen=True)
class InternalForceSolution:
    """The optimiser's choice of internal forces at one state.

    Attributes:
        f_tilde: (b,) internal-force coordinates (columns of Lambda).
        f: (Ld,) predicted contact forces [N].
        margins: (L,) friction margins mu n - |t| with the real mu [N].
        design_margins: (L,) smallest slack of the safety-scaled cone and minimum-normal rows [N].
        criterion: the criterion used (``"margin"`` when the fallback was taken).
        fallback: the maximum-margin fallback was used (constraints violated, or the criterion's
            solve failed on a feasible problem).
        solution: the solver's result (``None`` when b = 0): a
            :class:`~hybrid_grasp.qp.QPSolution` or a :class:`~hybrid_grasp.conic.ConicSolution`.
    """

    f_tilde: np.ndarray
    f: np.ndarray
    margins: np.ndarray
    design_margins: np.ndarray
    criterion: str
    fallback: bool
    solution: QPSolution | ConicSolution | None


class InternalForceOptimizer:
    """The choice of desired internal forces f~_d, eq. (51), under friction cones.

    With ``qp_solver="proxqp"`` (the default) it keeps one persistent ProxQP problem per problem
    size, so a sequence of designs along a run (one per control step, or along the desired
    trajectory) is warm-started.

    Args:
        settings: the :class:`InternalForceSettings` (default: force criterion, safety 0.8,
            minimum normal force 0.5 N, 8-facet pyramids).
        **options: fields of :class:`InternalForceSettings` overriding ``settings``.
    """

    def __init__(self, settings: InternalForceSettings | None = None, **options):
        base = InternalForceSettings() if settings is None else settings
        if not isinstance(base, InternalForceSettings):
            raise ConfigurationError("settings", settings, "an InternalForceSettings")
        self.settings = validation.replace_fields(base, options)
        self._qp: QPSolver | None = None

    def solve(self, state, mu: np.ndarray, force_map: InternalForceMap, *,
              torque_offset: np.ndarray | None = None, time: float | None = None,
              names: Sequence[str] | None = None) -> InternalForceSolution:
        """Choose f~ for the force map of one state.

        Args:
            state: the contact frames at the state: anything with ``normals`` (L, 3) and
                ``tangents`` (L, d - 1, 3) in world axes (a
                :class:`~hybrid_grasp.grasp.GraspState`).
            mu: (L,) the real friction coefficients.
            force_map: f = f0 + F f~ from :func:`internal_force_map`.
            torque_offset: (M,) joint torques at f~ = 0, for the ``"torque"`` criterion [N m].
            time: instant reported in errors [s].
            names: the contacts' names, for errors and warnings.
        """
        st = self.settings
        cones = self._cones(state, mu)
        L = state.normals.shape[0]
        b = force_map.F.shape[1]
        if b == 0:
            design = cones.margins_per_contact(force_map.f0, L)
            infeasible = bool(design.min() < -FEASIBILITY_TOL)
            if infeasible:
                failing = _failing(design)
                if not st.fallback:
                    raise InfeasibleInternalForces(failing, time, design.tolist(), names)
                warnings.warn(f"no internal force to choose (b = 0) and "
                              f"{_contact_list(failing, names)} are outside their cones",
                              FrictionFallbackWarning, stacklevel=2)
            return self._finish(state, mu, cones, force_map, np.zeros(0), None, st.criterion,
                                fallback=infeasible)
        if st.criterion == "margin":
            sol = self._max_margin(cones, force_map)
            if cones.margins_per_contact(force_map.forces(sol.x[:b]), L).min() \
                    >= -FEASIBILITY_TOL:
                return self._finish(state, mu, cones, force_map, sol.x[:b], sol, "margin")
        else:
            sol = self._criterion(cones, force_map, torque_offset)
            if sol.found:
                return self._finish(state, mu, cones, force_map, sol.x, sol, st.criterion)
            sol = self._max_margin(cones, force_map)
        return self._infeasible(state, mu, cones, force_map, sol, time, names)

    # ------------------------------------------------------------------ problems
    def _cones(self, state, mu) -> ConeConstraints | SecondOrderCones:
        st = self.settings
        if st.cones == "exact":
            return second_order_cones(state.normals, state.tangents, mu, safety=st.safety,
                                      min_normal_force=st.min_normal_force)
        return pyramid_constraints(state.normals, state.tangents, mu, safety=st.safety,
                                   min_normal_force=st.min_normal_force, facets=st.facets)

    def _objective(self, force_map: InternalForceMap,
                   torque_offset) -> tuple[np.ndarray, np.ndarray]:
        """Hessian and gradient of the force or torque criterion in f~."""
        F, b = force_map.F, force_map.F.shape[1]
        if self.settings.criterion == "force":
            H, g = F.T @ F, F.T @ force_map.f0
        else:
            Lam = force_map.Lambda
            offset = force_map.tau_c0 if torque_offset is None else np.asarray(torque_offset,
                                                                              float)
            H, g = Lam.T @ Lam, Lam.T @ offset
        H.flat[:: b + 1] += CRITERION_REGULARISATION  # + regularisation * I
        return H, g

    def _criterion(self, cones, force_map: InternalForceMap, torque_offset):
        """min criterion(f~) subject to the cones: exact cones with Clarabel; pyramids with
        ProxQP (``qp_solver="proxqp"``: persistent and warm-started) or Clarabel. A pyramid QP
        that ProxQP does not solve goes to Clarabel too: with the criterion's tiny
        regularisation it is nearly a linear program, on which ProxQP can stop at its iteration
        cap on a feasible problem (seen on closed Allegro grasps), while an interior-point method
        solves it or proves it infeasible in a few tens of iterations."""
        H, g = self._objective(force_map, torque_offset)
        F, f0 = force_map.F, force_map.f0
        if isinstance(cones, SecondOrderCones):
            A, rhs, blocks = _socp_rows(cones, F, f0, margin_column=False)
            return solve_conic(g, A, rhs, blocks, P=H)
        C, lower = cones.C @ F, cones.l - cones.C @ f0
        if self.settings.qp_solver == "proxqp":
            qp = self._qp
            if qp is None or (qp.n, qp.n_in) != C.shape[::-1]:
                qp = self._qp = QPSolver(C.shape[1], 0, C.shape[0])
            sol = qp.solve(H, g, C=C, l=lower)
            if sol.found:
                return sol
        return solve_conic(g, -C, -lower, [Cone("nonnegative", C.shape[0])], P=H)

    def _max_margin(self, cones, force_map: InternalForceMap) -> ConicSolution:
        """maximise s subject to every cone (row) slack >= s and n <= max_normal_force, with
        variables (f~, s): a linear program (pyramid) or a second-order-cone program (exact)."""
        F, f0 = force_map.F, force_map.f0
        b = F.shape[1]
        normal_rows = (cones.normal_rows if isinstance(cones, SecondOrderCones)
                       else cones.C[cones.is_normal_bound])
        n0 = normal_rows @ f0  # normal forces of the load alone (f~ = 0)
        # the bound only keeps the program bounded: never below what the load alone needs
        bound = normal_force_bound(self.settings.max_normal_force, n0)
        upper_A = np.hstack([normal_rows @ F, np.zeros((normal_rows.shape[0], 1))])
        upper_b = bound - n0
        if isinstance(cones, SecondOrderCones):
            A, rhs, blocks = _socp_rows(cones, F, f0, margin_column=True)
        else:
            A = np.hstack([-cones.C @ F, np.ones((cones.C.shape[0], 1))])
            rhs = cones.C @ f0 - cones.l
            blocks = [Cone("nonnegative", A.shape[0])]
        q = np.zeros(b + 1)
        q[-1] = -1.0
        rhs = np.concatenate([rhs, upper_b])
        # Solved in units of the forces' size, (f~, s) = scale (y, t) (scale 1 N up to
        # max_normal_force): Clarabel, whose tolerances are absolute, otherwise calls a lost
        # grasp's problem (loads of 1e7 N) infeasible, which it never is (f~ = 0 with a low
        # enough s is feasible).
        scale = max(1.0, float(np.abs(rhs).max()) / self.settings.max_normal_force)
        # The maximum margin is often attained on a whole face (directions of f~ that do not
        # change the limiting contact): a small quadratic term picks its least-norm point
        # instead of the face's analytic centre that an interior-point method returns (small in
        # the scaled units: against the margins whatever the loads).
        sol = solve_conic(q, np.vstack([A, upper_A]), rhs / scale,
                          [*blocks, Cone("nonnegative", upper_A.shape[0])],
                          P=_MARGIN_REGULARISATION * np.eye(b + 1))
        # Clarabel's reduced-accuracy success is good enough for a fallback whose constraints
        # hold (its margins are evaluated again): better than stopping a run.
        if not (sol.found or (sol.status == "AlmostSolved"
                              and sol.constraint_violation <= CONE_RESIDUAL_TOL)):
            raise SolverError(f"the maximum-margin problem was not solved ({sol.status})")
        return replace(sol, x=sol.x * scale, objective=sol.objective * scale,
                       constraint_violation=sol.constraint_violation * scale)

    # ------------------------------------------------------------------ results
    def _infeasible(self, state, mu, cones, force_map, best: ConicSolution, time, names):
        b = force_map.F.shape[1]
        design = cones.margins_per_contact(force_map.forces(best.x[:b]), state.normals.shape[0])
        if design.min() >= -FEASIBILITY_TOL:
            # Feasible after all: the criterion's solve failed numerically, not the cones.
            warnings.warn(
                f"the {self.settings.criterion!r} problem was not solved on a feasible problem; "
                "using the maximum-margin solution", FrictionFallbackWarning, stacklevel=3)
            return self._finish(state, mu, cones, force_map, best.x[:b], best, "margin",
                                fallback=True)
        failing = _failing(design)
        if not self.settings.fallback:
            raise InfeasibleInternalForces(failing, time, design.tolist(), names)
        # No instant in the text, so that Python shows it once per place rather than every step.
        warnings.warn(
            f"internal forces infeasible for {_contact_list(failing, names)}; using the "
            "maximum-margin solution", FrictionFallbackWarning, stacklevel=3)
        return self._finish(state, mu, cones, force_map, best.x[:b], best, "margin",
                            fallback=True)

    @staticmethod
    def _finish(state, mu, cones, force_map, f_tilde, sol, criterion, fallback=False):
        f = force_map.forces(f_tilde)
        return InternalForceSolution(
            f_tilde=f_tilde,
            f=f,
            margins=friction_margins(state.normals, state.tangents, f, mu),
            design_margins=cones.margins_per_contact(f, state.normals.shape[0]),
            criterion=criterion,
            fallback=fallback,
            solution=sol,
        )


def _socp_rows(cones: SecondOrderCones, F: np.ndarray, f0: np.ndarray, *,
               margin_column: bool) -> tuple[np.ndarray, np.ndarray, list[Cone]]:
    """Rows A z + s = b of the exact cones in z = f~ (or z = (f~, s) with ``margin_column``):
    per contact (mu_s n_i - s, t_i) in a second-order cone, then n_i - f_min - s >= 0."""
    L, b = cones.mu.size, F.shape[1]
    d = cones.tangent_rows.shape[1] + 1
    extra = 1 if margin_column else 0
    rows, rhs, blocks = [], [], []
    for i in range(L):
        N, T, mu_s = cones.normal_rows[i], cones.tangent_rows[i], cones.mu[i]
        cone_A = np.zeros((d, b + extra))
        cone_A[0, :b] = -mu_s * (N @ F)
        cone_A[1:, :b] = -(T @ F)
        if margin_column:
            cone_A[0, b] = 1.0
        rows.append(cone_A)
        rhs.append(np.concatenate([[mu_s * (N @ f0)], T @ f0]))
        blocks.append(Cone("second_order", d))
    normal_A = np.hstack([-(cones.normal_rows @ F), np.ones((L, extra))])
    rows.append(normal_A)
    rhs.append(cones.normal_rows @ f0 - cones.min_normal_force)
    blocks.append(Cone("nonnegative", L))
    return np.vstack(rows), np.concatenate(rhs), blocks


def _failing(design: np.ndarray) -> list[int]:
    return [int(i) for i in np.nonzero(design < -FEASIBILITY_TOL)[0]]


def _contact_list(indices: Sequence[int], names: Sequence[str] | None) -> str:
    if names is None:
        return f"contacts {list(indices)}"
    return "contacts " + ", ".join(f"{names[i]} (index {i})" for i in indices)
