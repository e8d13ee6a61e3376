"""Closed-chain simulation of a grasp under a sampled controller (Sec. VIII).

* :mod:`~hybrid_grasp.simulation.state` - :class:`SimState`, the whole model's (q, v) at a time;
* :mod:`~hybrid_grasp.simulation.controllers` - the :class:`Controller` protocol,
  :class:`ZeroTorque`, :class:`ConstantTorque`;
* :mod:`~hybrid_grasp.simulation.bilateral` - the paper's contact model: bilateral point
  constraints, their friction checks and slip events;
* :mod:`~hybrid_grasp.simulation.bilateral_dynamics` - its dynamics, the readable reference:
  Pinocchio's ``constraintDynamics``, the integration step, the projection onto the constraint;
* :mod:`~hybrid_grasp.simulation.compiled` - the same dynamics in the compiled core (the
  default);
* :mod:`~hybrid_grasp.simulation.frictional` - the second contact model: unilateral Coulomb
  contacts between the hand's and the object's shapes, Pinocchio's ADMM / PGS solvers;
* :mod:`~hybrid_grasp.simulation.integrators` - commutator-free RK4 and semi-implicit Euler;
* :mod:`~hybrid_grasp.simulation.simulator` - :class:`Simulator`, the run loop;
* :mod:`~hybrid_grasp.simulation.recorder` - the records, and what is computed from them after
  a run;
* :mod:`~hybrid_grasp.simulation.results` - :class:`SimulationResult` and :class:`Event`;
* :mod:`~hybrid_grasp.simulation.settings` - :class:`SimulationSettings`.
"""

from .controllers import ConstantTorque, Controller, ZeroTorque
from .frictional import FrictionalSettings
from .integrators import INTEGRATORS
from .results import (
    DIMENSION_CHANGE,
    GRASP_LOST,
    SEPARATION,
    SINGULAR_CONSTRAINT,
    SLIP,
    Event,
    SimulationResult,
)
from .settings import SimulationSettings
from .simulator import CONTACT_MODELS, DEFAULT_DT, Simulator
from .state import SimState

__all__ = [
    "CONTACT_MODELS",
    "DEFAULT_DT",
    "INTEGRATORS",
    "DIMENSION_CHANGE",
    "GRASP_LOST",
    "SEPARATION",
    "SINGULAR_CONSTRAINT",
    "SLIP",
    "ConstantTorque",
    "Controller",
    "Event",
    "FrictionalSettings",
    "SimState",
    "SimulationResult",
    "SimulationSettings",
    "Simulator",
    "ZeroTorque",
]
