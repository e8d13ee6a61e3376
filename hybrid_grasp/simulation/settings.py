"""Settings of a simulated run (validated on construction)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from .. import validation
from .frictional import FrictionalSettings
from .integrators import INTEGRATORS
from .simulator import CONTACT_MODELS, DEFAULT_DT


@dataclass(frozen=True)
class SimulationSettings:
    """How a scenario is simulated.

    Attributes:
        dt: dynamics time step [s] (of every contact model, unless ``frictional.dt`` sets the
            frictional models'; choose it with :func:`hybrid_grasp.timestep.check_timestep`).
        duration: simulated time [s].
        integrator: ``"rk4"`` or ``"euler"`` (:mod:`hybrid_grasp.simulation.integrators`), for
            bilateral contacts.
        gravity: False: zero gravity for the whole run.
        stop_on_slip: stop at the first friction-cone violation (bilateral) or slide or
            separation (frictional).
        contacts: ``"bilateral"`` (the paper's model) or ``"frictional"``
            (:mod:`hybrid_grasp.simulation.frictional`).
        frictional: the frictional model's settings.
    """

    dt: float = DEFAULT_DT
    duration: float = 1.0
    integrator: str = "rk4"
    gravity: bool = True
    stop_on_slip: bool = False
    contacts: str = "bilateral"
    frictional: FrictionalSettings = field(default_factory=FrictionalSettings)

    def __post_init__(self):
        values = {
            "dt": validation.time_step(self.dt, "dt"),
            "duration": validation.duration(self.duration, "duration"),
            "gravity": validation.boolean(self.gravity, "gravity"),
            "stop_on_slip": validation.boolean(self.stop_on_slip, "stop_on_slip"),
        }
        validation.choice(self.integrator, "integrator", INTEGRATORS)
        validation.choice(self.contacts, "contacts", CONTACT_MODELS)
        for name, value in values.items():
            object.__setattr__(self, name, value)

    def _own_step(self, contacts: str) -> bool:
        """Whether a contact model runs at ``frictional.dt`` (the frictional models, when it is
        given) rather than at ``dt``."""
        return contacts != "bilateral" and self.frictional.dt is not None

    def dt_of(self, contacts: str) -> float:
        """The time step [s] of a contact model: ``frictional.dt`` for the frictional models
        (``"frictional"``, ``"mujoco"``) when given, else ``dt``."""
        return self.frictional.dt if self._own_step(contacts) else self.dt

    def with_step(self, dt: float) -> SimulationSettings:
        """These settings with the step of their contact model (:meth:`dt_of`) set to dt [s]."""
        if self._own_step(self.contacts):
            return replace(self, frictional=replace(self.frictional, dt=dt))
        return replace(self, dt=dt)

    def time_steps(self) -> dict[str, float]:
        """The time steps a run of these settings uses, by their scenario key:
        ``simulation.dt`` (the bilateral run, also the reference of a frictional one), and
        ``simulation.frictional.dt`` when a frictional run sets it."""
        steps = {"simulation.dt": self.dt}
        if self._own_step(self.contacts):
            steps["simulation.frictional.dt"] = self.frictional.dt
        return steps
