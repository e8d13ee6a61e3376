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
* :mod:`~hybrid_grasp.shapes`, :mod:`~hybrid_grasp.contact_detection`,
  :mod:`~hybrid_grasp.closing` - object shapes, contacts found from geometry, closing a hand.
* :mod:`~hybrid_grasp.simulation` - simulation with the paper's bilateral contacts or unilateral
  Coulomb contacts (and the MuJoCo peer), records; :mod:`~hybrid_grasp.holding` - does the grasp
  hold under friction?
* :mod:`~hybrid_grasp.quality` - quality measures, classical and hybrid;
  :mod:`~hybrid_grasp.batch`, :mod:`~hybrid_grasp.sampling` - datasets analysed in bulk.
* :mod:`~hybrid_grasp.experiment`, :mod:`~hybrid_grasp.plots` - the main job (``hybrid-grasp run``).
* :mod:`~hybrid_grasp.visualization` - meshcat scenes.
* :mod:`~hybrid_grasp.scenario`, :mod:`~hybrid_grasp.cli` - scenario files, the command line.
* utilities: :mod:`~hybrid_grasp.spatial` (rigid-body algebra), :mod:`~hybrid_grasp.inertia`,
  :mod:`~hybrid_grasp.validation`, :mod:`~hybrid_grasp.files`, :mod:`~hybrid_grasp.progress`,
  :mod:`~hybrid_grasp.exceptions`.
"""

import importlib

#: The package's names and the modules they live in (``None``: the name is a module). They are
#: imported on first use, so that ``import hybrid_grasp`` (and the command line's start) is quick.
_EXPORTS = {
    "ClosureDecomposition": "closure", "decompose": "closure", "Contact": "contacts",
    "ControllerSettings": "controller", "HybridClosureController": "controller",
    "HybridGraspError": "exceptions", "Grasp": "grasp", "GraspState": "grasp",
    "HandModel": "hand", "InternalForceOptimizer": "internal_forces",
    "InternalForceSettings": "internal_forces", "RigidObject": "rigid_object",
    "Scenario": "scenario", "load_scenario": "scenario", "SimulationResult": "simulation",
    "SimulationSettings": "simulation", "Simulator": "simulation",
    "DesiredMotion": "trajectory", "MotionSettings": "trajectory", "experiment": None,
    "grasp_quality": "quality", "run_batch": "batch",
}


def __getattr__(name: str):
    """A name of the package's API, or one of its modules, imported on first use."""
    if name.startswith("__"):
        raise AttributeError(name)
    home = _EXPORTS.get(name, name)
    try:
        module = importlib.import_module(f".{home or name}", __name__)
    except ModuleNotFoundError as exc:
        if exc.name != f"{__name__}.{home or name}":
            raise
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = module if home in (None, name) else getattr(module, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])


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
    "grasp_quality",
    "load_scenario",
    "run_batch",
]
__version__ = "0.2.0"
