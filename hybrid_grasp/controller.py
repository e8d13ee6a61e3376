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
see :func:`hybrid_grasp.spatial.pose_error`, and the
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

import functools
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from . import compiled_control, validation
from .closure import BACKENDS, DEFAULT_RTOL, decompose
from .dynamics import reduced_dynamics
from .exceptions import (
    ConfigurationError,
    DecompositionError,
    GraspDimensionChange,
    HyperstaticGraspError,
    UnreachableMotionWarning,
)
from .grasp import Grasp
from .internal_forces import InternalForceOptimizer, InternalForceSolution, internal_force_map
from .inverse_kinematics import solve_hand_configuration
from .spatial import pose_coordinates, pose_error
from .subspaces import align_basis
from .trajectory import Motion

#: A desired motion component outside the SAFC above this (relative) triggers a warning.
UNREACHABLE_TOL = 1e-6
LAMBDA_CHOICES = ("ext", "paper")
DESIGN_MODES = ("online", "offline")


@dataclass(frozen=True)
class ControllerSettings:
    """Gains and options of the hybrid closure controller (validated on construction).

    Attributes:
        K_P: position gain of the motion servo (45) [1/s^2]: a number, a diagonal (a~,) or a
            matrix (a~, a~); finite, non-negative diagonal.
        K_V: velocity gain of the motion servo (45) [1/s], of the same forms.
        K_I: gain of the internal-force servo (46) [1/s]: number, diagonal (b,) or (b, b), b the
            number of columns of the chosen Lambda (b' for ``"ext"``).
        period: control period [s] (zero-order hold between samples).
        lambda_choice: ``"ext"`` (Lambda_ext, default) or ``"paper"`` (eq. (33)).
        design_mode: ``"online"`` (optimise the internal forces at every step at the measured state
            with the commanded u_p) or ``"offline"`` (along the desired trajectory, before the run).
        external_wrench: (D,) expected external wrench on the object [N, N m] that the design must
            resist (not compensated), or ``None``.
        posture_stiffness: stiffness K [1/s^2] of the posture task
            d_zeta_d = E_P11 (K (q0 - q) - D q') for redundant hands (0: d_zeta_d = 0).
        posture_damping: its damping D [1/s].
        least_norm: for hyperstatic grasps (ker J^T ∩ ker G_O != 0) predict and design with the
            least-norm contact forces; the law itself does not depend on this choice. Without it
            a hyperstatic grasp raises HyperstaticGraspError.
        rtol: rank tolerance of the decompositions.

    The gains' sizes are checked against the grasp when the controller is reset (where the
    decomposition that defines a~ and b is computed).
    """

    K_P: float | np.ndarray = 1e4
    K_V: float | np.ndarray = 100.0
    K_I: float | np.ndarray = 100.0
    period: float = 1e-3
    lambda_choice: str = "ext"
    design_mode: str = "online"
    external_wrench: tuple[float, ...] | None = None
    posture_stiffness: float = 0.0
    posture_damping: float = 0.0
    least_norm: bool = False
    rtol: float = DEFAULT_RTOL

    def __post_init__(self):
        values = {name: validation.gain(getattr(self, name), name) for name in ("K_P", "K_V",
                                                                                "K_I")}
        values["period"] = validation.duration(self.period, "period")
        validation.choice(self.lambda_choice, "lambda_choice", LAMBDA_CHOICES)
        validation.choice(self.design_mode, "design_mode", DESIGN_MODES)
        if self.external_wrench is not None:
            wrench = validation.vector(self.external_wrench, "external_wrench", (3, 6),
                                       what="a finite D-vector [N, N m] (D = 3 or 6)")
            values["external_wrench"] = tuple(wrench.tolist())
        for name in ("posture_stiffness", "posture_damping"):
            values[name] = validation.real(getattr(self, name), name, nonnegative=True)
        values["least_norm"] = validation.boolean(self.least_norm, "least_norm")
        values["rtol"] = validation.real(self.rtol, "rtol", low=0.0, high=1.0, low_open=True,
                                         high_open=True)
        for name, value in values.items():
            object.__setattr__(self, name, value)


def _part(name: str) -> functools.cached_property:
    """A :class:`ControlState` attribute read once from its ``parts``."""
    def read(self):
        return self.parts(name)

    read.__doc__ = f"The state's {name} (built on first access)."
    return functools.cached_property(read)


@dataclass(frozen=True, eq=False)
class ControlState:
    """Everything the law needs at one state: the aligned bases, and the grasp's state, its
    decomposition and the reduced dynamics (built on first access by ``parts``: the compiled
    step assembles them from the core's arrays only when asked for).

    Attributes:
        E_P2: (a~, D) aligned SAFC basis (rows); E_P1 = E_P2 G_OJ (a~, M).
        E_P11: (a - a~, M) basis of ker J (rows).
        Lambda: (M, b) aligned internal-force basis.
        parts: the part of that name at the state (``"grasp_state"``, ``"dec"``, ``"dyn"``,
            ``"orthogonality_residual"``, ``"J"``), called once per name.
        grasp_state: J, G_O, contact frames, M_q, h_q, M_Or, h_Or, c at the state.
        dec: the decomposition of (J, G_O).
        dyn: h~_q, h~_Or (eqs. (29), (34)).
        orthogonality_residual: ||E~_P2 Xi||_F of eq. (27) (the decomposition's).
        J: (Ld, M) the hand Jacobian (the grasp state's).
    """

    E_P2: np.ndarray
    E_P1: np.ndarray
    E_P11: np.ndarray
    Lambda: np.ndarray
    parts: Callable[[str], object] = field(repr=False)

    # (not annotated: attributes read from ``parts``, not fields)
    grasp_state = _part("grasp_state")
    dec = _part("dec")
    dyn = _part("dyn")
    orthogonality_residual = _part("orthogonality_residual")
    J = _part("J")

    @property
    def M_W(self) -> np.ndarray:
        """M_W (M, a~) of eq. (36): M_q E~_P1^T + (E~_P2 G_OJ)^+ E~_P2 M_Or E~_P2^T."""
        s = self.grasp_state
        return s.M_q @ self.E_P1.T + self.dec.motion_torque_map @ (s.M_Or @ self.E_P2.T)

    @property
    def Q(self) -> np.ndarray:
        """Q (M,) of eq. (36): h~_q + (E~_P2 G_OJ)^+ E~_P2 h~_Or."""
        return self.dyn.h_tilde_q + self.dec.motion_torque_map @ self.dyn.h_tilde_Or

    def required_wrench(self, u_p: np.ndarray) -> np.ndarray:
        """w_O = M_Or E~_P2^T u_p + h~_Or (D,): the finger wrench when zeta~'' = u_p [N, N m]."""
        return self.grasp_state.M_Or @ (self.E_P2.T @ u_p) + self.dyn.h_tilde_Or


def evaluate_state(grasp: Grasp, q, v, object_pose: pin.SE3, v_O, *, lambda_choice: str = "ext",
                   previous: ControlState | None = None, rtol: float = DEFAULT_RTOL,
                   backend: str = "compiled") -> ControlState:
    """The grasp's state, its decomposition, the reduced dynamics and the bases (aligned to
    ``previous``) at one state: one update of the grasp's data, one decomposition (by the
    compiled core, or by the readable reference with ``backend="python"``; see
    :func:`~hybrid_grasp.closure.decompose`)."""
    s = grasp.state(q, object_pose, v, v_O)
    dec = decompose(s.J, s.G_O, rtol=rtol, warn=previous is None, canonical=previous is None,
                    checked=True, backend=backend)
    E2 = dec.E_P2_tilde
    Lambda = dec.lambda_basis(lambda_choice)
    E11 = dec.E_P11
    if previous is not None:
        if E2.shape != previous.E_P2.shape or Lambda.shape != previous.Lambda.shape:
            raise GraspDimensionChange((previous.E_P2.shape[0], previous.Lambda.shape[1]),
                                       (E2.shape[0], Lambda.shape[1]))
        E2 = align_basis(E2.T, previous.E_P2.T).T
        Lambda = align_basis(Lambda, previous.Lambda)
        # E_P11 enters the law only through E_P11^T d_zeta_d with d_zeta_d = E_P11 (...): a
        # projector, so its basis needs no alignment.
    parts = {"grasp_state": s, "dec": dec, "dyn": reduced_dynamics(s, dec),
             "orthogonality_residual": dec.orthogonality_residual, "J": s.J}
    return ControlState(E2, E2 @ dec.G_OJ, E11, Lambda, parts.__getitem__)


@dataclass(frozen=True)
class ControlStep:
    """What one control step computed (all at the sampling instant t).

    t [s]; zeta, zeta_d [rad or m], zeta_dot, zeta_dot_d (a~,); u_p (a~,) [rad/s^2 or m/s^2];
    f_tilde_measured (the sensor reading at t, before the new torque), f_tilde_d, u_I (b,) [N m];
    d_zeta_d (dim ker J,); tau (M,) [N m]; f_predicted (Ld,) the contact forces the new torque
    produces if the model is exact [N]; design: the optimiser's solution (online mode);
    motion_outside_safc: the desired twist's and acceleration's largest component outside the
    SAFC at this state, relative to max(1, |vector|); state: the control state the law used.
    """

    t: float
    state: ControlState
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
    motion_outside_safc: float = 0.0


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

    The hand follows the object through
    :func:`~hybrid_grasp.inverse_kinematics.solve_hand_configuration` with least-norm joint
    velocities J^+ G_O^T v_d; u_p is the feedforward zeta~_d''.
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
        kinematic = grasp.state(q, desired.pose)
        v = np.linalg.lstsq(kinematic.J, kinematic.G_O.T @ desired.twist, rcond=None)[0]
        state = evaluate_state(grasp, q, v, desired.pose, desired.twist,
                               lambda_choice=lambda_choice, previous=previous)
        u_p = state.E_P2 @ desired.acceleration
        force_map = internal_force_map(state.dec, state.Lambda, state.required_wrench(u_p) - w_ext,
                                       least_norm=least_norm)
        solution = optimizer.solve(state.grasp_state, grasp.mu, force_map, time=float(t),
                                   torque_offset=state.M_W @ u_p + state.Q, names=grasp.names)
        torques.append(state.Lambda @ solution.f_tilde)
        solutions.append(solution)
        previous = state
    return OfflineDesign(np.asarray(times, float), np.array(torques), tuple(solutions))


class HybridClosureController:
    """The law (36) with servos (45)-(46) and the internal-force design of Sec. VII.

    Args:
        grasp: the grasp (hand, object, contacts at q0): the controller's own model of it.
        motion: the desired motion of Sigma_O: a :class:`~hybrid_grasp.trajectory.DesiredMotion`
            or any :class:`~hybrid_grasp.trajectory.Motion` (``at(t)`` and ``duration``).
        settings: the :class:`ControllerSettings` (gains, period, Lambda, design mode, ...).
        optimizer: the internal-force optimiser (default: contact-force norm, safety 0.8,
            minimum normal force 0.5 N).
        backend: ``"compiled"`` (the default): each step runs in the compiled core
            (:mod:`hybrid_grasp.compiled_control`) when it has the optimiser's kind of design
            (friction pyramids, ProxQP, the force or torque criterion), else in the reference;
            ``"python"``: the readable reference. :attr:`compiled` tells which runs.
        **options: fields of :class:`ControllerSettings` overriding ``settings``
            (``K_P=..., period=...``).

    Call it as ``tau = controller(t, state, f_measured)`` with ``state`` exposing ``hand_q``,
    ``hand_v``, ``object_pose`` and ``object_twist`` (as the simulator's states do), and
    ``f_measured`` (Ld,) the contact forces at the sampling instant [N]; or use :meth:`step`.
    """

    def __init__(self, grasp: Grasp, motion: Motion, settings: ControllerSettings | None = None,
                 *, optimizer: InternalForceOptimizer | None = None, backend: str = "compiled",
                 **options):
        if not isinstance(grasp, Grasp):
            raise ConfigurationError("grasp", grasp, "a Grasp")
        base = ControllerSettings() if settings is None else settings
        if not isinstance(base, ControllerSettings):
            raise ConfigurationError("settings", settings, "a ControllerSettings")
        self.settings = validation.replace_fields(base, options)
        wrench = self.settings.external_wrench
        if wrench is not None and len(wrench) != grasp.D:
            raise ConfigurationError("external_wrench", wrench,
                                     f"a finite {grasp.D}-vector [N, N m] for this grasp")
        if optimizer is not None and not isinstance(optimizer, InternalForceOptimizer):
            raise ConfigurationError("optimizer", optimizer, "an InternalForceOptimizer")
        self.grasp = grasp
        self.motion = motion
        self.optimizer = optimizer or InternalForceOptimizer()
        self.backend = validation.choice(backend, "backend", BACKENDS)
        #: whether the steps run in the compiled core (see ``backend``)
        self.compiled = (self.backend == "compiled"
                         and compiled_control.supports(self.optimizer.settings))
        self._core_model = compiled_control.grasp_model(grasp) if self.compiled else None
        self._core: compiled_control.CompiledControlStep | None = None
        self.external_wrench = np.zeros(grasp.D) if wrench is None else np.array(wrench)
        self.offline: OfflineDesign | None = None
        self.last: ControlStep | None = None
        self._previous: ControlState | None = None
        self._integral_torque = np.zeros(grasp.M)
        self._held_internal_torque: np.ndarray | None = None
        self._warned_unreachable = False
        self.motion_outside_safc = 0.0
        self.K_P = self.K_V = self.K_I = None

    @property
    def period(self) -> float:
        """The control period [s]."""
        return self.settings.period

    @property
    def lambda_choice(self) -> str:
        return self.settings.lambda_choice

    @property
    def design_mode(self) -> str:
        return self.settings.design_mode

    def reset(self, state=None) -> None:
        """Clear the integral and the basis history; check the grasp and size the gains at
        ``state`` (anything with ``hand_q`` and ``object_pose``; default q0 and the initial
        pose); run the offline design.

        Raises:
            DecompositionError: the paper's full-rank assumption fails at the state.
            HyperstaticGraspError: a hyperstatic grasp without ``least_norm``.
            ConfigurationError: a gain's size does not fit the grasp.
        """
        st, grasp = self.settings, self.grasp
        self._previous = None
        self._integral_torque = np.zeros(grasp.M)
        self._held_internal_torque = None
        self._warned_unreachable = False
        self.last = None
        if state is None:
            s = grasp.initial_state()
        else:
            s = grasp.state(state.hand_q, state.object_pose)
        dec = decompose(s.J, s.G_O, rtol=st.rtol)
        if dec.dims["rank_E_P2_G_OJ"] < dec.dims["a_tilde"]:
            raise DecompositionError("; ".join(dec.failed_assumptions))
        if dec.classes.hyperstatic and not st.least_norm:
            raise HyperstaticGraspError(dec.dims["dim_hyperstatic"])
        a_tilde, b = dec.dims["a_tilde"], dec.lambda_basis(st.lambda_choice).shape[1]
        self.K_P = validation.gain_matrix(st.K_P, a_tilde, "K_P")
        self.K_V = validation.gain_matrix(st.K_V, a_tilde, "K_V")
        self.K_I = validation.gain_matrix(st.K_I, b, "K_I")
        self.motion_outside_safc = self._check_trajectory(dec.E_P2_tilde)
        if st.design_mode == "offline" and self.offline is None:
            self.offline = design_offline(grasp, self.motion, self.optimizer,
                                          lambda_choice=st.lambda_choice,
                                          external_wrench=self.external_wrench,
                                          least_norm=st.least_norm)
        if self.compiled:
            self._core = compiled_control.CompiledControlStep(
                grasp, self._core_model, st, (self.K_P, self.K_V, self.K_I),
                self.external_wrench, self.optimizer.settings)

    def __call__(self, t: float, state, f_measured: np.ndarray) -> np.ndarray:
        step = self.step(t, state.hand_q, state.hand_v, state.object_pose, state.object_twist,
                         f_measured)
        return step.tau

    def step(self, t: float, q, v, object_pose: pin.SE3, v_O, f_measured) -> ControlStep:
        """One control step at the sampling instant t [s]; returns everything it computed.

        Args:
            t: the sampling instant [s].
            q: (nq,) hand configuration.
            v: (M,) joint velocities [rad/s].
            object_pose: world placement of Sigma_O.
            v_O: (D,) its twist, world-aligned.
            f_measured: (Ld,) contact forces by the fingers on the object at t, world axes [N].
        """
        if self.K_P is None:
            self.reset()
        f_measured = validation.vector(f_measured, "f_measured", self.grasp.Ld)
        if self.compiled:
            self.last = self._compiled_step(t, q, v, object_pose, v_O, f_measured)
        else:
            self.last = self._reference_step(t, q, v, object_pose, v_O, f_measured)
        return self.last

    def _reference_step(self, t, q, v, object_pose, v_O, f_measured) -> ControlStep:
        st, grasp, mode = self.settings, self.grasp, self.grasp.mode
        s = evaluate_state(grasp, q, v, object_pose, v_O, lambda_choice=st.lambda_choice,
                           previous=self._previous, rtol=st.rtol, backend=self.backend)
        gs = s.grasp_state
        E2, Lam = s.E_P2, s.Lambda
        desired = self.motion.at(t)
        e_pose = pose_error(desired.pose, gs.object_pose, mode)
        outside = self._warn_if_unreachable(_outside_safc(E2, desired), t)
        e_p = E2 @ e_pose
        zeta_dot = E2 @ gs.object_twist
        zeta_dot_d = E2 @ desired.twist
        u_p = E2 @ desired.acceleration + self.K_V @ (zeta_dot_d - zeta_dot) + self.K_P @ e_p
        w_O = s.required_wrench(u_p)
        d_zeta_d = self._posture(s)
        tau_motion = s.M_W @ u_p + s.Q + gs.M_q @ (s.E_P11.T @ d_zeta_d)
        design = None
        # The forces the command will produce, f = f0 + F u_I (exact when the model is), and
        # the map the design plans with, for the wrench w_O minus the expected external one.
        prediction = internal_force_map(s.dec, Lam, w_O, least_norm=st.least_norm)
        if st.design_mode == "online":
            planned = prediction if not self.external_wrench.any() else internal_force_map(
                s.dec, Lam, w_O - self.external_wrench, least_norm=st.least_norm)
            design = self.optimizer.solve(gs, grasp.mu, planned, time=t,
                                          torque_offset=tau_motion, names=grasp.names)
            f_tilde_d = design.f_tilde
        else:
            f_tilde_d = Lam.T @ self.offline.internal_torque(t)
        f_tilde = Lam.T @ (gs.J.T @ f_measured)
        # The reading at t_k is the response to the command of the period that just ended, so the
        # integral accumulates that period's error, f~_d(t_k-1) - f~(t_k): the left Riemann sum of
        # (46), zero at t_0. Both are kept as joint-torque vectors (basis-free).
        integral = Lam.T @ self._integral_torque
        if self._held_internal_torque is not None:  # at t_0 no period has ended: nothing to add
            integral = integral + (Lam.T @ self._held_internal_torque - f_tilde) * st.period
        self._integral_torque = Lam @ integral
        self._held_internal_torque = Lam @ f_tilde_d
        u_I = f_tilde_d + self.K_I @ integral
        tau = tau_motion + Lam @ u_I
        f_predicted = prediction.forces(u_I)
        zeta = E2 @ pose_coordinates(gs.object_pose, mode)
        self._previous = s
        return ControlStep(t, s, zeta, zeta + e_p, zeta_dot, zeta_dot_d, u_p, f_tilde,
                           f_tilde_d, u_I, d_zeta_d, tau, f_predicted, design, outside)

    def _compiled_step(self, t, q, v, object_pose, v_O, f_measured) -> ControlStep:
        """The step of :meth:`_reference_step` in the core (:mod:`~hybrid_grasp.compiled_control`),
        with the reference's checks, errors and warnings, in its order. Whatever raises after the
        core finished the step (a warning turned into an error) rolls the core back, so that
        nothing of a step that did not return stays committed, as in the reference."""
        st, grasp = self.settings, self.grasp
        q, pose, v, v_O = grasp.checked_state(q, object_pose, v, v_O)
        desired = self.motion.at(t)
        offline = None if st.design_mode == "online" else self.offline.internal_torque(t)
        record = self._core.step(q, v, pose, v_O, desired, f_measured, offline)
        outcome = record.outcome
        if outcome == "dimension_change":
            raise GraspDimensionChange((record.previous_a_tilde, record.previous_b),
                                       (record.E_P2.shape[0], record.Lambda.shape[1]))
        try:
            parts = compiled_control.StateParts(record, grasp, st.rtol, q, v,
                                                object_pose.copy(), v_O)
            state = ControlState(record.E_P2, record.E_P1, record.E_P11, record.Lambda, parts)
            if record.canonical:  # the first step: the reference's decomposition warnings
                state.dec.warn_if_doubtful(stacklevel=3)
            outside = self._warn_if_unreachable(record.outside_safc, t)
            if outcome == "hyperstatic":
                raise HyperstaticGraspError(record.dim_hyperstatic)
            if outcome == "inconsistent":
                raise DecompositionError(
                    f"no contact forces give these torques and this wrench (residual "
                    f"{record.inconsistency:.3e}): tau_c must lie in Im J^T and w_O - G_OJ "
                    "tau_c in Im Xi")
            design = None
            if outcome == "design_needed":  # the reference optimiser: its fallbacks and errors
                design = self.optimizer.solve(
                    compiled_control.ContactFrames.of(record, grasp), grasp.mu,
                    compiled_control.planned_force_map(record), time=t,
                    torque_offset=record.tau_motion, names=grasp.names)
                self._core.finish(record, design.f_tilde)
            r = self._core.results(record)
            if outcome == "done" and st.design_mode == "online":
                design = compiled_control.design_solution(record, r,
                                                          self.optimizer.settings.criterion)
            return ControlStep(t, state, r["zeta"], r["zeta_d"], r["zeta_dot"], r["zeta_dot_d"],
                               r["u_p"], r["f_tilde_measured"], r["f_tilde_d"], r["u_I"],
                               r["d_zeta_d"], r["tau"], r["f_predicted"], design, outside)
        except BaseException:
            if record.outcome == "done":  # the core committed the step: undo it
                self._core.rollback()
            raise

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
            "motion_outside_safc": np.array([last.motion_outside_safc]),
            **({} if last.design is None else {
                "design_fallback": np.array([float(last.design.fallback)]),
                "design_margin": np.array([float(np.min(last.design.design_margins))]),
            }),
        }

    def _posture(self, s: ControlState) -> np.ndarray:
        st = self.settings
        k = s.E_P11.shape[0]
        if k == 0 or (st.posture_stiffness == 0.0 and st.posture_damping == 0.0):
            return np.zeros(k)
        gs = s.grasp_state
        error = pin.difference(self.grasp.hand.model, gs.q, self.grasp.q0)
        return s.E_P11 @ (st.posture_stiffness * error - st.posture_damping * gs.v)

    def _check_trajectory(self, E2: np.ndarray, samples: int = 51) -> float:
        """Largest component of the desired twist outside the SAFC at q0 along the whole motion,
        relative to max(1, |twist|); warns once, before the run, when it exceeds UNREACHABLE_TOL."""
        worst, when = 0.0, 0.0
        for t in np.linspace(0.0, self.motion.duration, samples):
            relative = _outside(E2, self.motion.at(float(t)).twist)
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

    def _warn_if_unreachable(self, relative: np.ndarray, t: float) -> float:
        """The largest of the desired twist's and acceleration's relative parts outside the SAFC
        now (``relative`` (2,), :func:`_outside_safc`); warns (once per run) when it exceeds
        UNREACHABLE_TOL."""
        twist, acceleration = relative.tolist()
        worst = max(twist, acceleration)
        if worst > UNREACHABLE_TOL and not self._warned_unreachable:
            label = "velocity" if twist >= acceleration else "acceleration"
            warnings.warn(
                f"at t = {t:.4f} s the desired {label} has a relative component {worst:.3e} "
                "outside the SAFC; it is not achievable and is ignored",
                UnreachableMotionWarning,
                stacklevel=4,
            )
            self._warned_unreachable = True
        return worst


def _outside_safc(E2: np.ndarray, desired) -> np.ndarray:
    """The desired twist's and acceleration's parts outside the SAFC (2,), each relative to
    max(1, |vector|)."""
    vectors = np.column_stack([desired.twist, desired.acceleration])  # (D, 2)
    # E2's rows are orthonormal: |v - E2^T E2 v|^2 = |v|^2 - |E2 v|^2
    length2 = (vectors * vectors).sum(axis=0)
    inside = E2 @ vectors
    outside2 = np.maximum(length2 - (inside * inside).sum(axis=0), 0.0)
    return np.sqrt(outside2 / np.maximum(1.0, length2))


def _outside(E2: np.ndarray, vector: np.ndarray) -> float:
    """|component of a twist-like vector (D,) outside the SAFC| / max(1, |vector|)."""
    outside = vector - E2.T @ (E2 @ vector)
    return float(np.linalg.norm(outside) / max(1.0, float(np.linalg.norm(vector))))
