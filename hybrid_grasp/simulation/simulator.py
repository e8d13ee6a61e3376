"""Forward simulation of a grasp under a sampled controller (Sec. VIII): the run loop.

The plant is the grasp's one Pinocchio model (hand + object joint) with one of two contact models:
the paper's bilateral point contacts (:mod:`~hybrid_grasp.simulation.bilateral`, integrated by
:mod:`~hybrid_grasp.simulation.integrators` and projected back onto the constraint after every
step), or unilateral Coulomb contacts between the hand's and the object's shapes
(:mod:`~hybrid_grasp.simulation.frictional`, velocity-level time stepping).

Control: a :class:`~hybrid_grasp.simulation.controllers.Controller` is sampled every
``controller.period`` (a multiple of dt) and its torque is held (zero-order hold). It receives the
state at the sampling instant and ``f_measured``, the contact forces (Ld,) at that state under the
torque held during the previous period (zero at t = 0), as a force sensor would report them. With
bilateral contacts the friction cones are checked at every step (cheaply, with an inscribed
pyramid first) and slip events recorded; frictional contacts report the steps where a designed
contact starts to slide or separates; the state, torque and forces are recorded at control instants
(:mod:`~hybrid_grasp.simulation.recorder`), everything else is computed from them after the run.
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np
import pinocchio as pin

from .. import validation
from ..exceptions import (
    GraspDimensionChange,
    InfeasibleInternalForces,
    RunInterrupted,
    ShapeError,
    SimulationError,
)
from ..grasp import Grasp
from ..progress import Progress
from ..spatial import body_velocity, world_acceleration
from .bilateral import BACKENDS, BilateralContacts
from .controllers import Controller, check_period
from .frictional import FrictionalContacts, FrictionalSettings
from .integrators import INTEGRATORS
from .recorder import Recorder
from .results import DIMENSION_CHANGE, GRASP_LOST, Event, SimulationResult
from .state import SimState

#: Default simulation time step [s].
DEFAULT_DT = 1e-4
#: The contact models of the plant ("mujoco": the MuJoCo peer of the frictional model).
CONTACT_MODELS = ("bilateral", "frictional", "mujoco")
#: Relative tolerance on "period is a multiple of dt".
PERIOD_RTOL = 1e-9


class Simulator:
    """Forward dynamics of a grasp (hand + object + contacts).

    Args:
        grasp: the grasp; its model (hand, object joint, gravity) and contacts define the system.
        dt: simulation time step [s].
        integrator: ``"rk4"`` (commutator-free Lie-group RK4, default) or ``"euler"``
            (semi-implicit) for bilateral contacts (frictional contacts step semi-implicitly).
        proximal_mu: damping of Pinocchio's proximal constraint solver (1e-12 .. 1e-9);
            ``None``: 1e-12, or 1e-9 on a hyperstatic grasp
            (:mod:`~hybrid_grasp.simulation.bilateral_dynamics`).
        max_iterations: cap on its proximal iterations (3 are typical); ``None``: 20, or 2 on a
            hyperstatic grasp, where further iterations only move the multipliers along
            ker A^T.
        contacts: ``"bilateral"`` (the paper's model), ``"frictional"`` (unilateral Coulomb
            contacts between the hand's collision shapes and the object's shape) or
            ``"mujoco"`` (the same contacts simulated by MuJoCo,
            :class:`~hybrid_grasp.simulation.mujoco_peer.MujocoContacts`).
        frictional: settings of the frictional model
            (:class:`~hybrid_grasp.simulation.frictional.FrictionalSettings`).
        backend: the implementation of the bilateral dynamics: ``"compiled"`` (the C++ core,
            default) or ``"python"`` (the readable reference); they agree to round-off.

    Attributes:
        model: the grasp's Pinocchio model (nq, nv); do not modify.
        contacts: the plant's contact model
            (:class:`~hybrid_grasp.simulation.bilateral.BilateralContacts`,
            :class:`~hybrid_grasp.simulation.frictional.FrictionalContacts` or
            :class:`~hybrid_grasp.simulation.mujoco_peer.MujocoContacts`).
        bilateral: the paper's model of the grasp (the plant's own with bilateral contacts): the
            constrained dynamics of :meth:`accelerations_and_forces` and the projection of
            :meth:`initial_state`.
    """

    def __init__(self, grasp: Grasp, *, dt: float = DEFAULT_DT, integrator: str = "rk4",
                 proximal_mu: float | None = None, max_iterations: int | None = None,
                 contacts: str = "bilateral", frictional: FrictionalSettings | None = None,
                 backend: str = "compiled"):
        if not isinstance(grasp, Grasp):
            raise SimulationError(f"expected a Grasp, got {type(grasp).__name__}")
        self.dt = validation.time_step(dt, "dt")
        self.integrator = validation.choice(integrator, "integrator", INTEGRATORS)
        if proximal_mu is not None:
            proximal_mu = validation.real(proximal_mu, "proximal_mu", positive=True, high=1e-3,
                                          high_open=True)
        if max_iterations is not None:
            max_iterations = validation.integer(max_iterations, "max_iterations", minimum=1,
                                                maximum=10_000)
        self.grasp = grasp
        self.mode = grasp.mode
        self.L, self.d, self.D, self.M = grasp.L, grasp.d, grasp.D, grasp.M
        self.model = grasp.model
        self.nq, self.nv = grasp.nq, grasp.nv
        self.contact_model = validation.choice(contacts, "contacts", CONTACT_MODELS)
        self.backend = validation.choice(backend, "backend", tuple(BACKENDS))
        self.bilateral = BilateralContacts(grasp, proximal_mu=proximal_mu,
                                           max_iterations=max_iterations,
                                           integrator=self.integrator, backend=self.backend)
        self._data = self.model.createData()  # scratch data of measurements
        if self.contact_model == "bilateral":
            self.contacts = self.bilateral
        elif self.contact_model == "frictional":
            self.contacts = FrictionalContacts(grasp, frictional)
        else:
            from .mujoco_peer import MujocoContacts  # (MuJoCo: an optional dependency)

            self.contacts = MujocoContacts(grasp, (frictional or FrictionalSettings()).rules)

    # ------------------------------------------------------------------ states
    def state(self, t: float, q, v) -> SimState:
        """A :class:`SimState` of this simulator's model (sizes checked)."""
        t = validation.real(t, "t", unit="[s]")
        q = validation.vector(q, "q", self.nq)
        v = validation.vector(v, "v", self.nv)
        return SimState(t, q, v, grasp=self.grasp)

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
        grasp = self.grasp
        q = grasp.initial_configuration()
        v = np.zeros(self.nv)
        if object_twist is None and hand_v is None:
            return SimState(0.0, q, v, grasp=grasp)
        kin = grasp.initial_state()
        d_hand = None if hand_v is None else validation.vector(hand_v, "hand_v", self.M)
        d_obj = None if object_twist is None else validation.vector(object_twist, "object_twist",
                                                                    self.D)
        if d_hand is None:
            d_hand = np.linalg.lstsq(kin.J, kin.G_O.T @ d_obj, rcond=None)[0]
        if d_obj is None:
            d_obj = np.linalg.lstsq(kin.G_O.T, kin.J @ d_hand, rcond=None)[0]
        v[: self.M] = d_hand
        v[self.M:] = body_velocity(grasp.object_pose0.rotation, d_obj, self.mode)
        tau = np.zeros(self.nv)
        for _ in range(2):
            q, v, _, _ = self.bilateral.project(q, v, tau)
        state = SimState(0.0, q, v, grasp=grasp)
        given = []
        if hand_v is not None:
            given.append(("hand_v", d_hand, state.hand_v))
        if object_twist is not None:
            given.append(("object_twist", d_obj, state.object_twist))
        for name, wanted, got in given:
            if np.abs(wanted - got).max() > 1e-9 * max(1.0, np.abs(wanted).max()):
                warnings.warn(
                    f"initial {name} {np.array2string(wanted, precision=6)} is not a motion the "
                    f"grasp allows; projected to {np.array2string(got, precision=6)}",
                    UserWarning,
                    stacklevel=2,
                )
        return state

    # ------------------------------------------------------------------ dynamics
    def _torque(self, tau, step: int | None = None, t: float | None = None) -> np.ndarray:
        """The whole model's torques (nv,) from hand torques tau (M,), checked."""
        if (type(tau) is np.ndarray and tau.dtype == np.float64 and tau.shape == (self.M,)
                and math.isfinite(tau.dot(tau))):  # the common case (an overflow falls through)
            full = np.zeros(self.nv)
            full[: self.M] = tau
            return full
        tau = np.asarray(tau, float).reshape(-1)
        if tau.shape != (self.M,):
            raise ShapeError(f"tau must have {self.M} entries (one per hand joint), got shape "
                             f"{tau.shape}")
        if not np.isfinite(tau).all():
            raise SimulationError(f"non-finite torque {tau}", step=step, time=t)
        full = np.zeros(self.nv)
        full[: self.M] = tau
        return full

    def accelerations_and_forces(self, state: SimState, tau) -> tuple[np.ndarray, np.ndarray]:
        """Constrained dynamics at a state under hand torques tau (M,), with the paper's bilateral
        contacts (whatever the plant's contact model).

        Returns:
            a: (nv,) accelerations of the whole model (dv/dt; the object's part is the derivative of
                its body-frame velocity; see :meth:`object_acceleration`).
            f: (Ld,) contact forces by the fingers on the object, world axes [N].
        """
        a = self.bilateral.accelerations(state.q, state.v, self._torque(tau))
        return a, self.bilateral.forces().reshape(-1)

    def object_acceleration(self, state: SimState, a: np.ndarray) -> np.ndarray:
        """v_O' (D,): time derivative of the world-aligned twist v_O, from the model's a (nv,)."""
        return world_acceleration(state.object_pose.rotation, state.v[self.M:],
                                  np.asarray(a, float)[self.M:], self.mode)

    def step(self, state: SimState, tau) -> SimState:
        """One step of dt under hand torques tau (M,) (bilateral contacts: the integration step
        and the projection).

        Raises:
            SimulationError: non-finite torque, or a non-finite or runaway state after the step
                (the step is numbered round(t / dt) + 1).
        """
        step = int(round(state.t / self.dt)) + 1
        tau_full = self._torque(tau, step=step, t=state.t)
        q, v = self.contacts.advance(state.q, state.v, tau_full, self.dt, step,
                                     state.t + self.dt)
        return SimState.of_new_arrays(state.t + self.dt, q, v, self.grasp)

    # ------------------------------------------------------------------ measurements
    def constraint_violation(self, state: SimState) -> tuple[float, float]:
        """(max contact separation [m], max |J_i q' - G_O,i^T v_O| [m/s])."""
        s = self.grasp.state(state.hand_q, state.object_pose)
        relative = s.A_O @ np.concatenate([state.hand_v, state.object_twist])
        return (float(np.max(s.separation())),
                float(np.max(np.linalg.norm(relative.reshape(self.L, self.d), axis=1))))

    def energies(self, state: SimState) -> tuple[float, float]:
        """(kinetic, potential) energy of the whole model [J]; potential of gravity."""
        data = self._data
        kinetic = pin.computeKineticEnergy(self.model, data, state.q, state.v)
        potential = pin.computePotentialEnergy(self.model, data, state.q)
        return float(kinetic), float(potential)

    # ------------------------------------------------------------------ the run
    def run(self, controller: Controller, duration: float, state0: SimState | None = None,
            stop_on_slip: bool = False, progress: bool | None = None) -> SimulationResult:
        """Simulate under a controller for ``duration`` seconds and record every control instant.

        Args:
            controller: a :class:`~hybrid_grasp.simulation.controllers.Controller`; its period
                must be a multiple of dt.
            duration: [s], rounded up to a whole number of control periods (1e-9 relative slack).
            state0: the initial state (default :meth:`initial_state`); bilateral contacts
                project it onto the constraint once.
            stop_on_slip: stop at the first step where a contact force leaves its friction cone.
            progress: ``None``: a progress bar on stderr if it is a terminal and the run looks
                longer than a few seconds; ``True``: whenever stderr is a terminal; ``False``:
                never.

        A controller that raises :class:`~hybrid_grasp.exceptions.GraspDimensionChange` (a
        singular configuration) ends the run there with a ``"dimension_change"`` event
        (``stopped_early``), like a slip with ``stop_on_slip`` and, with unilateral contacts,
        a lost grasp (a ``"grasp_lost"`` event: a contact slid too far, no contact presses, or
        the controller found no internal force for its model of the grasp).

        Raises:
            SimulationError: non-finite torque, non-finite or runaway state (naming step and time),
                invalid period or duration.
            RunInterrupted: Ctrl-C, with the simulated time reached.
        """
        period = check_period(getattr(controller, "period", None))
        ratio = period / self.dt
        per = int(round(ratio))
        if per < 1 or abs(ratio - per) > PERIOD_RTOL * ratio:
            raise SimulationError(f"controller period {period!r} s is not a multiple of dt = "
                                  f"{self.dt!r} s")
        duration = validation.duration(duration, "duration")
        n_ctrl = max(1, math.ceil(duration / period - 1e-9))
        n_steps = n_ctrl * per
        if n_steps > validation.MAX_STEPS:
            raise SimulationError(f"duration {duration} s needs {n_steps} steps of dt = "
                                  f"{self.dt} s; at most {validation.MAX_STEPS} are allowed")
        dt, contacts, grasp = self.dt, self.contacts, self.grasp
        if state0 is None:
            state0 = self.initial_state()
        elif not isinstance(state0, SimState) or state0.grasp is not grasp:
            raise ShapeError("state0 must be a SimState of this simulator (see Simulator.state)")
        t0 = state0.t
        zero = np.zeros(self.nv)
        q, v = contacts.start(state0.q.copy(), state0.v.copy())
        controller.reset(SimState(t0, q, v, grasp=grasp))

        recorder = Recorder(grasp, n_ctrl + 1)
        events: list[Event] = []
        tau_held = zero.copy()
        started = time.perf_counter()
        stopped_early = False
        k = 0
        t = t0
        sampled = False  # whether the row of the current step is recorded
        try:
            with Progress(n_steps, "simulating", show=progress) as bar:
                while True:
                    t = t0 + k * dt
                    if k % per == 0:
                        # A control instant (the end of the run included): sample, hold the new
                        # torque, record; every row is the state, the controller's torque at it
                        # and the forces that torque produces there.
                        f_measured = contacts.measure(q, v, tau_held).reshape(-1)
                        state = SimState(t, q, v, grasp=grasp)
                        try:
                            tau = controller(t, state, f_measured)
                        except GraspDimensionChange as exc:
                            events.append(Event(DIMENSION_CHANGE, t, k, None, None,
                                                float(exc.after[0]), f"at t = {t:.4f} s: {exc}"))
                            stopped_early, sampled = True, False
                            break
                        except InfeasibleInternalForces as exc:
                            if self.contact_model == "bilateral":
                                raise
                            # the real contacts left the controller's model of its grasp
                            slid = float(np.max(contacts.states.slip, initial=0.0))
                            events.append(Event(GRASP_LOST, t, k, None, None, slid,
                                                f"the grasp is lost: the controller, whose "
                                                f"model of the grasp the contacts have left, "
                                                f"found no internal force ({exc})"))
                            stopped_early, sampled = True, False
                            break
                        tau_full = self._torque(tau, step=k, t=t)
                        recorder.record(t, k, q, v, tau_full[: self.M],
                                        contacts.hold(q, v, tau_full), controller.report(),
                                        contacts.report())
                        tau_held, sampled = tau_full, True
                    if k == n_steps:
                        break
                    new, slipping = contacts.friction_events(t, k)
                    events += new
                    if (stop_on_slip and slipping) or any(e.kind == GRASP_LOST for e in new):
                        stopped_early = True
                        break
                    k += 1
                    sampled = False
                    q, v = contacts.advance(q, v, tau_held, dt, k, t0 + k * dt)
                    if (k & 255) == 0:
                        bar.update(k, f"t = {t0 + k * dt:.3f} s")
                bar.update(k)
        except KeyboardInterrupt:
            raise RunInterrupted(k * dt, duration) from None
        if stopped_early and not sampled:
            # The state where the run stopped, under the torque held; the controller was not
            # sampled there, so its columns are NaN in this row.
            recorder.record(t, k, q, v, tau_held[: self.M], contacts.measure(q, v, tau_held), {},
                            contacts.report())
        return recorder.result(events=events, dt=dt, period=period,
                               integrator=self.integrator if self.contact_model == "bilateral"
                               else "velocity-level", contact_model=self.contact_model,
                               steps=k, wall_time=time.perf_counter() - started,
                               stopped_early=stopped_early)

