"""The simulated system's state: the grasp's whole-model configuration and velocity at a time."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..exceptions import SimulationError
from ..grasp import Grasp

#: |v| above which the state is a runaway [SI units of v].
RUNAWAY_SPEED = 1e6


def within_bounds(q: np.ndarray, v: np.ndarray) -> bool:
    """Whether v (nv,) is finite with |v| < RUNAWAY_SPEED and q (nq,) is finite."""
    return float(v @ v) < RUNAWAY_SPEED**2 and bool(np.isfinite(q).all())  # NaN: False


def check_state(q: np.ndarray, v: np.ndarray, step: int, t: float) -> None:
    """SimulationError (naming the step and time) unless :func:`within_bounds`."""
    if not within_bounds(q, v):
        raise out_of_bounds(q, v, step, t)


def out_of_bounds(q: np.ndarray, v: np.ndarray, step: int, t: float,
                  hint: str = "") -> SimulationError:
    """The SimulationError of a state that is not :func:`within_bounds` (what is wrong with it,
    the step and the time, then ``hint``)."""
    speed = float(np.linalg.norm(v))
    if np.all(np.isfinite(v)) and np.all(np.isfinite(q)):
        what = f"runaway state: |v| = {speed:.3g} > {RUNAWAY_SPEED:g}"
    else:
        what = "non-finite state (NaN or inf in q or v)"
    return SimulationError(what + hint, step=step, time=t)


@dataclass(frozen=True, eq=False)
class SimState:
    """The state of the simulated system at time t (arrays are read-only copies).

    Attributes:
        t: time [s].
        q: (nq,) configuration of the grasp's whole model (hand joints, then the object's joint:
            planar (x, y, cos, sin), spatial Pinocchio XYZQUAT).
        v: (nv,) velocity of the whole model (the object's part in its body frame, Pinocchio's).
        grasp: the grasp whose model the state belongs to.
    """

    t: float
    q: np.ndarray
    v: np.ndarray
    grasp: Grasp = field(repr=False, kw_only=True)

    def __post_init__(self):
        q = np.array(self.q, dtype=float).reshape(-1)
        v = np.array(self.v, dtype=float).reshape(-1)
        q.setflags(write=False)
        v.setflags(write=False)
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "v", v)
        object.__setattr__(self, "t", float(self.t))

    @classmethod
    def of_new_arrays(cls, t: float, q: np.ndarray, v: np.ndarray, grasp: Grasp) -> SimState:
        """The state of arrays q (nq,) and v (nv,) that nothing else holds (a step's new
        results), made read-only in place instead of copied."""
        if q.base is not None or v.base is not None:  # views of something else: copies
            return cls(t, q, v, grasp=grasp)
        q.setflags(write=False)
        v.setflags(write=False)
        self = object.__new__(cls)
        self.__dict__.update(t=float(t), q=q, v=v, grasp=grasp)  # (what __init__ would set)
        return self

    @property
    def hand_q(self) -> np.ndarray:
        """(nq_hand,) the hand's configuration."""
        return self.q[: self.grasp.hand.nq]

    @property
    def hand_v(self) -> np.ndarray:
        """(M,) the hand's joint velocities."""
        return self.v[: self.grasp.M]

    @property
    def object_pose(self) -> pin.SE3:
        """World placement of Sigma_O."""
        return self.grasp.split(self.q)[1]

    @property
    def object_twist(self) -> np.ndarray:
        """v_O (D,): velocity of Sigma_O's origin then angular velocity, world-aligned axes."""
        return self.grasp.split(self.q, self.v)[3]
