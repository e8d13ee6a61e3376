"""What the simulator samples: the controller protocol, and two trivial controllers."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from .. import validation
from ..exceptions import ShapeError
from .state import SimState

#: Default control period [s].
DEFAULT_PERIOD = 1e-3


@runtime_checkable
class Controller(Protocol):
    """What :meth:`Simulator.run` samples every ``period`` seconds (zero-order hold).

    Attributes:
        period: sampling period [s]; must be a multiple of the simulator's dt (1e-9 relative).
    """

    period: float

    def reset(self, state: SimState) -> None:
        """Called once before the run with the initial state."""

    def __call__(self, t: float, state: SimState, f_measured: np.ndarray) -> np.ndarray:
        """The joint torques (M,) [N m or N] to hold until the next sample.

        Args:
            t: the sampling instant [s].
            state: the state at t.
            f_measured: (Ld,) contact forces by the fingers on the object, world axes [N], at this
                state under the torque held during the previous period (zero at t = 0).
        """

    def report(self) -> dict[str, np.ndarray]:
        """Latest internal values to record (key -> array of fixed shape); may be empty."""


def check_period(period) -> float:
    """A control period [s]: a finite number in (0, validation.MAX_TIME]."""
    return validation.duration(period, "controller period")


class ZeroTorque:
    """tau = 0 at every sample."""

    def __init__(self, period: float = DEFAULT_PERIOD):
        self.period = check_period(period)
        self._zeros = np.zeros(0)

    def reset(self, state: SimState) -> None:
        self._zeros = np.zeros(state.grasp.M)

    def __call__(self, t: float, state: SimState, f_measured: np.ndarray) -> np.ndarray:
        if self._zeros.shape[0] != state.grasp.M:
            self.reset(state)
        return self._zeros.copy()

    def report(self) -> dict[str, np.ndarray]:
        return {}


class ConstantTorque:
    """A constant torque (M,) [N m or N] at every sample."""

    def __init__(self, tau, period: float = DEFAULT_PERIOD):
        tau = validation.array(tau, "tau", shape=(None,), what="a finite vector of torques")
        tau.setflags(write=False)
        self.tau = tau
        self.period = check_period(period)

    def reset(self, state: SimState) -> None:
        if self.tau.shape != (state.grasp.M,):
            raise ShapeError(
                f"constant torque has {self.tau.size} entries, the hand has {state.grasp.M} "
                "joints"
            )

    def __call__(self, t: float, state: SimState, f_measured: np.ndarray) -> np.ndarray:
        return self.tau.copy()

    def report(self) -> dict[str, np.ndarray]:
        return {}
