"""hybrid_grasp: robot hands holding objects under hybrid active/passive closure.

The package follows the paper's story, one concept per module:

* :mod:`~hybrid_grasp.hand` - the hand from URDF (Pinocchio), planar or spatial; M_q, h_q
  (eq. (12)).
* :mod:`~hybrid_grasp.rigid_object` - the object, Sigma_O, D_GO, M_Or, h_Or (eqs. (1), (11), (13)).
* :mod:`~hybrid_grasp.contacts` - contacts on any link; J, G_O, A_O (eqs. (2)-(4)).
* :mod:`~hybrid_grasp.closure` - the canonical decomposition, SAFC, SPFC, internal forces
  (Sec. IV-VI).
* :mod:`~hybrid_grasp.scenario` - scenario files; :mod:`~hybrid_grasp.cli` - the command line.
"""

from .closure import ClosureDecomposition, decompose
from .contacts import Contact, ContactKinematics, Grasp
from .exceptions import HybridGraspError
from .hand import HandModel
from .rigid_object import RigidObject
from .scenario import Scenario, load_scenario

__all__ = [
    "ClosureDecomposition",
    "Contact",
    "ContactKinematics",
    "Grasp",
    "HandModel",
    "HybridGraspError",
    "RigidObject",
    "Scenario",
    "decompose",
    "load_scenario",
]
__version__ = "0.1.0"
