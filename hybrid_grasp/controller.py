"""The hybrid active/passive closure controller: the law (36) with the servos (45) and (46).

    tau = M_W u_p + Lambda u_I + Q + M_q E_P11^T d_zeta_d                                   (36)
    M_W = M_q E~_P1^T + (E~_P2 G_OJ)^+ E~_P2 M_Or E~_P2^T,   Q = h~_q + (E~_P2 G_OJ)^+ E~_P2 h~_Or
    u_p = zeta~_d'' + K_V (zeta~_d' - zeta~') + K_P (zeta~_d - zeta~)                        (45)
    u_I = f~_d + K_I int (f~_d - f~) dt                                                      (46)

Under this law the closed loop decouples: zeta~'' = u_p, zeta^'' = d_zeta_d (43) and f~ = u_I (44),
for the paper's Lambda (eq. (33)) *and* for Lambda_ext. Why (44) holds for Lambda_ext: the law gives
tau_c = (E~_P2 G_OJ)^+ E~_P2 w_O + Lambda u_I exactly (see :mod:`hybrid_grasp.internal_forces`).
Im (E~_P2 G_OJ)^+ = Im (E~_P2 G_OJ)^T lies in Im J^T, and Lambda_ext = Im J^T ∩ ker(E~_P2 G_OJ) is
its orthogonal complement there.
So Lambda^T (E~_P2 G_OJ)^+ = 0 for any Lambda inside ker(E~_P2 G_OJ),
and f~ = Lambda^T J^T f = Lambda^T tau_c = u_I. The paper's proof instead uses Lambda^T G_OJ^+ = 0,
which holds only for Lambda ⊂ ker G_OJ (eq. (33)).

Coordinates: zeta~' = E~_P2 v_O; zeta~'' = E~_P2 v_O' (:mod:`hybrid_grasp.dynamics`). The position
error is e_p = E~_P2 (pose error of Sigma_O),
see :func:`hybrid_grasp.trajectory.pose_error`, and the
reported zeta~ = E~_P2 (pose coordinates), so zeta~_d - zeta~ = e_p. Bases are recomputed at every
control step and aligned to the previous step's (:func:`hybrid_grasp.subspaces.align_basis`) so that
zeta~ and f~ are continuous. The integral of (46) is kept as a joint-torque vector Lambda int(.)
so that it survives the slow rotation of Lambda along the motion.

The measured internal force is f~ = Lambda^T J^T f (Lambda orthonormal, so Lambda^+ = Lambda^T),
from the contact forces f the force sensors (the simulator) report at the sampling instant t_k. That
reading is the response to the torque held over [t_k-1, t_k], so the sampled integral of (46)
accumulates (f~_d(t_k-1) - f~(t_k)) T: the error of the period that just ended. With the plant
decoupled (f~ = u_I) this error obeys e_k+1 = (1 - K_I T) e_k, the discrete form of (48), whatever
f~_d does; comparing the reading with the *new* f~_d(t_k) instead would add a one-period lag error
proportional to the rate of f~_d.
"""

from __future__ import annotations

import numbers
import warnings
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .closure import DEFAULT_RTOL, ClosureDecomposition, decompose
from .contacts import ContactKinematics, Grasp
from .dynamics import GraspDynamics, grasp_dynamics
from .exceptions import (
    ConfigurationError,
    DecompositionError,
    HyperstaticGraspError,
    ShapeError,
    UnreachableMotionWarning,
)
from .internal_forces import (
    InternalForceOptimizer,
    InternalForceSolution,
    contact_forces,
    controlled_torque,
    internal_force_map,
)
from .subspaces import align_basis
from .trajectory import Motion, pose_coordinates, pose_error, solve_hand_configuration

#: A desired motion component outside the SAFC above this (relative) triggers a warning.
UNREACHABLE_TOL = 1e-6


def gain_matrix(value, n: int, name: str) -> np.ndarray:
    """A gain (n, n) from a scalar, a diagonal (n,) or a matrix (n, n)."""
    array = np.asarray(value, float)
    if array.ndim == 0:
        return float(array) * np.eye(n)
    if array.shape == (n,):
        return np.diag(array)
    if array.shape == (n, n):
        return array.copy()
    raise ShapeError(
        f"{name} must be a scalar, a {n}-vector or a {n}x{n} matrix, got shape {array.shape}"
    )


@dataclass(frozen=True)
class GraspState:
    """Everything the law needs at one state: contact layer, decomposition, dynamics, aligned bases.

    Attributes:
        kin, dec, dyn: contact layer, decomposition and dynamics terms at the state.
        E_P2: (a~, D) aligned SAFC basis (rows); E_P1 = E_P2 G_OJ (a~, M).
        E_P11: (a - a~, M) aligned basis of ker J (rows).
        Lambda: (M, b) aligned internal-force basis.
    """

    kin: ContactKinematics
    dec: ClosureDecomposition
    dyn: GraspDynamics
    E_P2: np.ndarray
    E_P1: np.ndarray
    E_P11: np.ndarray
    Lambda: np.ndarray

    @property
    def M_W(self) -> np.ndarray:
        """M_W (M, a~) of eq. (36): M_q E~_P1^T + (E~_P2 G_OJ)^+ E~_P2 M_Or E~_P2^T."""
        dyn = self.dyn
        return dyn.M_q @ self.E_P1.T + self.dec.motion_torque_map @ (dyn.M_Or @ self.E_P2.T)

    @property
    def Q(self) -> np.ndarray:
        """Q (M,) of eq. (36): h~_q + (E~_P2 G_OJ)^+ E~_P2 h~_Or."""
        return self.dyn.h_tilde_q + self.dec.motion_torque_map @ self.dyn.h_tilde_Or

    def required_wrench(self, u_p: np.ndarray) -> np.ndarray:
        """w_O = M_Or E~_P2^T u_p + h~_Or (D,): the finger wrench when zeta~'' = u_p [N, N m]."""
        return self.dyn.M_Or @ (self.E_P2.T @ u_p) + self.dyn.h_tilde_Or


def evaluate_state(grasp: Grasp, q, v, object_pose: pin.SE3, v_O, *, lambda_choice: str = "ext",
                   previous: GraspState | None = None, rtol: float = DEFAULT_RTOL) -> GraspState:
    """Contact layer, decomposition, dynamics and bases (aligned to ``previous``) at one state."""
    kin = grasp.kinematics(q, object_pose)
    dec = decompose(kin.J, kin.G_O, rtol=rtol, warn=previous is None, canonical=previous is None)
    E2 = dec.E_P2_tilde
    Lambda = dec.lambda_basis(lambda_choice)
    E11 = dec.E_P11
    if previous is not None:
        if E2.shape != previous.E_P2.shape or Lambda.shape != previous.Lambda.shape:
            raise DecompositionError(
                f"the grasp changed its dimensions (a~ {previous.E_P2.shape[0]} -> {E2.shape[0]}, "
                f"b {previous.Lambda.shape[1]} -> {Lambda.shape[1]}): a singular configuration"
            )
        E2 = align_basis(E2.T, previous.E_P2.T).T
        Lambda = align_basis(Lambda, previous.Lambda)
        # E_P11 enters the law only through E_P11^T d_zeta_d with d_zeta_d = E_P11 (...): a
        # projector, so its basis needs no alignment.
    dyn = grasp_dynamics(grasp, kin, dec, q, v, object_pose, v_O)
    return GraspState(kin, dec, dyn, E2, E2 @ dec.G_OJ, E11, Lambda)


@dataclass(frozen=True)
class ControlStep:
    """What one control step computed (all at the sampling instant t).

    t [s]; state: the grasp state the law used; zeta, zeta_d [rad or m], zeta_dot, zeta_dot_d
    (a~,); u_p (a~,) [rad/s^2 or m/s^2]; f_tilde_measured (the sensor reading at t, before the new
    torque), f_tilde_d, u_I (b,) [N m]; d_zeta_d (dim ker J,); tau (M,) [N m]; f_predicted (Ld,)
    the contact forces the new torque produces if the model is exact [N]; design: the optimiser's
    solution (online mode).
    """

    t: float
    state: GraspState
    zeta: np.ndarray
    zeta_d: np.ndarray
    zeta_dot: np.ndarray
    zeta_dot_d: np.ndarray
    u_p: np.ndarray
    f_tilde_measured: np.ndarray
    f_tilde_d: np.ndarray
    u_I: np.ndarray
    d_zeta_d: np.ndarray
    tau: np.ndarray
    f_predicted: np.ndarray
    design: InternalForceSolution | None = field(default=None)


@dataclass(frozen=True)
class OfflineDesign:
    """Internal forces designed along the desired trajectory (offline mode of eq. (51)).

    Attributes:
        times: (N,) sample instants [s].
        internal_torques: (N, M) Lambda f~_d at each sample [N m] (basis-independent, so the
            controller re-expresses it in its own Lambda at run time).
        solutions: the optimiser's solution at each sample.
    """

    times: np.ndarray
    internal_torques: np.ndarray
    solutions: tuple[InternalForceSolution, ...]

    def internal_torque(self, t: float) -> np.ndarray:
        """Lambda f~_d (M,) at time t, linearly interpolated (held outside the samples)."""
        return np.array([np.interp(t, self.times, column) for column in self.internal_torques.T])


def design_offline(grasp: Grasp, motion: Motion, optimizer: InternalForceOptimizer, *,
                   lambda_choice: str = "ext", times: np.ndarray | None = None,
                   external_wrench: np.ndarray | None = None,
                   least_norm: bool = False) -> OfflineDesign:
    """Solve (51) along the desired trajectory, assuming the object follows it exactly.

    The hand follows the object through :func:`~hybrid_grasp.trajectory.solve_hand_configuration`
    with least-norm joint velocities J^+ G_O^T v_d; u_p is the feedforward zeta~_d''.
    Raises InfeasibleInternalForces (with the instant) when a sample has no feasible f~.
    """
    if times is None:
        times = np.linspace(0.0, motion.duration, 101)
    q = grasp.q0
    previous = None
    torques, solutions = [], []
    w_ext = np.zeros(grasp.D) if external_wrench is None else np.asarray(external_wrench, float)
    for t in times:
        desired = motion.at(float(t))
        q = solve_hand_configuration(grasp, q, desired.pose)
        kin = grasp.kinematics(q, desired.pose)
        v = np.linalg.lstsq(kin.J, kin.G_O.T @ desired.twist, rcond=None)[0]
        state = evaluate_state(grasp, q, v, desired.pose, desired.twist,
                               lambda_choice=lambda_choice, previous=previous)
        u_p = state.E_P2 @ desired.acceleration
        force_map = internal_force_map(state.dec, state.Lambda, state.required_wrench(u_p) - w_ext,
                                       least_norm=least_norm)
        previous_qp = solutions[-1].qp if solutions and not solutions[-1].fallback else None
        solution = optimizer.solve(
            state.kin, grasp.mu, force_map, time=float(t), torque_offset=state.M_W @ u_p + state.Q,
            active_set=previous_qp.active_set if previous_qp is not None else None)
        torques.append(state.Lambda @ solution.f_tilde)
        solutions.append(solution)
        previous = state
    return OfflineDesign(np.asarray(times, float), np.array(torques), tuple(solutions))


class HybridClosureController:
    """The law (36) with servos (45)-(46) and the internal-force design of Sec. VII.

    Args:
        grasp: the grasp (hand, object, contacts at q0).
        motion: the desired motion of Sigma_O: a :class:`~hybrid_grasp.trajectory.DesiredMotion`
            or any :class:`~hybrid_grasp.trajectory.Motion` (``at(t)`` and ``duration``).
        K_P, K_V: (a~ x a~) gains [1/s^2], [1/s] (scalar, diagonal or matrix).
        K_I: (b x b) integral gain [1/s].
        period: control period [s] (zero-order hold between samples).
        lambda_choice: ``"ext"`` (Lambda_ext, default) or ``"paper"`` (eq. (33)).
        optimizer: the internal-force optimiser (default: contact-force norm, safety 0.8,
            minimum normal force 0.5 N).
        design_mode: ``"online"`` (optimise at every step at the measured state with the commanded
            u_p) or ``"offline"`` (along the desired trajectory, before the run).
        external_wrench: (D,) expected external wrench on the object [N, N m], designed for, not
            compensated.
        posture_stiffness, posture_damping: gains [1/s^2], [1/s] of the posture task
            d_zeta_d = E_P11 (K (q0 - q) - D q') for redundant hands (0: d_zeta_d = 0).
        least_norm: for hyperstatic grasps (ker J^T ∩ ker G_O != 0, e.g. more than M + D contact
            rows) predict and design with the least-norm contact forces; the law itself does not
            depend on this choice. Without it a hyperstatic grasp raises HyperstaticGraspError.
        rtol: rank tolerance of the decompositions.

    Call it as ``tau = controller(t, state, f_measured)`` with ``state`` exposing ``hand_q``,
    ``hand_v``, ``object_pose`` and ``object_twist`` (as the simulator's states do), and
    ``f_measured`` (Ld,) the contact forces at the sampling instant [N].
    """

    def __init__(self, grasp: Grasp, motion: Motion, *, K_P=1e4, K_V=100.0, K_I=100.0,
                 period: float = 1e-3, lambda_choice: str = "ext",
                 optimizer: InternalForceOptimizer | None = None, design_mode: str = "online",
                 external_wrench=None, posture_stiffness: float = 0.0,
                 posture_damping: float = 0.0, least_norm: bool = False,
                 rtol: float = DEFAULT_RTOL):
        if design_mode not in ("online", "offline"):
            raise ConfigurationError("design_mode", design_mode, "'online' or 'offline'")
        if lambda_choice not in ("ext", "paper"):
            raise ConfigurationError("lambda_choice", lambda_choice, "'ext' or 'paper'")
        if isinstance(period, bool) or not isinstance(period, numbers.Real) \
                or not np.isfinite(period) or period <= 0:
            raise ConfigurationError("period", period, "a finite number > 0 [s]")
        for name, gain in (("K_P", K_P), ("K_V", K_V), ("K_I", K_I)):
            array = np.asarray(gain, float)
            diagonal = array if array.ndim < 2 else np.diag(array) if array.ndim == 2 else None
            if diagonal is None or not np.all(np.isfinite(array)) or np.any(diagonal < 0):
                raise ConfigurationError(name, gain, "a number, vector or matrix, finite, with a "
                                         "non-negative diagonal")
        wrench = (np.zeros(grasp.D) if external_wrench is None
                  else np.asarray(external_wrench, float))
        if wrench.shape != (grasp.D,) or not np.all(np.isfinite(wrench)):
            raise ConfigurationError("external_wrench", external_wrench,
                                     f"a finite {grasp.D}-vector [N, N m]")
        self.grasp = grasp
        self.motion = motion
        self.period = float(period)
        self.lambda_choice = lambda_choice
        self.optimizer = optimizer or InternalForceOptimizer()
        self.design_mode = design_mode
        self.external_wrench = wrench
        self.posture_stiffness = float(posture_stiffness)
        self.posture_damping = float(posture_damping)
        self.least_norm = bool(least_norm)
        self.rtol = rtol
        self._gains = (K_P, K_V, K_I)
        self.offline: OfflineDesign | None = None
        self.last: ControlStep | None = None
        self._previous: GraspState | None = None
        self._integral_torque = np.zeros(grasp.M)
        self._held_internal_torque: np.ndarray | None = None
        self._warned_unreachable = False
        self.motion_outside_safc = 0.0
        self.K_P = self.K_V = self.K_I = None

    def reset(self, state=None) -> None:
        """Clear the integral and the basis history; size the gains; run the offline design."""
        self._previous = None
        self._integral_torque = np.zeros(self.grasp.M)
        self._held_internal_torque = None
        self._warned_unreachable = False
        self.last = None
        kin = self.grasp.kinematics(self.grasp.q0)
        dec = decompose(kin.J, kin.G_O, rtol=self.rtol)
        if dec.dims["rank_E_P2_G_OJ"] < dec.dims["a_tilde"]:
            raise DecompositionError("; ".join(dec.failed_assumptions))
        if dec.classes.hyperstatic and not self.least_norm:
            raise HyperstaticGraspError(dec.dims["dim_hyperstatic"])
        a_tilde, b = dec.dims["a_tilde"], dec.lambda_basis(self.lambda_choice).shape[1]
        K_P, K_V, K_I = self._gains
        self.K_P = gain_matrix(K_P, a_tilde, "K_P")
        self.K_V = gain_matrix(K_V, a_tilde, "K_V")
        self.K_I = gain_matrix(K_I, b, "K_I")
        self.motion_outside_safc = self._check_trajectory(dec.E_P2_tilde)
        if self.design_mode == "offline" and self.offline is None:
            self.offline = design_offline(self.grasp, self.motion, self.optimizer,
                                          lambda_choice=self.lambda_choice,
                                          external_wrench=self.external_wrench,
                                          least_norm=self.least_norm)

    def __call__(self, t: float, state, f_measured: np.ndarray) -> np.ndarray:
        step = self.step(t, state.hand_q, state.hand_v, state.object_pose, state.object_twist,
                         f_measured)
        return step.tau

    def step(self, t: float, q, v, object_pose: pin.SE3, v_O, f_measured) -> ControlStep:
        """One control step at the sampling instant t [s]; returns everything it computed.

        Args:
            q: (nq,) hand configuration; v: (M,) joint velocities [rad/s].
            object_pose: world placement of Sigma_O; v_O: (D,) its twist, world-aligned.
            f_measured: (Ld,) contact forces by the fingers on the object at t, world axes [N].
        """
        if self.K_P is None:
            self.reset()
        grasp, mode = self.grasp, self.grasp.mode
        v_O = np.asarray(v_O, float).reshape(-1)
        f_measured = np.asarray(f_measured, float).reshape(-1)
        if v_O.shape != (grasp.D,) or f_measured.shape != (grasp.Ld,):
            raise ShapeError(f"v_O must have {grasp.D} entries and f_measured {grasp.Ld}, got "
                             f"{v_O.shape} and {f_measured.shape}")
        s = evaluate_state(grasp, q, v, object_pose, v_O, lambda_choice=self.lambda_choice,
                           previous=self._previous, rtol=self.rtol)
        E2, Lam = s.E_P2, s.Lambda
        desired = self.motion.at(t)
        e_pose = pose_error(desired.pose, object_pose, mode)
        self._check_reachable(E2, desired, t)
        e_p = E2 @ e_pose
        zeta_dot = E2 @ v_O
        zeta_dot_d = E2 @ desired.twist
        u_p = E2 @ desired.acceleration + self.K_V @ (zeta_dot_d - zeta_dot) + self.K_P @ e_p
        w_O = s.required_wrench(u_p)
        d_zeta_d = self._posture(s, q, v)
        tau_motion = s.M_W @ u_p + s.Q + s.dyn.M_q @ (s.E_P11.T @ d_zeta_d)
        design = None
        if self.design_mode == "online":
            force_map = internal_force_map(s.dec, Lam, w_O - self.external_wrench,
                                           least_norm=self.least_norm)
            previous = self.last.design if self.last is not None else None
            guess = None
            if previous is not None and previous.qp is not None and not previous.fallback:
                guess = previous.qp.active_set
            design = self.optimizer.solve(s.kin, grasp.mu, force_map, time=t,
                                          torque_offset=tau_motion, active_set=guess)
            f_tilde_d = design.f_tilde
        else:
            f_tilde_d = Lam.T @ self.offline.internal_torque(t)
        f_tilde = Lam.T @ (s.kin.J.T @ f_measured)
        # The reading at t_k is the response to the command of the period that just ended, so the
        # integral accumulates that period's error, f~_d(t_k-1) - f~(t_k): the left Riemann sum of
        # (46), zero at t_0. Both are kept as joint-torque vectors (basis-free).
        integral = Lam.T @ self._integral_torque
        if self._held_internal_torque is not None:  # at t_0 no period has ended: nothing to add
            integral = integral + (Lam.T @ self._held_internal_torque - f_tilde) * self.period
        self._integral_torque = Lam @ integral
        self._held_internal_torque = Lam @ f_tilde_d
        u_I = f_tilde_d + self.K_I @ integral
        tau = tau_motion + Lam @ u_I
        tau_c = controlled_torque(s.dec, Lam, w_O, u_I)
        f_predicted = contact_forces(s.dec, tau_c, w_O, least_norm=self.least_norm)
        zeta = E2 @ pose_coordinates(object_pose, mode)
        self._previous = s
        self.last = ControlStep(t, s, zeta, zeta + e_p, zeta_dot, zeta_dot_d, u_p, f_tilde,
                                f_tilde_d, u_I, d_zeta_d, tau, f_predicted, design)
        return self.last

    def report(self) -> dict[str, np.ndarray]:
        """The latest step's zeta~, zeta~_d, u_p, f~, f~_d, u_I (for the simulator's records)."""
        last = self.last
        if last is None:
            return {}
        return {
            "zeta": last.zeta,
            "zeta_d": last.zeta_d,
            "zeta_dot": last.zeta_dot,
            "zeta_dot_d": last.zeta_dot_d,
            "u_p": last.u_p,
            "f_tilde_measured": last.f_tilde_measured,
            "f_tilde_d": last.f_tilde_d,
            "u_I": last.u_I,
            **({} if last.design is None else {
                "design_fallback": np.array([float(last.design.fallback)]),
                "design_margin": np.array([float(np.min(last.design.design_margins))]),
            }),
        }

    def _posture(self, s: GraspState, q, v) -> np.ndarray:
        k = s.E_P11.shape[0]
        if k == 0 or (self.posture_stiffness == 0.0 and self.posture_damping == 0.0):
            return np.zeros(k)
        model = self.grasp.hand.model
        error = pin.difference(model, q, self.grasp.q0)
        return s.E_P11 @ (self.posture_stiffness * error - self.posture_damping * np.asarray(v))

    def _check_trajectory(self, E2: np.ndarray, samples: int = 51) -> float:
        """Largest component of the desired twist outside the SAFC at q0 along the whole motion,
        relative to max(1, |twist|); warns once, before the run, when it exceeds UNREACHABLE_TOL."""
        worst, when = 0.0, 0.0
        for t in np.linspace(0.0, self.motion.duration, samples):
            twist = self.motion.at(float(t)).twist
            outside = np.linalg.norm(twist - E2.T @ (E2 @ twist))
            relative = float(outside / max(1.0, float(np.linalg.norm(twist))))
            if relative > worst:
                worst, when = relative, float(t)
        if worst > UNREACHABLE_TOL:
            warnings.warn(
                f"the desired motion leaves the SAFC: its twist has a component of up to "
                f"{worst:.3e} (at t = {when:.3f} s) that the hand cannot produce; only the SAFC "
                "component is tracked",
                UnreachableMotionWarning,
                stacklevel=3,
            )
            self._warned_unreachable = True
        return worst

    def _check_reachable(self, E2: np.ndarray, desired, t: float) -> None:
        if self._warned_unreachable:
            return
        for label, vector in (("velocity", desired.twist), ("acceleration", desired.acceleration)):
            outside = vector - E2.T @ (E2 @ vector)
            scale = max(1.0, float(np.linalg.norm(vector)))
            if np.linalg.norm(outside) > UNREACHABLE_TOL * scale:
                warnings.warn(
                    f"at t = {t:.4f} s the desired {label} has a component of norm "
                    f"{np.linalg.norm(outside):.3e} outside the SAFC; it is not achievable and is "
                    "ignored",
                    UnreachableMotionWarning,
                    stacklevel=3,
                )
                self._warned_unreachable = True
                return
