"""hybrid_grasp: robot hands holding objects under hybrid active/passive closure.

The package follows the paper's story, one concept per module (see the docs' front page for where
each equation lives):

* :mod:`~hybrid_grasp.hand`, :mod:`~hybrid_grasp.descriptions` - the hand from URDF (Pinocchio),
  planar or spatial, and where hand models live.
* :mod:`~hybrid_grasp.rigid_object` - the object, Sigma_O, D_GO, M_Or, h_Or (eqs. (1), (11), (13)).
* :mod:`~hybrid_grasp.contacts` - contact declarations, G_O (eqs. (2)-(4)).
* :mod:`~hybrid_grasp.grasp` - the grasp: one Pinocchio model and data, updated once per state
  (J, G_O, M_q, h_q, M_Or, h_Or, J' q').
* :mod:`~hybrid_grasp.inverse_kinematics` - hand configurations that keep the contacts.
* :mod:`~hybrid_grasp.subspaces`, :mod:`~hybrid_grasp.closure` - the canonical decomposition,
  SAFC, SPFC, internal forces (Sec. IV-VI).
* :mod:`~hybrid_grasp.dynamics` - h~_Or and h~_q (eqs. (29), (34)).
* :mod:`~hybrid_grasp.friction` - friction cones (eq. (9)).
* :mod:`~hybrid_grasp.internal_forces` - the force map and the optimiser (Sec. VII), on
  :mod:`~hybrid_grasp.qp` (ProxQP) and :mod:`~hybrid_grasp.conic` (Clarabel).
* :mod:`~hybrid_grasp.trajectory` - desired motions of Sigma_O.
* :mod:`~hybrid_grasp.controller` - the law (36) with the servos (45)-(46).
* :mod:`~hybrid_grasp.simulation` - closed-chain simulation, records.
* :mod:`~hybrid_grasp.experiment`, :mod:`~hybrid_grasp.plots` - the main job (``hybrid-grasp run``).
* :mod:`~hybrid_grasp.visualization` - meshcat scenes.
* :mod:`~hybrid_grasp.scenario`, :mod:`~hybrid_grasp.cli` - scenario files, the command line.
* utilities: :mod:`~hybrid_grasp.spatial` (rigid-body algebra), :mod:`~hybrid_grasp.inertia`,
  :mod:`~hybrid_grasp.validation`, :mod:`~hybrid_grasp.files`, :mod:`~hybrid_grasp.progress`,
  :mod:`~hybrid_grasp.exceptions`.
"""

from . import experiment
from .closure import ClosureDecomposition, decompose
from .contacts import Contact
from .controller import ControllerSettings, HybridClosureController
from .exceptions import HybridGraspError
from .grasp import Grasp, GraspState
from .hand import HandModel
from .internal_forces import InternalForceOptimizer, InternalForceSettings
from .rigid_object import RigidObject
from .scenario import Scenario, load_scenario
from .simulation import SimulationResult, SimulationSettings, Simulator
from .trajectory import DesiredMotion, MotionSettings

__all__ = [
    "ClosureDecomposition",
    "Contact",
    "ControllerSettings",
    "DesiredMotion",
    "Grasp",
    "GraspState",
    "HandModel",
    "HybridClosureController",
    "HybridGraspError",
    "InternalForceOptimizer",
    "InternalForceSettings",
    "MotionSettings",
    "RigidObject",
    "Scenario",
    "SimulationResult",
    "SimulationSettings",
    "Simulator",
    "decompose",
    "experiment",
    "load_scenario",
]
__version__ = "0.2.0"
