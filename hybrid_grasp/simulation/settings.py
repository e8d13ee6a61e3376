"""Settings of a simulated run (validated on construction)."""

from __future__ import annotations

from dataclasses import dataclass

from .. import validation
from .integrators import INTEGRATORS
from .simulator import DEFAULT_DT


@dataclass(frozen=True)
class SimulationSettings:
    """How a scenario is simulated.

    Attributes:
        dt: dynamics time step [s].
        duration: simulated time [s].
        integrator: ``"rk4"`` or ``"euler"`` (:mod:`hybrid_grasp.simulation.integrators`).
        gravity: False: zero gravity for the whole run.
        stop_on_slip: stop at the first friction-cone violation.
    """

    dt: float = DEFAULT_DT
    duration: float = 1.0
    integrator: str = "rk4"
    gravity: bool = True
    stop_on_slip: bool = False

    def __post_init__(self):
        values = {
            "dt": validation.time_step(self.dt, "dt"),
            "duration": validation.duration(self.duration, "duration"),
            "gravity": validation.boolean(self.gravity, "gravity"),
            "stop_on_slip": validation.boolean(self.stop_on_slip, "stop_on_slip"),
        }
        validation.choice(self.integrator, "integrator", INTEGRATORS)
        for name, value in values.items():
            object.__setattr__(self, name, value)
