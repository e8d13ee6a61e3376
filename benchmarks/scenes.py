"""Benchmark scenes: a registry of grasps, each with a consistent state, a controller, simulators.

Problem: time the library's layers (contact layer, closure decomposition, internal-force QP, control
step, simulator step) on grasps of growing size, always through the public API, so that the
figures say what a user pays. Strategy, after mink's benchmark scenes: a small registry of
:class:`Scene` (``key``, ``label``, ``build``); ``build()`` returns a :class:`SceneSetup` holding
the grasp, a consistent state (the simulator's projected initial state, moving where the grasp
allows), the controller (or the reason it cannot step) and one simulator per integrator.

The scenes
    ``paper``        the planar two-finger hand of the paper's Sec. VIII (``load_scenario()``):
                     M = 4, L = 3, a~ = 1, p = 2.
    ``allegro-4``    Allegro right hand: the palm and the distal phalanges of thumb, index and
                     middle finger (an object pressed against the palm): M = 16, L = 4, a~ = 3,
                     p = 3, not hyperstatic.
    ``allegro-8``    two contacts on each distal phalanx (thumb, index, middle, ring): L = 8,
                     a~ = 2.
    ``allegro-12``   three collinear contacts on each distal phalanx (a line contact along each
                     fingertip pad, sampled at three points): L = 12, a~ = 2.
    ``spatial-30x40`` a synthetic spatial hand of 6 fingers x 5 revolute joints (alternating axes)
                     with 40 contacts on every link and the palm, for scaling (a~ = 0).

Why several contacts per link for L >= 8. A point contact removes 3 of the 22 degrees of freedom of
hand (M = 16) and object (D = 6); two contacts on one link remove only 5 (the pair can still turn
about the line through both), three collinear ones also 5. Eight or twelve contacts on distinct
phalanges remove 24 or more, which leaves a~ = 0 (checked over all subsets of the 12 phalanges:
every 8-subset gives a~ = 0), a power grasp that the controller has nothing to move in. With pairs
or lines on the four distal phalanges the object keeps a~ = 2 active directions. And since
Ld = 3 L > M + D = 22 for L >= 8, those grasps are necessarily hyperstatic
(dim ker J^T ∩ ker G_O >= Ld - 22): their controller uses the explicit least-norm choice of
contact forces (``HybridClosureController(least_norm=True)``).

Contacts are declared in world coordinates at the link points that forward kinematics gives at q0
(``Contact(link, point_world, normal_world, mu)``), each normal pointing from its contact to the
contacts' centroid; the object is a box around the contacts, centred on their centroid.
"""

from __future__ import annotations

import dataclasses
import functools
import tempfile
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from hybrid_grasp import Contact, Grasp, HandModel, RigidObject, decompose, load_scenario
from hybrid_grasp.closure import ClosureDecomposition
from hybrid_grasp.controller import GraspState, HybridClosureController, evaluate_state
from hybrid_grasp.exceptions import HyperstaticGraspError
from hybrid_grasp.experiment import build_controller
from hybrid_grasp.internal_forces import (
    InternalForceMap,
    InternalForceOptimizer,
    internal_force_map,
)
from hybrid_grasp.simulator import INTEGRATORS, SimState, Simulator
from hybrid_grasp.trajectory import DesiredMotion, MotionSettings

#: Friction coefficient of the Allegro and synthetic scenes' contacts.
MU = 0.8
#: Mass of the Allegro scenes' object [kg].
ALLEGRO_OBJECT_MASS = 0.2
#: A slightly closed Allegro posture [rad] (index, thumb, middle, ring; 4 joints each).
ALLEGRO_Q0 = np.array([0.1, 0.6, 0.5, 0.4, 1.0, 0.4, 0.5, 0.6,
                       0.0, 0.7, 0.6, 0.5, -0.1, 0.3, 0.3, 0.3])
#: The distal phalanx of each Allegro finger (its tip link is merged into it by Pinocchio).
ALLEGRO_DISTAL = {"index": "link_3.0", "thumb": "link_15.0", "middle": "link_7.0",
                  "ring": "link_11.0"}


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
    def grasp_state(self) -> GraspState:
        """Contact layer, decomposition, dynamics and bases at the state."""
        return evaluate_state(self.grasp, self.q, self.v, self.object_pose, self.v_O,
                              lambda_choice=self.lambda_choice)

    def force_map(self) -> InternalForceMap:
        """f = f0 + F f~ at the state for the wrench that holds the object (u_p = 0).

        Hyperstatic grasps take the least-norm contact forces (``least_norm=True``).
        """
        s = self.grasp_state()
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
    kin = grasp.kinematics(grasp.q0)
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
    kin = grasp.kinematics(state.hand_q, state.object_pose)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        dec = decompose(kin.J, kin.G_O)
    blocker = no_controller
    if controller is not None and blocker is None:
        _, f = sim.accelerations_and_forces(state, np.zeros(grasp.M))
        blocker = _first_step_blocker(controller, state, f)
    return SceneSetup(grasp, state, dec, optimizer, simulators,
                      controller if blocker is None else None, blocker)


def _box_around(points: np.ndarray, mass: float, margin: float = 0.004) -> RigidObject:
    """A uniform box, world-aligned, centred on the points' centroid, reaching every point."""
    centre = points.mean(axis=0)
    half = np.abs(points - centre).max(axis=0) + margin
    return RigidObject.create(mass, center_of_gravity=centre, size=(2.0 * half).tolist())


def _grasp_at_link_points(hand: HandModel, q0: np.ndarray, specs, mass: float,
                          mu: float = MU) -> Grasp:
    """Contacts at link points (link, point in the link frame [m]) read in the world at q0."""
    points = np.array([hand.link_pose(q0, link).act(np.asarray(p, float)) for link, p in specs])
    centre = points.mean(axis=0)
    contacts = []
    for i, ((link, _), p) in enumerate(zip(specs, points, strict=True)):
        normal = (centre - p) / np.linalg.norm(centre - p)
        contacts.append(Contact(link, p.tolist(), normal.tolist(), mu, name=f"C{i}:{link}"))
    return Grasp(hand, _box_around(points, mass), contacts, q0)


def _hold_still(grasp: Grasp, optimizer: InternalForceOptimizer) -> HybridClosureController:
    """The controller with default gains, holding the object at its initial pose.

    Hyperstatic grasps (every spatial grasp with Ld > M + D) get the controller's explicit
    least-norm choice of contact forces.
    """
    motion = DesiredMotion(grasp.object.pose, MotionSettings(), grasp.mode)
    kin = grasp.kinematics(grasp.q0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        hyperstatic = decompose(kin.J, kin.G_O).classes.hyperstatic
    return HybridClosureController(grasp, motion, optimizer=optimizer, least_norm=hyperstatic)


def _gravity(gravity: bool) -> np.ndarray | None:
    """The hand's default gravity (None) or none at all."""
    return None if gravity else np.zeros(3)


# ---------------------------------------------------------------------- the paper's hand
def build_paper(*, gravity: bool = True) -> SceneSetup:
    """The paper's Sec. VIII scenario (its controller settings; gravity optional)."""
    scenario = load_scenario()
    if not gravity:
        hand = HandModel(scenario.hand.model, "planar", gravity=np.zeros(3),
                         urdf_path=scenario.hand.urdf_path)
        scenario = dataclasses.replace(scenario, hand=hand)
    grasp = scenario.grasp()
    return assemble(grasp, scenario.internal_forces, build_controller(scenario, grasp))


# ---------------------------------------------------------------------- the Allegro hand
@functools.cache
def _allegro_hand(gravity: bool) -> HandModel:
    return HandModel.from_urdf("allegro_right_hand", "spatial", gravity=_gravity(gravity))


#: (link, point in the link frame [m]) of each Allegro scene's contacts.
ALLEGRO_CONTACTS = {
    4: (("palm_link", (0.01, 0.0, -0.03)),
        (ALLEGRO_DISTAL["thumb"], (0.0, 0.0, 0.03)),
        (ALLEGRO_DISTAL["index"], (0.0, 0.0, 0.02)),
        (ALLEGRO_DISTAL["middle"], (0.0, 0.0, 0.02))),
    8: tuple((link, (0.0, 0.0, z)) for link in ALLEGRO_DISTAL.values() for z in (0.01, 0.025)),
    12: tuple((link, (0.0, 0.0, z)) for link in ALLEGRO_DISTAL.values()
              for z in (0.005, 0.015, 0.025)),
}


def allegro_grasp(n_contacts: int, *, gravity: bool = True) -> Grasp:
    """The Allegro grasp with 4, 8 or 12 contacts (see the module docstring)."""
    return _grasp_at_link_points(_allegro_hand(gravity), ALLEGRO_Q0,
                                 ALLEGRO_CONTACTS[n_contacts], ALLEGRO_OBJECT_MASS)


def build_allegro(n_contacts: int, *, gravity: bool = True) -> SceneSetup:
    grasp = allegro_grasp(n_contacts, gravity=gravity)
    optimizer = InternalForceOptimizer(fallback=True)
    return assemble(grasp, optimizer, _hold_still(grasp, optimizer))


# ---------------------------------------------------------------------- the synthetic hand
SYNTHETIC_FINGERS = 6
SYNTHETIC_JOINTS_PER_FINGER = 5
SYNTHETIC_LINK_LENGTH = 0.03  # [m]
SYNTHETIC_LINK_MASS = 0.02  # [kg]
SYNTHETIC_PALM_RADIUS = 0.05  # [m]
#: Palm contact points [m] (on the palm's top face, z = 0).
SYNTHETIC_PALM_POINTS = ((0.015, 0.0, 0.0), (-0.015, 0.0, 0.0), (0.0, 0.015, 0.0),
                         (0.0, -0.015, 0.0))


def synthetic_hand_urdf(fingers: int = SYNTHETIC_FINGERS,
                        joints_per_finger: int = SYNTHETIC_JOINTS_PER_FINGER) -> str:
    """URDF text of a spatial hand: ``fingers`` chains of revolute joints on a circle of the palm.

    Finger k is rooted at angle 2 pi k / fingers on a circle of radius 0.05 m, pointing up (+z);
    its joint axes alternate between the finger's tangential (flexion, local y) and radial
    (abduction, local x) directions; links are uniform rods of 0.03 m and 0.02 kg along local z.
    """
    length, mass, radius = SYNTHETIC_LINK_LENGTH, SYNTHETIC_LINK_MASS, 0.004
    i_axial = 0.5 * mass * radius**2
    i_transverse = mass * (3 * radius**2 + length**2) / 12.0
    inertial = (
        f'<inertial><origin xyz="0 0 {length / 2}" rpy="0 0 0"/><mass value="{mass}"/>'
        f'<inertia ixx="{i_transverse}" ixy="0" ixz="0" iyy="{i_transverse}" iyz="0" '
        f'izz="{i_axial}"/></inertial>'
    )
    lines = ['<?xml version="1.0"?>', '<robot name="synthetic_spatial_hand">',
             '<link name="palm"/>']
    for k in range(fingers):
        angle = 2.0 * np.pi * k / fingers
        parent = "palm"
        for j in range(joints_per_finger):
            link = f"finger{k}_link{j}"
            if j == 0:
                x, y = SYNTHETIC_PALM_RADIUS * np.cos(angle), SYNTHETIC_PALM_RADIUS * np.sin(angle)
                origin = f'<origin xyz="{x} {y} 0" rpy="0 0 {angle}"/>'
            else:
                origin = f'<origin xyz="0 0 {length}" rpy="0 0 0"/>'
            axis = "0 1 0" if j % 2 == 0 else "1 0 0"
            lines.append(f'<link name="{link}">{inertial}</link>')
            lines.append(
                f'<joint name="finger{k}_joint{j}" type="revolute"><parent link="{parent}"/>'
                f'<child link="{link}"/>{origin}<axis xyz="{axis}"/>'
                '<limit lower="-3.14" upper="3.14" effort="10" velocity="10"/></joint>'
            )
            parent = link
    lines.append("</robot>")
    return "\n".join(lines)


@functools.cache
def _synthetic_hand(gravity: bool) -> HandModel:
    folder = Path(tempfile.mkdtemp(prefix="hybrid_grasp_bench_"))
    path = folder / "synthetic_spatial_hand.urdf"
    path.write_text(synthetic_hand_urdf())
    return HandModel.from_urdf(path, "spatial", gravity=_gravity(gravity))


def synthetic_grasp(*, gravity: bool = True) -> Grasp:
    """30 joints, 40 contacts: one on every link at 2/3 of its length, a second one on each
    distal link at 1/3, and four on the palm; fingers flexed inward, a little alternating
    abduction."""
    hand = _synthetic_hand(gravity)
    q0 = np.empty(hand.nq)
    for k in range(SYNTHETIC_FINGERS):
        for j in range(SYNTHETIC_JOINTS_PER_FINGER):
            flexion = j % 2 == 0
            q0[k * SYNTHETIC_JOINTS_PER_FINGER + j] = (
                -0.35 if flexion else 0.05 * (-1) ** (k + j))
    L = SYNTHETIC_LINK_LENGTH
    specs = []
    for k in range(SYNTHETIC_FINGERS):
        for j in range(SYNTHETIC_JOINTS_PER_FINGER):
            specs.append((f"finger{k}_link{j}", (0.0, 0.0, 2.0 * L / 3.0)))
        specs.append((f"finger{k}_link{SYNTHETIC_JOINTS_PER_FINGER - 1}", (0.0, 0.0, L / 3.0)))
    specs += [("palm", p) for p in SYNTHETIC_PALM_POINTS]
    return _grasp_at_link_points(hand, q0, specs, mass=0.3)


def build_synthetic(*, gravity: bool = True) -> SceneSetup:
    grasp = synthetic_grasp(gravity=gravity)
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
