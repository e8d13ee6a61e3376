"""Forward simulation of the hand and the object as one closed-chain multibody system (Sec. VIII).

The model
    One Pinocchio model: the grasp's hand model (with its ``contact_<i>`` frames) plus the object
    as a body on a ``JointModelPlanar`` (planar mode: q = [x, y, cos th, sin th], v = [v_x, v_y,
    omega] in the body frame) or ``JointModelFreeFlyer`` (spatial mode: q = [x, y, z, qx, qy, qz,
    qw], v the body-frame twist) whose frame is Sigma_O (joint placement identity, body inertia
    ``RigidObject.spatial_inertia()``). Gravity is the hand's. Every contact is a bilateral
    point-coincidence constraint (``CONTACT_3D``) between the finger-link point and the object's
    material point, so the equations solved are eq. (12) for the hand, eq. (13) for the object and
    the no-slip constraint eq. (3) differentiated once:

        M_q q'' + h_q + J^T f = tau,    M_Or v_O' + h_Or = G_O f,
        J q'' + J' q' = G_O^T v_O' + omega x (omega x r_i)   (per contact, r_i = p_Ci - p_O).

    Pinocchio's ``constraintDynamics`` solves them (proximal iterations with damping
    ``proximal_mu`` = 1e-12, three iterations in practice; a planar model's z rows are identically
    zero and the damping keeps their multipliers at zero). Each constraint frame is attached to the
    finger link and world-aligned at the initial configuration; the multipliers ``data.lambda_c``
    are expressed in it (``ReferenceFrame.LOCAL``) and are the force applied **on the finger**
    (joint 1 of the constraint). Hence the force by finger i on the object, world axes, is
    f_i = -R_ci lambda_i, R_ci the constraint frame's rotation (verified against an independent KKT
    solve in ``tests/test_simulator.py``). The frames being fixed to the links, each contact's
    normal is constant in its frame, which makes the per-step friction check a matrix product.

Integration
    Classical RK4 (default) in its commutator-free Lie-group form (CF4, Celledoni, Marthinsen and
    Owren 2003) on the configuration manifold (``pin.integrate``, q (+) u = q exp(u)). The object's
    joint is a Lie group (SE(2) / SE(3), body-frame velocity) on which the naive update
    q (+) h (v1 + 2 v2 + 2 v3 + v4) / 6 is only second order; CF4 composes two exponentials instead,

        q2 = q (+) h/2 v1,   q3 = q (+) h/2 v2,   q4 = q2 (+) h (v3 - v1/2),
        q+ = (q (+) h (v1/4 + v2/6 + v3/6 - v4/12)) (+) h (-v1/12 + v2/6 + v3/6 + v4/4),

    with the usual RK4 stage velocities v_i and v+ = v + h (a1 + 2 a2 + 2 a3 + a4) / 6. For the
    hand's revolute and prismatic joints (a vector space) it is exactly classical RK4; on the
    object's joint it is fourth order (checked against a converged reference in the tests).
    ``"euler"`` is semi-implicit Euler: v+ = v + h a(q, v), q+ = q (+) h v+.

Projection (after every step)
    The integrators preserve the constraint only to their truncation error (semi-implicit Euler:
    O(h^2) per step). After each step the state is projected back: one Gauss-Newton step on the
    point coincidence, q <- q (+) dq with A dq = -phi(q), and the velocity onto the constraint
    tangent space, v <- v - dv with A dv = A v, both of least norm in the **mass metric**
    (dv = M^-1 A^T (A M^-1 A^T)^-1 A v, the velocity closest to v in kinetic energy, so the
    projection does not pump energy). A is the constraint Jacobian. Both solves reuse the KKT
    factorisation that ``constraintDynamics`` makes at the new state; in :meth:`Simulator.run` its
    accelerations also serve as the first RK4 stage of the next step (they are evaluated just before
    the correction, which moves the state by round-off only). If the position correction was not
    negligible (semi-implicit Euler), a second pass projects the velocity again at the corrected
    configuration. Drift therefore stays at round-off level.

Control
    A :class:`Controller` is sampled every ``controller.period`` (a multiple of dt) and its torque
    is held (zero-order hold). It receives the state at the sampling instant and ``f_measured``, the
    contact forces (Ld,) at that state under the torque held during the previous period (zero at
    t = 0), as a force sensor would report them. The friction cones are checked at every step
    (cheaply, with an inscribed polyhedral cone first); everything else is recorded at control
    instants only, into a :class:`~hybrid_grasp.results.SimulationResult`.
"""

from __future__ import annotations

import math
import sys
import time
import warnings
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
import pinocchio as pin

from .contacts import Grasp, tangent_basis
from .exceptions import ShapeError, SimulationError
from .hand import Mode
from .internal_forces import split_forces
from .results import SINGULAR_CONSTRAINT, SLIP, Event, SimulationResult
from .rigid_object import cross
from .trajectory import planar_angle

#: Default simulation time step [s] and control period [s].
DEFAULT_DT = 1e-4
DEFAULT_PERIOD = 1e-3
INTEGRATORS = ("rk4", "euler")

#: |v| above which the state is a runaway [SI units of v].
RUNAWAY_SPEED = 1e6
#: Relative singular-value threshold of the constraint-Jacobian rank decisions.
RANK_RTOL = 1e-8
#: Relative tolerance on "period is a multiple of dt".
_PERIOD_RTOL = 1e-9
#: Wall time [s] above which a run shows a progress bar (when stderr is a terminal).
_PROGRESS_MIN_SECONDS = 3.0


# ---------------------------------------------------------------------- state
@dataclass(frozen=True)
class StateLayout:
    """How a full (q, v) of the simulator's model splits into hand and object parts.

    Attributes:
        mode: ``"planar"`` or ``"spatial"``.
        hand_nq, hand_nv: sizes of the hand's configuration and velocity (the object's joint
            follows).
        object_height: planar mode: the constant z of Sigma_O [m] (0 for spatial).
    """

    mode: Mode
    hand_nq: int
    hand_nv: int
    object_height: float = 0.0

    def object_pose(self, q: np.ndarray) -> pin.SE3:
        """World placement of Sigma_O from a full configuration."""
        x = q[self.hand_nq :]
        if self.mode == "planar":
            c, s = x[2], x[3]
            R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            return pin.SE3(R, np.array([x[0], x[1], self.object_height]))
        return pin.XYZQUATToSE3(x)

    def object_q(self, pose: pin.SE3) -> np.ndarray:
        """The object joint's configuration for a pose of Sigma_O."""
        if self.mode == "planar":
            R = pose.rotation
            theta = math.atan2(R[1, 0], R[0, 0])
            return np.array([pose.translation[0], pose.translation[1], math.cos(theta),
                             math.sin(theta)])
        return pin.SE3ToXYZQUAT(pose)

    def object_twist(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """v_O (D,) in world-aligned axes from the object joint's body-frame velocity."""
        w = v[self.hand_nv :]
        if self.mode == "planar":
            c, s = q[self.hand_nq + 2], q[self.hand_nq + 3]
            return np.array([c * w[0] - s * w[1], s * w[0] + c * w[1], w[2]])
        R = self.object_pose(q).rotation
        return np.concatenate([R @ w[:3], R @ w[3:]])

    def object_body_velocity(self, q: np.ndarray, twist: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`object_twist`: the body-frame joint velocity of a world-aligned v_O."""
        R = self.object_pose(q).rotation
        if self.mode == "planar":
            lin = R[:2, :2].T @ twist[:2]
            return np.array([lin[0], lin[1], twist[2]])
        return np.concatenate([R.T @ twist[:3], R.T @ twist[3:]])


@dataclass(frozen=True, eq=False)
class SimState:
    """The state of the simulated system at time t (arrays read-only copies).

    Attributes:
        t: time [s].
        q: (nq,) configuration of the whole model (hand joints, then the object's joint).
        v: (nv,) velocity of the whole model (the object's part in its body frame).
        layout: how q and v split (set by the :class:`Simulator`).
    """

    t: float
    q: np.ndarray
    v: np.ndarray
    layout: StateLayout = field(repr=False, kw_only=True)

    def __post_init__(self):
        q = np.array(self.q, dtype=float).reshape(-1)
        v = np.array(self.v, dtype=float).reshape(-1)
        q.setflags(write=False)
        v.setflags(write=False)
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "v", v)
        object.__setattr__(self, "t", float(self.t))

    @property
    def hand_q(self) -> np.ndarray:
        """(hand nq,) the hand's configuration."""
        return self.q[: self.layout.hand_nq]

    @property
    def hand_v(self) -> np.ndarray:
        """(M,) the hand's joint velocities."""
        return self.v[: self.layout.hand_nv]

    @property
    def object_pose(self) -> pin.SE3:
        """World placement of Sigma_O."""
        return self.layout.object_pose(self.q)

    @property
    def object_twist(self) -> np.ndarray:
        """v_O (D,): velocity of Sigma_O's origin then angular velocity, world-aligned axes."""
        return self.layout.object_twist(self.q, self.v)


# ---------------------------------------------------------------------- controllers
@runtime_checkable
class Controller(Protocol):
    """What :meth:`Simulator.run` samples every ``period`` seconds (zero-order hold).

    Attributes:
        period: sampling period [s]; must be a multiple of the simulator's dt (1e-9 relative).
    """

    period: float

    def reset(self, state: SimState) -> None:
        """Called once before the run with the initial state."""

    def __call__(self, t: float, state: SimState, f_measured: np.ndarray) -> np.ndarray:
        """The joint torques (M,) [N m or N] to hold until the next sample.

        Args:
            t: the sampling instant [s].
            state: the state at t.
            f_measured: (Ld,) contact forces by the fingers on the object, world axes [N], at this
                state under the torque held during the previous period (zero at t = 0).
        """

    def report(self) -> dict[str, np.ndarray]:
        """Latest internal values to record (key -> array of fixed shape); may be empty."""


def _check_period(period) -> float:
    if isinstance(period, bool) or not isinstance(period, int | float) or not period > 0.0 \
            or not math.isfinite(period):
        raise SimulationError(f"controller period must be a finite number > 0 [s], got {period!r}")
    return float(period)


class ZeroTorque:
    """tau = 0 at every sample."""

    def __init__(self, period: float = DEFAULT_PERIOD):
        self.period = _check_period(period)
        self._zeros = np.zeros(0)

    def reset(self, state: SimState) -> None:
        self._zeros = np.zeros(state.layout.hand_nv)

    def __call__(self, t: float, state: SimState, f_measured: np.ndarray) -> np.ndarray:
        if self._zeros.shape[0] != state.layout.hand_nv:
            self.reset(state)
        return self._zeros.copy()

    def report(self) -> dict[str, np.ndarray]:
        return {}


class ConstantTorque:
    """A constant torque (M,) [N m or N] at every sample."""

    def __init__(self, tau, period: float = DEFAULT_PERIOD):
        tau = np.array(tau, dtype=float).reshape(-1)
        if not np.all(np.isfinite(tau)):
            raise ShapeError(f"constant torque must be finite, got {tau}")
        tau.setflags(write=False)
        self.tau = tau
        self.period = _check_period(period)

    def reset(self, state: SimState) -> None:
        if self.tau.shape != (state.layout.hand_nv,):
            raise ShapeError(
                f"constant torque has {self.tau.size} entries, the hand has {state.layout.hand_nv} "
                "joints"
            )

    def __call__(self, t: float, state: SimState, f_measured: np.ndarray) -> np.ndarray:
        return self.tau.copy()

    def report(self) -> dict[str, np.ndarray]:
        return {}


# ---------------------------------------------------------------------- helpers
class _Progress:
    """A one-line progress bar on a terminal's stderr (carriage return, no dependency)."""

    def __init__(self, stream, total_steps: int, end_time: float):
        self.stream = stream
        self.total = max(total_steps, 1)
        self.end_time = end_time
        self.last = 0.0

    def update(self, step: int, t: float, force: bool = False) -> None:
        now = time.perf_counter()
        if not force and now - self.last < 0.1:
            return
        self.last = now
        frac = min(step / self.total, 1.0)
        width = 30
        bar = "#" * int(round(frac * width))
        self.stream.write(f"\rsimulating [{bar:<{width}}] {frac * 100:5.1f}%  t = {t:.3f} / "
                          f"{self.end_time:.3f} s")
        self.stream.flush()

    def close(self, step: int, t: float) -> None:
        self.update(step, t, force=True)
        self.stream.write("\n")
        self.stream.flush()


# ---------------------------------------------------------------------- the simulator
class Simulator:
    """Forward dynamics of a grasp (hand + object + bilateral point contacts); see the module doc.

    Args:
        grasp: the grasp; its hand's mode and gravity, its object and contacts define the system.
        dt: simulation time step [s].
        integrator: ``"rk4"`` (commutator-free Lie-group RK4, default) or ``"euler"``
            (semi-implicit).
        proximal_mu: damping of Pinocchio's proximal constraint solver (1e-12 .. 1e-9).
        max_iterations: cap on its proximal iterations (3 are typical).

    Attributes:
        model: the Pinocchio model of hand + object (nq, nv); do not modify.
        layout: the :class:`StateLayout` of its states.
        object_joint: the object's joint index in ``model``.
    """

    def __init__(
        self,
        grasp: Grasp,
        *,
        dt: float = DEFAULT_DT,
        integrator: str = "rk4",
        proximal_mu: float = 1e-12,
        max_iterations: int = 20,
    ):
        if not isinstance(grasp, Grasp):
            raise SimulationError(f"expected a Grasp, got {type(grasp).__name__}")
        if isinstance(dt, bool) or not isinstance(dt, int | float) or not math.isfinite(dt) \
                or dt <= 0.0:
            raise SimulationError(f"dt must be a finite number > 0 [s], got {dt!r}")
        if integrator not in INTEGRATORS:
            raise SimulationError(f"integrator must be one of {', '.join(INTEGRATORS)}; "
                                  f"got {integrator!r}")
        if not (0.0 < proximal_mu < 1e-3):
            raise SimulationError(f"proximal_mu must be in (0, 1e-3), got {proximal_mu!r}")
        self.grasp = grasp
        self.dt = float(dt)
        self.integrator = integrator
        self.mode: Mode = grasp.mode
        self.L, self.d, self.D, self.M = grasp.L, grasp.d, grasp.D, grasp.M
        obj = grasp.object
        hand = grasp.hand
        pose = obj.pose
        if self.mode == "planar":
            R = pose.rotation
            if abs(R[2, 2] - 1.0) > 1e-12 or np.abs(R[2, :2]).max() > 1e-12:
                raise SimulationError("planar mode needs the object's rotation to be about z")
            layout = StateLayout("planar", hand.nq, hand.nv, float(pose.translation[2]))
            joint = pin.JointModelPlanar()
            placement = pin.SE3(np.eye(3), np.array([0.0, 0.0, layout.object_height]))
        else:
            layout = StateLayout("spatial", hand.nq, hand.nv)
            joint = pin.JointModelFreeFlyer()
            placement = pin.SE3.Identity()
        self.layout = layout

        model = grasp.model.copy()
        model.gravity.linear = np.array(hand.gravity, float)
        self.object_joint = model.addJoint(0, joint, placement, "object")
        model.appendBodyToJoint(self.object_joint, obj.spatial_inertia(), pin.SE3.Identity())
        joint_frame = model.addJointFrame(self.object_joint)
        model.addBodyFrame("object", self.object_joint, pin.SE3.Identity(), joint_frame)
        self.model = model
        self.data = model.createData()
        self.nq, self.nv = model.nq, model.nv
        self.nc = 3 * self.L  # rows of the constraint Jacobian (CONTACT_3D)

        q0 = np.concatenate([grasp.q0, layout.object_q(pose)])
        self._q0 = q0
        data0 = model.createData()
        pin.framesForwardKinematics(model, data0, q0)
        kin0 = grasp.kinematics(grasp.q0, pose)
        self._constraint_models = pin.StdVec_RigidConstraintModel()
        normals_c, tangents_c = [], []
        for i, frame_id in enumerate(grasp.frame_ids):
            frame = model.frames[frame_id]
            parent = frame.parentJoint
            # The constraint frame: at the contact point on the link, world-aligned at q0.
            oMi = data0.oMi[parent]
            rotation = oMi.rotation.T
            placement1 = pin.SE3(rotation, frame.placement.translation)
            placement2 = pin.SE3(np.eye(3), np.array(grasp.points_in_object[i], float))
            cm = pin.RigidConstraintModel(
                pin.ContactType.CONTACT_3D, model, parent, placement1, self.object_joint,
                placement2, pin.ReferenceFrame.LOCAL,
            )
            cm.name = f"contact_{i}"
            self._constraint_models.append(cm)
            # Constant in the constraint frame, which is world-aligned at q0.
            n = kin0.normals[i]
            normals_c.append(n)
            if self.mode == "planar":  # the in-plane tangent z x n, then z (unused)
                tangents_c.append([tangent_basis(n, 2)[0], np.array([0.0, 0.0, 1.0])])
            else:
                tangents_c.append(tangent_basis(n, 3))
        self._constraint_datas = pin.StdVec_RigidConstraintData()
        for cm in self._constraint_models:
            self._constraint_datas.append(cm.createData())
        self._cdatas = list(self._constraint_datas)
        pin.initConstraintDynamics(model, self.data, self._constraint_models,
                                   self._constraint_datas)
        self._settings = pin.ProximalSettings(1e-13, float(proximal_mu), int(max_iterations))

        def accel(q, v, tau_full, _cd=pin.constraintDynamics, _model=model, _data=self.data,
                  _models=self._constraint_models, _datas=self._constraint_datas,
                  _settings=self._settings):
            """Constrained accelerations a (nv,) (a new array) under full torques tau_full (nv,);
            leaves lambda_c, the constraint frames and the KKT factorisation at (q, v) in
            ``self.data``. A closure: the hot loop avoids attribute look-ups."""
            return _cd(_model, _data, q, v, tau_full, _models, _datas, _settings)

        self._accel = accel
        h = self.dt
        self._rk4_constants = (h, 0.5 * h, h * h / 2.0, h * h / 12.0, h * h / 4.0, h / 6.0, h / 3.0)

        # Friction data in the constraint frames (constant: the frames are fixed to the links).
        self._normals_c = np.array(normals_c)  # (L, 3)
        self._tangents_c = np.array(tangents_c, float)  # (L, 2, 3)
        self._mu = np.array(grasp.mu, float)
        # An inscribed polyhedral cone (planar: the exact 2-D cone): C f >= 0 => inside the cone.
        blocks = []
        k = 2 if self.mode == "planar" else 8
        for i in range(self.L):
            n, t1, t2 = self._normals_c[i], self._tangents_c[i, 0], self._tangents_c[i, 1]
            if self.mode == "planar":
                facets = [self._mu[i] * n - t1, self._mu[i] * n + t1]
            else:
                apothem = self._mu[i] * math.cos(math.pi / k)
                facets = [apothem * n - (math.cos(2 * math.pi * j / k) * t1
                                         + math.sin(2 * math.pi * j / k) * t2) for j in range(k)]
            block = np.zeros((k, self.nc))
            for r, facet in enumerate(facets):
                block[r, 3 * i : 3 * i + 3] = -facet  # applied to lambda = -f
            blocks.append(block)
        self._cone_inner = np.vstack(blocks)
        # Exact margins: f_n = N lambda (N holds -n_i^T), |f_i|^2 = S (lambda * lambda).
        self._normal_rows = np.zeros((self.L, self.nc))
        self._square_sum_rows = np.zeros((self.L, self.nc))
        for i in range(self.L):
            self._normal_rows[i, 3 * i : 3 * i + 3] = -self._normals_c[i]
            self._square_sum_rows[i, 3 * i : 3 * i + (2 if self.mode == "planar" else 3)] = 1.0

        # Buffers.
        self._rhs = np.zeros((self.nc + self.nv, 2))
        self._planar = self.mode == "planar"
        obj_slice = slice(layout.hand_nv, self.nv)
        self._obj = obj_slice
        self._initial_rank = self._constraint_rank(kin0.A_O)
        self._last_step = None  # (q, v, tau, a) after the last step(), to reuse its dynamics
        self._kin0 = kin0

    # ------------------------------------------------------------------ states
    def state(self, t: float, q, v) -> SimState:
        """A :class:`SimState` of this simulator's model (sizes checked)."""
        q = np.asarray(q, float).reshape(-1)
        v = np.asarray(v, float).reshape(-1)
        if q.shape != (self.nq,) or v.shape != (self.nv,):
            raise ShapeError(f"state needs q ({self.nq},) and v ({self.nv},), got {q.shape} and "
                             f"{v.shape}")
        return SimState(t, q, v, layout=self.layout)

    def initial_state(self, object_twist=None, hand_v=None) -> SimState:
        """The state at t = 0: the grasp's q0 and the object's pose, velocities made consistent.

        Args:
            object_twist: v_O (D,) world-aligned [m/s, rad/s], or ``None``.
            hand_v: (M,) joint velocities, or ``None``.

        With one of them given, the other is solved from the contact constraint
        J q' = G_O^T v_O (least squares); with both, the pair is projected onto the constraint in
        the mass metric. A UserWarning says when the given part had to change (it is not a motion
        the grasp allows).
        """
        q = self._q0.copy()
        v = np.zeros(self.nv)
        if object_twist is None and hand_v is None:
            return self.state(0.0, q, v)
        kin = self._kin0
        d_hand = None if hand_v is None else self._vector(hand_v, self.M, "hand_v")
        d_obj = None if object_twist is None else self._vector(object_twist, self.D, "object_twist")
        if d_hand is None:
            d_hand = np.linalg.lstsq(kin.J, kin.G_O.T @ d_obj, rcond=None)[0]
        if d_obj is None:
            d_obj = np.linalg.lstsq(kin.G_O.T, kin.J @ d_hand, rcond=None)[0]
        v[: self.M] = d_hand
        v[self._obj] = self.layout.object_body_velocity(q, d_obj)
        tau = np.zeros(self.nv)
        for _ in range(2):
            q, v, _, _ = self._project(q, v, tau)
        given = []
        if hand_v is not None:
            given.append(("hand_v", d_hand, v[: self.M]))
        if object_twist is not None:
            given.append(("object_twist", d_obj, self.layout.object_twist(q, v)))
        for name, wanted, got in given:
            if np.abs(wanted - got).max() > 1e-9 * max(1.0, np.abs(wanted).max()):
                warnings.warn(
                    f"initial {name} {np.array2string(wanted, precision=6)} is not a motion the "
                    f"grasp allows; projected to {np.array2string(got, precision=6)}",
                    UserWarning,
                    stacklevel=2,
                )
        return self.state(0.0, q, v)

    @staticmethod
    def _vector(value, size: int, name: str) -> np.ndarray:
        a = np.asarray(value, float).reshape(-1)
        if a.shape != (size,) or not np.all(np.isfinite(a)):
            raise ShapeError(f"{name} must be a finite vector of {size} entries, got {value!r}")
        return a

    # ------------------------------------------------------------------ dynamics
    def _torque(self, tau, step: int | None = None, t: float | None = None) -> np.ndarray:
        tau = np.asarray(tau, float).reshape(-1)
        if tau.shape != (self.M,):
            raise ShapeError(f"tau must have {self.M} entries (one per hand joint), got shape "
                             f"{tau.shape}")
        if not np.all(np.isfinite(tau)):
            raise SimulationError(f"non-finite torque {tau}", step=step, time=t)
        full = np.zeros(self.nv)
        full[: self.M] = tau
        return full

    def _forces(self, lam: np.ndarray) -> np.ndarray:
        """f (L, d): forces by the fingers on the object in world axes, from lambda (3L,) in the
        constraint frames of the state of the latest ``_accel`` call."""
        f = np.empty((self.L, 3))
        for i, cd in enumerate(self._cdatas):
            f[i] = -(cd.oMc1.rotation @ lam[3 * i : 3 * i + 3])
        return f[:, : self.d]

    def _project(self, q: np.ndarray, v: np.ndarray, tau_full: np.ndarray):
        """Project (q, v) onto the constraint (see the module doc). Returns (q, v, a, lambda), a and
        lambda evaluated under tau_full at the state of the last pass (before its correction).

        One pass is one Gauss-Newton step on the positions and one velocity projection, both with
        the KKT factorisation at the given q. A second pass runs when the position correction was
        not negligible (> 1e-10 in the tangent space; semi-implicit Euler, inconsistent inputs),
        so the velocity ends up projected at the corrected configuration.
        """
        rhs = self._rhs
        nc = self.nc
        for _ in range(3):
            a = self._accel(q, v, tau_full)
            lam = self.data.lambda_c.copy()
            for i, cd in enumerate(self._cdatas):
                rhs[3 * i : 3 * i + 3, 0] = cd.c1Mc2.translation  # = -phi_i, constraint frame
            jac = pin.getConstraintsJacobian(self.model, self.data, self._constraint_models,
                                             self._constraint_datas)
            rhs[:nc, 1] = jac @ v
            if self._planar:
                rhs[2:nc:3] = 0.0  # the z rows of a planar model are identically zero
            sol = self.data.constraint_chol.solve(rhs)
            dq = sol[nc:, 0]
            q = pin.integrate(self.model, q, dq)
            v = v - sol[nc:, 1]
            if float(dq @ dq) < 1e-20:
                break
        return q, v, a, lam

    def _rk4(self, q, v, tau_full, a1):
        """One commutator-free RK4 step (CF4, see the module doc); a1 = a(q, v).

        The CF4 increments, rewritten with v2 = v + h/2 a1, v3 = v + h/2 a2, v4 = v + h a3:
        q4 = q2 (+) (h/2 v + h^2/2 a2); first = c - h^2/12 a3, second = c + h^2/4 a3 with
        c = h/2 v + h^2/12 (a1 + a2).
        """
        h, hh, h2_2, h2_12, h2_4, h_6, h_3 = self._rk4_constants
        model, integrate, accel = self.model, pin.integrate, self._accel
        half_step = hh * v
        v2 = v + hh * a1
        q2 = integrate(model, q, half_step)
        a2 = accel(q2, v2, tau_full)
        a3 = accel(integrate(model, q, hh * v2), v + hh * a2, tau_full)
        a4 = accel(integrate(model, q2, half_step + h2_2 * a2), v + h * a3, tau_full)
        c = half_step + h2_12 * (a1 + a2)
        q_next = integrate(model, integrate(model, q, c - h2_12 * a3), c + h2_4 * a3)
        return q_next, v + h_6 * (a1 + a4) + h_3 * (a2 + a3)

    def _euler(self, q, v, tau_full, a1):
        v_next = v + self.dt * a1
        return pin.integrate(self.model, q, self.dt * v_next), v_next

    @staticmethod
    def _check_runaway(q, v, step: int, t: float) -> None:
        """SimulationError unless v is finite with |v| < RUNAWAY_SPEED (q follows from v)."""
        if not float(v @ v) < RUNAWAY_SPEED**2:  # also catches NaN
            speed = float(np.linalg.norm(v))
            if np.all(np.isfinite(v)) and np.all(np.isfinite(q)):
                what = f"runaway state: |v| = {speed:.3g} > {RUNAWAY_SPEED:g}"
            else:
                what = "non-finite state (NaN or inf in q or v)"
            raise SimulationError(what, step=step, time=t)

    def accelerations_and_forces(self, state: SimState, tau) -> tuple[np.ndarray, np.ndarray]:
        """Constrained dynamics at a state under hand torques tau (M,).

        Returns:
            a: (nv,) accelerations of the whole model (dv/dt; the object's part is the derivative of
                its body-frame velocity; see :meth:`object_acceleration`).
            f: (Ld,) contact forces by the fingers on the object, world axes [N].
        """
        a = self._accel(state.q, state.v, self._torque(tau))
        return a, self._forces(self.data.lambda_c).reshape(-1)

    def object_acceleration(self, state: SimState, a: np.ndarray) -> np.ndarray:
        """v_O' (D,): time derivative of the world-aligned twist v_O, from the model's a (nv,)."""
        w = state.v[self._obj]
        b = np.asarray(a, float)[self._obj]
        R = state.object_pose.rotation
        if self.mode == "planar":
            lin = np.array([b[0] - w[2] * w[1], b[1] + w[2] * w[0]])
            return np.array([*(R[:2, :2] @ lin), b[2]])
        return np.concatenate([R @ (b[:3] + cross(w[3:], w[:3])), R @ b[3:]])

    def step(self, state: SimState, tau) -> SimState:
        """One integration step of dt under hand torques tau (M,), then the projection.

        Raises:
            SimulationError: non-finite torque, or a non-finite or runaway state after the step
                (the step is numbered round(t / dt) + 1).
        """
        step = int(round(state.t / self.dt)) + 1
        tau_full = self._torque(tau, step=step, t=state.t)
        q, v = state.q.copy(), state.v.copy()
        last = self._last_step
        if last is not None and np.array_equal(last[0], q) and np.array_equal(last[1], v) \
                and np.array_equal(last[2], tau_full):
            a1 = last[3]  # the projection of the previous step evaluated it, as in run()
        else:
            a1 = self._accel(q, v, tau_full)
        if self.integrator == "rk4":
            q, v = self._rk4(q, v, tau_full, a1)
        else:
            q, v = self._euler(q, v, tau_full, a1)
        self._check_runaway(q, v, step, state.t + self.dt)
        q, v, a_next, _ = self._project(q, v, tau_full)
        self._last_step = (q, v, tau_full, a_next.copy())
        return self.state(state.t + self.dt, q, v)

    # ------------------------------------------------------------------ measurements
    def constraint_violation(self, state: SimState) -> tuple[float, float]:
        """(max contact separation [m], max |J_i q' - G_O,i^T v_O| [m/s]) from the contact layer."""
        kin = self.grasp.kinematics(state.hand_q, state.object_pose)
        return self._violation(kin, state)

    def _violation(self, kin, state: SimState) -> tuple[float, float]:
        rel = kin.J @ state.hand_v - kin.G_O.T @ state.object_twist
        return (float(np.max(kin.separation())),
                float(np.max(np.linalg.norm(rel.reshape(self.L, self.d), axis=1))))

    def energies(self, state: SimState) -> tuple[float, float]:
        """(kinetic, potential) energy of the whole model [J]; potential of gravity."""
        kinetic = pin.computeKineticEnergy(self.model, self.data, state.q, state.v)
        potential = pin.computePotentialEnergy(self.model, self.data, state.q)
        return float(kinetic), float(potential)

    @staticmethod
    def _constraint_rank(A: np.ndarray) -> int:
        s = np.linalg.svd(A, compute_uv=False)
        return int(np.sum(s > RANK_RTOL * max(float(s[0]) if s.size else 0.0, 1e-300)))

    def _friction_margins(self, lam: np.ndarray) -> np.ndarray:
        """Exact margins mu f_n - |f_t| (L,) [N] from lambda (3L,) in the constraint frames
        (f_i = -lambda_i there; planar: without the identically zero z row)."""
        fn = self._normal_rows @ lam
        ft2 = self._square_sum_rows @ (lam * lam) - fn * fn
        return self._mu * fn - np.sqrt(np.maximum(ft2, 0.0))

    # ------------------------------------------------------------------ the run
    def run(
        self,
        controller: Controller,
        duration: float,
        state0: SimState | None = None,
        stop_on_slip: bool = False,
        progress: bool | None = None,
    ) -> SimulationResult:
        """Simulate under a controller for ``duration`` seconds and record every control instant.

        Args:
            controller: a :class:`Controller`; its period must be a multiple of dt.
            duration: [s], rounded up to a whole number of control periods (1e-9 relative slack).
            state0: the initial state (default :meth:`initial_state`); it is projected once.
            stop_on_slip: stop at the first step where a contact force leaves its friction cone.
            progress: ``None``: a progress bar on stderr if it is a terminal and the run looks
                longer than a few seconds; ``True``: whenever stderr is a terminal; ``False``:
                never.

        Raises:
            SimulationError: non-finite torque, non-finite or runaway state (naming step and time),
                invalid period or duration.
        """
        period = _check_period(getattr(controller, "period", None))
        ratio = period / self.dt
        per = int(round(ratio))
        if per < 1 or abs(ratio - per) > _PERIOD_RTOL * ratio:
            raise SimulationError(f"controller period {period!r} s is not a multiple of dt = "
                                  f"{self.dt!r} s")
        if isinstance(duration, bool) or not isinstance(duration, int | float) \
                or not math.isfinite(duration) or duration <= 0.0:
            raise SimulationError(f"duration must be a finite number > 0 [s], got {duration!r}")
        n_ctrl = max(1, math.ceil(duration / period - 1e-9))
        n_steps = n_ctrl * per
        dt = self.dt
        layout = self.layout

        if state0 is None:
            state0 = self.initial_state()
        elif not isinstance(state0, SimState) or state0.layout != layout:
            raise ShapeError("state0 must be a SimState of this simulator (see Simulator.state)")
        step0_t = state0.t
        zero = np.zeros(self.nv)
        q, v, _, _ = self._project(state0.q.copy(), state0.v.copy(), zero)
        controller.reset(self.state(step0_t, q, v))

        rec = _Recorder(self, n_ctrl + 1)
        events: list[Event] = []
        in_slip = np.zeros(self.L, dtype=bool)
        singular = False
        tau_held = zero.copy()
        integrate = self._rk4 if self.integrator == "rk4" else self._euler
        cone = self._cone_inner
        names = self.grasp.names

        bar = None
        stream = sys.stderr
        tty = bool(getattr(stream, "isatty", lambda: False)())
        show = tty and progress is not False
        started = time.perf_counter()
        stopped_early = False
        accel, forces, project = self._accel, self._forces, self._project
        check_runaway, friction_margins = self._check_runaway, self._friction_margins
        data = self.data
        k = 0
        t = step0_t
        a1 = lam = None
        try:
            while True:
                t = step0_t + k * dt
                if k % per == 0:
                    # A control instant (the end of the run included): sample, hold the new
                    # torque, record; every row is the state, the controller's torque at it and
                    # the forces that torque produces there.
                    state = self.state(t, q, v)
                    accel(q, v, tau_held)
                    f_measured = forces(data.lambda_c).reshape(-1)
                    tau_full = self._torque(controller(t, state, f_measured), step=k, t=t)
                    # (Re)computed after the controller, which may use this simulator's data.
                    a1 = accel(q, v, tau_full)
                    lam = data.lambda_c.copy()
                    f_applied = forces(lam)
                    singular = rec.record(state, tau_full, f_applied, controller.report(), k,
                                          events, singular)
                    tau_held = tau_full
                if k == n_steps:
                    break
                # Friction cones at this step: an inscribed polyhedral cone first, exact if needed.
                if (cone @ lam).min() < 0.0:
                    margins = friction_margins(lam)
                    outside = margins < 0.0
                    if (outside != in_slip).any():
                        for i in np.flatnonzero(outside & ~in_slip):
                            events.append(Event(
                                SLIP, t, k, int(i), names[i], float(margins[i]),
                                f"contact {names[i]} (index {i}) left its friction cone: margin "
                                f"{margins[i]:+.4g} N (mu = {self._mu[i]:g})",
                            ))
                        in_slip = outside
                    if stop_on_slip and outside.any():
                        stopped_early = True
                        break
                elif in_slip.any():
                    in_slip = np.zeros(self.L, dtype=bool)
                q, v = integrate(q, v, tau_held, a1)
                k += 1
                check_runaway(q, v, k, step0_t + k * dt)
                q, v, a1, lam = project(q, v, tau_held)
                if show and (k & 255) == 0:
                    if bar is None:
                        expected = (time.perf_counter() - started) * n_steps / k
                        if progress or expected > _PROGRESS_MIN_SECONDS:
                            bar = _Progress(stream, n_steps, step0_t + n_steps * dt)
                    if bar is not None:
                        bar.update(k, step0_t + k * dt)
            if stopped_early and k % per != 0:  # (at a control instant the row exists already)
                # The state where the run stopped, under the torque held; the controller was not
                # sampled there, so its columns are NaN in this row.
                state = self.state(t, q, v)
                accel(q, v, tau_held)
                f_applied = forces(data.lambda_c)
                rec.record(state, tau_held, f_applied, {}, k, events, singular)
        finally:
            if bar is not None:
                bar.close(k, step0_t + k * dt)
        return rec.result(
            events=events, dt=dt, period=period, steps=k,
            wall_time=time.perf_counter() - started, stopped_early=stopped_early,
        )


class _Recorder:
    """Preallocated record buffers of a run; quantities computed at control instants only."""

    def __init__(self, sim: Simulator, capacity: int):
        self.sim = sim
        L, d = sim.L, sim.d
        pose_size = 3 if sim.mode == "planar" else 7
        self.n = 0
        self.t = np.empty(capacity)
        self.q = np.empty((capacity, sim.nq))
        self.v = np.empty((capacity, sim.nv))
        self.pose = np.empty((capacity, pose_size))
        self.twist = np.empty((capacity, sim.D))
        self.tau = np.empty((capacity, sim.M))
        self.forces = np.empty((capacity, L, d))
        self.fn = np.empty((capacity, L))
        self.ft = np.empty((capacity, L, d - 1))
        self.margin = np.empty((capacity, L))
        self.pos_violation = np.empty(capacity)
        self.vel_violation = np.empty(capacity)
        self.kinetic = np.empty(capacity)
        self.potential = np.empty(capacity)
        self.controller: dict[str, list] = {}

    def record(self, state: SimState, tau_full, f, report, step: int, events: list,
               singular: bool) -> bool:
        """Append one row: the state, the torque applied (nv,), the contact forces f (L, d) it
        produces there. Returns whether the constraint is singular now (for the event episodes)."""
        sim = self.sim
        if self.n == self.t.shape[0]:
            self._grow()
        r = self.n
        kin = sim.grasp.kinematics(state.hand_q, state.object_pose)
        fn, ft = split_forces(kin, f.reshape(-1))
        self.t[r] = state.t
        self.q[r] = state.q
        self.v[r] = state.v
        pose = state.object_pose
        if sim.mode == "planar":
            self.pose[r] = (pose.translation[0], pose.translation[1], planar_angle(pose))
        else:
            self.pose[r] = state.q[sim.layout.hand_nq :]
        self.twist[r] = state.object_twist
        self.tau[r] = tau_full[: sim.M]
        self.forces[r] = f
        self.fn[r] = fn
        self.ft[r] = ft
        self.margin[r] = sim._mu * fn - np.linalg.norm(ft, axis=1)
        self.pos_violation[r], self.vel_violation[r] = sim._violation(kin, state)
        self.kinetic[r], self.potential[r] = sim.energies(state)
        report = dict(report or {})
        for key, value in report.items():
            column = self.controller.setdefault(str(key), [None] * r)
            column.append(np.array(value, dtype=float))
        for column in self.controller.values():
            if len(column) < r + 1:
                column.append(None)
        self.n += 1
        rank = sim._constraint_rank(kin.A_O)
        if rank < sim._initial_rank and not singular:
            events.append(Event(
                SINGULAR_CONSTRAINT, state.t, step, None, None, float(rank),
                f"the constraint Jacobian lost rank: {rank} < {sim._initial_rank} (initial)",
            ))
        return rank < sim._initial_rank

    def _grow(self) -> None:
        for name in ("t", "q", "v", "pose", "twist", "tau", "forces", "fn", "ft", "margin",
                     "pos_violation", "vel_violation", "kinetic", "potential"):
            a = getattr(self, name)
            setattr(self, name, np.concatenate([a, np.empty_like(a)]))

    def _controller_arrays(self) -> dict[str, np.ndarray]:
        out = {}
        for key, column in self.controller.items():
            template = next(x for x in column if x is not None)
            rows = []
            for x in column:
                if x is None:
                    rows.append(np.full(template.shape, np.nan))
                elif x.shape != template.shape:
                    raise ShapeError(f"controller report {key!r} changed shape from "
                                     f"{template.shape} to {x.shape}")
                else:
                    rows.append(x)
            out[key] = np.stack(rows)
        return out

    def _joint_names(self) -> tuple[str, ...]:
        """One label per hand velocity: the joint names when every joint has one DoF."""
        names = tuple(self.sim.grasp.hand.joint_names)
        return names if len(names) == self.sim.M else tuple(f"v{i}" for i in range(self.sim.M))

    def result(self, **kwargs) -> SimulationResult:
        sim, n = self.sim, self.n
        pose = self.pose[:n].copy()
        if sim.mode == "planar":
            pose[:, 2] = np.unwrap(pose[:, 2])
        return SimulationResult(
            t=self.t[:n], q=self.q[:n], v=self.v[:n], object_pose=pose,
            object_twist=self.twist[:n], tau=self.tau[:n], forces=self.forces[:n],
            normal_forces=self.fn[:n], tangential_forces=self.ft[:n],
            friction_margins=self.margin[:n], position_violation=self.pos_violation[:n],
            velocity_violation=self.vel_violation[:n], kinetic_energy=self.kinetic[:n],
            potential_energy=self.potential[:n], energy=self.kinetic[:n] + self.potential[:n],
            controller=self._controller_arrays(), mode=sim.mode, integrator=sim.integrator,
            contact_names=sim.grasp.names, joint_names=self._joint_names(),
            mu=sim._mu, **kwargs,
        )
