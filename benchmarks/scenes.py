"""Benchmark scenes: grasps of the problem registry, each with a consistent state, a controller,
simulators.

Problem: time the library's layers (contact layer, closure decomposition, internal-force QP, control
step, simulator step) on grasps of growing size, always through the public API, so that the
figures say what a user pays. Strategy, after mink's benchmark scenes: a small registry of
:class:`Scene` (``key``, ``label``, ``build``); ``build()`` returns a :class:`SceneSetup` holding
the grasp (from :mod:`hybrid_grasp.problems`, the registry the tests use too), a consistent state
(the simulator's projected initial state, moving where the grasp allows), the controller (or the
reason it cannot step) and one simulator per integrator.

The scenes (see :mod:`hybrid_grasp.problems` for the grasps)
    ``paper``        the planar two-finger hand of the paper's Sec. VIII, with its scenario's
                     controller: M = 4, L = 3, a~ = 1, p = 2.
    ``allegro-4``    Allegro right hand, palm + 3 distal phalanges: M = 16, L = 4, a~ = 3, p = 3.
    ``allegro-8``    two contacts on each distal phalanx: L = 8, a~ = 2 (hyperstatic).
    ``allegro-12``   three collinear contacts on each distal phalanx: L = 12, a~ = 2
                     (hyperstatic).
    ``spatial-30x40`` a synthetic spatial hand of 6 fingers x 5 joints with 40 contacts (a~ = 0).

The hyperstatic grasps' controller uses the explicit least-norm choice of contact forces
(``HybridClosureController(least_norm=True)``).
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from hybrid_grasp import Grasp, decompose, load_scenario
from hybrid_grasp.closure import ClosureDecomposition
from hybrid_grasp.controller import ControlState, HybridClosureController, evaluate_state
from hybrid_grasp.exceptions import HyperstaticGraspError
from hybrid_grasp.experiment import build_controller
from hybrid_grasp.internal_forces import (
    InternalForceMap,
    InternalForceOptimizer,
    internal_force_map,
)
from hybrid_grasp.problems import load_problem
from hybrid_grasp.simulation import INTEGRATORS, SimState, Simulator
from hybrid_grasp.trajectory import DesiredMotion, MotionSettings


# ---------------------------------------------------------------------- containers
@dataclass(frozen=True, eq=False)
class SceneSetup:
    """What the benchmarks of one scene time.

    Attributes:
        grasp: the grasp (hand, object, contacts declared at q0).
        state: a consistent state of ``simulators["rk4"]`` (projected onto the contact constraint).
        decomposition: the closure decomposition at the state.
        optimizer: the internal-force optimiser (the scenario's for ``paper``, else the default
            one with ``fallback=True``).
        simulators: one :class:`Simulator` per integrator (``"rk4"``, ``"euler"``), dt = 1e-4 s.
        controller: the hybrid closure controller, or ``None`` when it cannot step this grasp.
        controller_blocker: why ``controller`` is ``None`` (the error its first step raised).
        lambda_choice: the internal-force basis (``"ext"``: Lambda_ext).
    """

    grasp: Grasp
    state: SimState
    decomposition: ClosureDecomposition
    optimizer: InternalForceOptimizer
    simulators: Mapping[str, Simulator]
    controller: HybridClosureController | None
    controller_blocker: str | None
    lambda_choice: str = "ext"

    # ---------------------------------------------------------------- the state, by part
    @property
    def q(self) -> np.ndarray:
        """(nq,) hand configuration [rad]."""
        return self.state.hand_q

    @property
    def v(self) -> np.ndarray:
        """(M,) joint velocities [rad/s]."""
        return self.state.hand_v

    @property
    def object_pose(self) -> pin.SE3:
        """World placement of Sigma_O."""
        return self.state.object_pose

    @property
    def v_O(self) -> np.ndarray:
        """(D,) twist of Sigma_O, world-aligned [m/s, rad/s]."""
        return self.state.object_twist

    @property
    def hyperstatic(self) -> bool:
        return self.decomposition.classes.hyperstatic

    def passive_stepper(self, integrator: str = "rk4"):
        """A function that advances this scene's state by one step at zero torque, call by call."""
        sim = self.simulators[integrator]
        tau = np.zeros(self.grasp.M)
        current = [self.state]

        def one_step():
            current[0] = sim.step(current[0], tau)

        return one_step

    def sizes(self) -> dict[str, int]:
        """The sizes a reader needs next to a timing: M, L, Ld, D, a~, p, b', hyperstatic dim."""
        dims = self.decomposition.dims
        return {
            "M": self.grasp.M,
            "L": self.grasp.L,
            "Ld": self.grasp.Ld,
            "D": self.grasp.D,
            "a_tilde": dims["a_tilde"],
            "p": dims["p"],
            "b_ext": dims["b_ext"],
            "dim_hyperstatic": dims["dim_hyperstatic"],
            "nv_simulator": self.simulators["rk4"].nv,
        }

    # ---------------------------------------------------------------- prepared inputs
    def control_state(self) -> ControlState:
        """Contact layer, decomposition, dynamics and bases at the state."""
        return evaluate_state(self.grasp, self.q, self.v, self.object_pose, self.v_O,
                              lambda_choice=self.lambda_choice)

    def force_map(self) -> InternalForceMap:
        """f = f0 + F f~ at the state for the wrench that holds the object (u_p = 0).

        Hyperstatic grasps take the least-norm contact forces (``least_norm=True``).
        """
        s = self.control_state()
        w_O = s.required_wrench(np.zeros(s.E_P2.shape[0]))
        return internal_force_map(s.dec, s.Lambda, w_O, least_norm=self.hyperstatic)

    def measured_forces(self) -> np.ndarray:
        """(Ld,) contact forces at the state under zero torque [N] (a force sensor's reading)."""
        sim = self.simulators["rk4"]
        _, f = sim.accelerations_and_forces(self.state, np.zeros(self.grasp.M))
        return f


@dataclass(frozen=True)
class Scene:
    """A benchmark scene: a key for the command line, a label for tables, a builder."""

    key: str
    label: str
    build: Callable[..., SceneSetup]


# ---------------------------------------------------------------------- shared assembly
def admissible_twist(dec: ClosureDecomposition, planar: bool) -> np.ndarray:
    """An object twist v_O (D,) in the SAFC, scaled to |omega| = 1 rad/s (zero when a~ = 0).

    The SAFC component of a rotation about world z (Sigma_O's origin), or its first basis vector
    when that component vanishes.
    """
    E2 = dec.E_P2_tilde
    D = E2.shape[1]
    if E2.shape[0] == 0:
        return np.zeros(D)
    target = np.zeros(D)
    target[-1] = 1.0
    twist = E2.T @ (E2 @ target)
    if np.linalg.norm(twist) < 1e-6:
        twist = E2[0].copy()
    angular = twist[2:] if planar else twist[3:]
    scale = float(np.linalg.norm(angular))
    return twist / (scale if scale > 1e-9 else float(np.linalg.norm(twist)))


def _first_step_blocker(controller: HybridClosureController, state: SimState,
                        f_measured: np.ndarray) -> str | None:
    """Run one control step, then reset the controller: the error the step raises, if any."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            controller.step(0.0, state.hand_q, state.hand_v, state.object_pose,
                            state.object_twist, f_measured)
    except HyperstaticGraspError as exc:
        return f"{type(exc).__name__}: {exc}"
    finally:
        controller.reset()
    return None


def assemble(grasp: Grasp, optimizer: InternalForceOptimizer,
             controller: HybridClosureController | None, *, no_controller: str | None = None
             ) -> SceneSetup:
    """Simulators, a consistent moving state, and the controller's status for a grasp."""
    simulators = {name: Simulator(grasp, integrator=name) for name in INTEGRATORS}
    sim = simulators["rk4"]
    kin = grasp.initial_state()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a RankWarning here must not stop a benchmark
        dec0 = decompose(kin.J, kin.G_O)
    twist = admissible_twist(dec0, grasp.mode == "planar")
    if np.any(twist):
        state = sim.initial_state(object_twist=twist)
    elif dec0.E_P11.shape[0]:
        state = sim.initial_state(hand_v=dec0.E_P11[0])  # a redundant finger motion
    else:
        state = sim.initial_state()
    kin = grasp.state(state.hand_q, state.object_pose)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        dec = decompose(kin.J, kin.G_O)
    blocker = no_controller
    if controller is not None and blocker is None:
        _, f = sim.accelerations_and_forces(state, np.zeros(grasp.M))
        blocker = _first_step_blocker(controller, state, f)
    return SceneSetup(grasp, state, dec, optimizer, simulators,
                      controller if blocker is None else None, blocker)


def _hold_still(grasp: Grasp, optimizer: InternalForceOptimizer) -> HybridClosureController:
    """The controller with default gains, holding the object at its initial pose.

    Hyperstatic grasps (every spatial grasp with Ld > M + D) get the controller's explicit
    least-norm choice of contact forces.
    """
    motion = DesiredMotion(grasp.object_pose0, MotionSettings(), grasp.mode)
    kin = grasp.initial_state()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        hyperstatic = decompose(kin.J, kin.G_O).classes.hyperstatic
    return HybridClosureController(grasp, motion, optimizer=optimizer, least_norm=hyperstatic)


# ---------------------------------------------------------------------- the scenes
def build_paper(*, gravity: bool = True) -> SceneSetup:
    """The paper's Sec. VIII grasp with its scenario's controller settings (gravity optional)."""
    scenario = load_scenario()
    grasp = load_problem("paper", gravity=gravity)
    return assemble(grasp, InternalForceOptimizer(scenario.internal_forces),
                    build_controller(scenario, grasp))


def build_allegro(n_contacts: int, *, gravity: bool = True) -> SceneSetup:
    grasp = load_problem(f"allegro-{n_contacts}", gravity=gravity)
    optimizer = InternalForceOptimizer(fallback=True)
    return assemble(grasp, optimizer, _hold_still(grasp, optimizer))


def build_synthetic(*, gravity: bool = True) -> SceneSetup:
    grasp = load_problem("spatial-30x40", gravity=gravity)
    return assemble(grasp, InternalForceOptimizer(fallback=True), None,
                    no_controller="a~ = 0 (purely passive): the law has no active direction")


# ---------------------------------------------------------------------- the registry
SCENES: dict[str, Scene] = {
    scene.key: scene
    for scene in (
        Scene("paper", "paper Sec. VIII, planar (M=4, L=3)", build_paper),
        Scene("allegro-4", "Allegro, palm + 3 distal (M=16, L=4)",
              functools.partial(build_allegro, 4)),
        Scene("allegro-8", "Allegro, 2 per distal (M=16, L=8)",
              functools.partial(build_allegro, 8)),
        Scene("allegro-12", "Allegro, 3 per distal (M=16, L=12)",
              functools.partial(build_allegro, 12)),
        Scene("spatial-30x40", "synthetic spatial (M=30, L=40)", build_synthetic),
    )
}


@functools.cache
def setup(key: str, gravity: bool = True) -> SceneSetup:
    """The built scene ``key`` (built once per process)."""
    return SCENES[key].build(gravity=gravity)


def unit_constraint_dynamics(key: str = "paper", gravity: bool = True):
    """A function running one ``pinocchio.constraintDynamics`` on a scene's closed chain at its
    consistent moving state (the simulator's own call, in the compiled core); on the paper's
    closed chain, the unit in which figures are reported."""
    s = setup(key, gravity=gravity)
    sim = s.simulators["rk4"]
    q, v, tau = s.state.q, s.state.v, np.zeros(sim.nv)
    accelerations = sim.contacts.accelerations
    return lambda: accelerations(q, v, tau)
