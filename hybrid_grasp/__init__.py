"""hybrid_grasp: robot hands holding objects under hybrid active/passive closure.

The package follows the paper's story, one concept per module:

* :mod:`~hybrid_grasp.hand` - the hand from URDF (Pinocchio), planar or spatial; M_q, h_q (12).
* :mod:`~hybrid_grasp.rigid_object` - the object, Sigma_O, D_GO, M_Or, h_Or (eqs. (1), (11), (13)).
* :mod:`~hybrid_grasp.contacts` - contacts on any link; J, G_O, A_O (eqs. (2)-(4)).
* :mod:`~hybrid_grasp.closure` - the canonical decomposition, SAFC, SPFC, internal forces
  (Sec. IV-VI).
* :mod:`~hybrid_grasp.dynamics` - dynamics terms, h~_Or and h~_q (eqs. (29), (34)).
* :mod:`~hybrid_grasp.internal_forces` - the force map, friction cones, the optimiser (Sec. VII).
* :mod:`~hybrid_grasp.controller` - the law (36) with the servos (45)-(46).
* :mod:`~hybrid_grasp.trajectory` - desired motions of Sigma_O.
* :mod:`~hybrid_grasp.simulator`, :mod:`~hybrid_grasp.results` - closed-chain simulation, records.
* :mod:`~hybrid_grasp.experiment`, :mod:`~hybrid_grasp.plots` - the main job (``hybrid-grasp run``).
* :mod:`~hybrid_grasp.visualization` - meshcat scenes.
* :mod:`~hybrid_grasp.scenario`, :mod:`~hybrid_grasp.cli` - scenario files, the command line.
"""

from .closure import ClosureDecomposition, decompose
from .contacts import Contact, ContactKinematics, Grasp
from .controller import HybridClosureController
from .exceptions import HybridGraspError
from .hand import HandModel
from .internal_forces import InternalForceOptimizer
from .rigid_object import RigidObject
from .scenario import Scenario, load_scenario
from .simulator import Simulator
from .trajectory import DesiredMotion

__all__ = [
    "ClosureDecomposition",
    "Contact",
    "ContactKinematics",
    "DesiredMotion",
    "Grasp",
    "HandModel",
    "HybridClosureController",
    "HybridGraspError",
    "InternalForceOptimizer",
    "RigidObject",
    "Scenario",
    "Simulator",
    "decompose",
    "load_scenario",
]
__version__ = "0.1.0"
