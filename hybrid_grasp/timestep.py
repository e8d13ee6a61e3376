"""Choosing a scenario's time step: its run at dt against the same run at a finer step.

A simulator step's error shrinks with dt at the integrator's order (RK4: fourth order in dt on
the bilateral contacts; the frictional models' velocity-level steps: first order), and the time a
run takes grows as 1 / dt. :func:`check_timestep` measures what a candidate dt costs in
accuracy: it runs the scenario (controller, contact model and all) at the candidate dt and at a
finer reference step, and compares the two at every control instant, where both record the same
quantities. The run at the reference step stands in for the exact solution: its own error is
smaller by (reference / dt)^order, so the differences are the candidate's error to a few
percent (for RK4 at a tenth of the step, 1e-4 of it).

On the paper's run (Sec. VIII, bilateral contacts, RK4, 1 ms control period) dt = 1e-3 s against
1e-4 s changes phi by about 1e-10 deg and the contact forces by about 1e-9 N: the built-in
scenario runs at 1e-3 s (``hybrid-grasp check-dt`` prints the figures).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from . import validation
from .exceptions import ConfigurationError
from .experiment import simulate
from .scenario import Scenario, check_timing
from .simulation import SimulationResult

#: The reference step, as a fraction of the candidate when none is given.
REFERENCE_FRACTION = 0.1


@dataclass(frozen=True)
class TimestepCheck:
    """The differences between a scenario's run at dt and at a finer reference step, over the
    control instants both record.

    Attributes:
        dt: the candidate step [s].
        reference_dt: the finer step [s].
        contacts: the contact model run.
        position_error: largest distance between the two runs' positions of Sigma_O [m].
        rotation_error: largest angle between their orientations of Sigma_O [rad].
        force_error: largest difference of a contact force component [N].
        torque_error: largest difference of a joint torque [N m or N].
        violation: the candidate run's largest constraint violation [m] (bilateral contacts).
        steps, reference_steps: the simulator steps of each run.
        wall_time, reference_wall_time: their wall times [s].
    """

    dt: float
    reference_dt: float
    contacts: str
    position_error: float
    rotation_error: float
    force_error: float
    torque_error: float
    violation: float
    steps: int
    reference_steps: int
    wall_time: float
    reference_wall_time: float

    def to_dict(self) -> dict:
        """Plain data for JSON; the rotation also in degrees."""
        return {**dataclasses.asdict(self), "rotation_error_deg": np.degrees(self.rotation_error)}


def check_timestep(scenario: Scenario, dt: float, reference_dt: float | None = None, *,
                   contacts: str | None = None, duration: float | None = None,
                   progress: bool | None = False) -> TimestepCheck:
    """Run a scenario at dt and at a finer reference step and compare the runs (see the module
    docstring).

    Args:
        scenario: the scenario (its controller, motion and contact model).
        dt: the candidate step [s] (the step of the contact model run: ``simulation.dt`` of
            bilateral runs, ``simulation.frictional.dt`` or ``simulation.dt`` of frictional ones).
        reference_dt: the finer step [s] (default dt / 10); the control period must be a whole
            multiple of both.
        contacts: overrides ``simulation.contacts`` (a frictional run compares the frictional
            runs, not their bilateral references).
        duration: overrides ``simulation.duration`` [s].
        progress: progress bars of the two runs (None: automatic).

    Raises:
        ConfigurationError: reference_dt is not finer than dt.
        ScenarioError: the control period is not a whole multiple of a step.
    """
    dt = validation.time_step(dt, "dt")
    reference_dt = validation.time_step(dt * REFERENCE_FRACTION if reference_dt is None
                                        else reference_dt, "reference_dt")
    if not reference_dt < dt:
        raise ConfigurationError("reference_dt", reference_dt, f"a step finer than dt = {dt} s")
    settings = scenario.simulation
    if contacts is not None:
        settings = dataclasses.replace(settings, contacts=contacts)
    if duration is not None:
        settings = dataclasses.replace(settings, duration=duration)
    runs = {}
    for step in (dt, reference_dt):
        run_settings = settings.with_step(step)
        check_timing(scenario.controller, run_settings)
        started = time.perf_counter()
        result, _, _ = simulate(scenario, run_settings, progress=progress)
        runs[step] = (result, time.perf_counter() - started)
    (result, wall), (reference, reference_wall) = runs[dt], runs[reference_dt]
    if result.t.shape != reference.t.shape or np.abs(result.t - reference.t).max() > 1e-9:
        raise ConfigurationError("dt", dt, f"a step whose run records the control instants of "
                                 f"the reference's ({result.t.size} against "
                                 f"{reference.t.size}: one run stopped early)")
    return TimestepCheck(
        dt=dt, reference_dt=reference_dt, contacts=settings.contacts,
        position_error=_largest(_positions(result) - _positions(reference), axis=1),
        rotation_error=_rotation_error(result, reference),
        force_error=_largest(result.forces - reference.forces),
        torque_error=_largest(result.tau - reference.tau),
        violation=float(np.max(result.position_violation, initial=0.0)),
        steps=int(result.steps), reference_steps=int(reference.steps),
        wall_time=wall, reference_wall_time=reference_wall)


def _largest(difference: np.ndarray, axis: int | None = None) -> float:
    """The largest entry (or row norm, along ``axis``) of a difference of two runs' records."""
    if axis is None:
        return float(np.max(np.abs(difference), initial=0.0))
    return float(np.max(np.linalg.norm(difference, axis=axis), initial=0.0))


def _positions(result: SimulationResult) -> np.ndarray:
    """(T, 3) positions of Sigma_O (planar: x, y and the constant height)."""
    return np.array([result.pose_at(k).translation for k in range(result.t.size)])


def _rotation_error(result: SimulationResult, reference: SimulationResult) -> float:
    """The largest angle between the two runs' orientations of Sigma_O [rad]."""
    return max(float(np.linalg.norm(pin.log3(result.pose_at(k).rotation.T
                                             @ reference.pose_at(k).rotation)))
               for k in range(result.t.size))
