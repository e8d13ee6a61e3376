"""Recording a run: the state, the torque and the contact forces at each control instant; every
derived quantity (contact frames, normal and tangential forces, margins, constraint violation,
energies, ranks) computed once after the run, vectorised over the rows."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..exceptions import ShapeError
from ..friction import friction_margins, split_forces
from ..grasp import Grasp
from ..spatial import planar_coordinates
from .results import SINGULAR_CONSTRAINT, Event, SimulationResult

#: Relative singular-value threshold of the constraint-Jacobian rank decisions.
RANK_RTOL = 1e-8


class Recorder:
    """Preallocated buffers of a run, one row per recorded instant (see :meth:`record`)."""

    def __init__(self, grasp: Grasp, capacity: int):
        self.grasp = grasp
        self.n = 0
        capacity = max(int(capacity), 1)
        self._arrays = {
            "t": np.empty(capacity),
            "step": np.empty(capacity, dtype=int),
            "q": np.empty((capacity, grasp.nq)),
            "v": np.empty((capacity, grasp.nv)),
            "tau": np.empty((capacity, grasp.M)),
            "forces": np.empty((capacity, grasp.L, grasp.d)),
        }
        self.controller: dict[str, list] = {}
        self.contact_records: dict[str, list] = {}

    def record(self, t: float, step: int, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
               forces: np.ndarray, report: dict | None, contact_report: dict | None = None
               ) -> None:
        """Append one row: the state (q, v) of the whole model at t, the hand torque (M,) applied
        from t on, the contact forces (L, d) it produces there, the controller's report and the
        contact model's."""
        if self.n == self._arrays["t"].shape[0]:
            for name, a in self._arrays.items():
                self._arrays[name] = np.concatenate([a, np.empty_like(a)])
        r = self.n
        row = self._arrays
        row["t"][r], row["step"][r], row["q"][r], row["v"][r] = t, step, q, v
        row["tau"][r], row["forces"][r] = tau, forces
        for columns, values in ((self.controller, report), (self.contact_records, contact_report)):
            for key, value in (values or {}).items():
                columns.setdefault(str(key), [None] * r).append(np.array(value, dtype=float))
            for column in columns.values():
                if len(column) < r + 1:
                    column.append(None)
        self.n += 1

    def result(self, *, events: list[Event], **metadata) -> SimulationResult:
        """The :class:`SimulationResult` of the rows recorded so far, with every derived quantity
        computed now (``metadata``: dt, period, integrator, steps, wall_time, stopped_early)."""
        grasp, n = self.grasp, self.n
        a = {name: values[:n] for name, values in self._arrays.items()}
        derived = trajectory_quantities(grasp, a["q"], a["v"], a["forces"])
        events = sorted([*events, *_singular_events(a["t"], a["step"], derived.pop("rank"),
                                                   _rank(grasp.initial_state().A_O))],
                        key=lambda e: (e.t, e.kind))
        return SimulationResult(
            t=a["t"], q=a["q"], v=a["v"], tau=a["tau"], forces=a["forces"], **derived,
            controller=_stacked(self.controller), contact_records=_stacked(self.contact_records),
            events=tuple(events), mode=grasp.mode,
            object_height=grasp.object_height, contact_names=grasp.names,
            joint_names=_joint_names(grasp), mu=grasp.mu, **metadata)



def _stacked(columns: dict[str, list]) -> dict[str, np.ndarray]:
    """Each key's rows stacked into one array (T, ...), NaN where a row has no value."""
    out = {}
    for key, column in columns.items():
        template = next(x for x in column if x is not None)
        rows = []
        for x in column:
            if x is None:
                rows.append(np.full(template.shape, np.nan))
            elif x.shape != template.shape:
                raise ShapeError(f"report {key!r} changed shape from {template.shape} to "
                                 f"{x.shape}")
            else:
                rows.append(x)
        out[key] = np.stack(rows)
    return out

def trajectory_quantities(grasp: Grasp, q: np.ndarray, v: np.ndarray,
                          forces: np.ndarray) -> dict[str, np.ndarray]:
    """What a run's rows imply, computed after the run.

    Args:
        grasp: the grasp simulated.
        q: (T, nq) whole-model configurations.
        v: (T, nv) whole-model velocities.
        forces: (T, L, d) contact forces [N], world axes.
    Returns:
        object_pose (T, 3 or 7), object_twist (T, D), normal_forces (T, L),
        tangential_forces (T, L, d - 1), friction_margins (T, L), position_violation (T,) [m],
        velocity_violation (T,) [m/s], kinetic_energy, potential_energy, energy (T,) [J] and
        rank (T,) the rank of A_O at each row.
    """
    T, L, d, D = q.shape[0], grasp.L, grasp.d, grasp.D
    normals, tangents = np.empty((T, L, 3)), np.empty((T, L, d - 1, 3))
    separation = np.empty((T, L, 3))
    A_O = np.empty((T, grasp.Ld, grasp.M + D))
    twist = np.empty((T, D))
    pose = np.empty((T, 3 if grasp.mode == "planar" else 7))
    kinetic, potential = np.empty(T), np.empty(T)
    model, data = grasp.model, grasp.data
    for k in range(T):
        hand_q, hand_v, object_pose, twist[k] = grasp.split(q[k], v[k])
        s = grasp.state(hand_q, object_pose)
        normals[k], tangents[k] = s.normals, s.tangents
        separation[k] = s.points - s.object_points
        A_O[k] = s.A_O
        pose[k] = (planar_coordinates(object_pose) if grasp.mode == "planar"
                   else q[k, grasp.hand.nq:])
        kinetic[k] = pin.computeKineticEnergy(model, data, q[k], v[k])
        potential[k] = pin.computePotentialEnergy(model, data, q[k])
    if grasp.mode == "planar" and T:
        pose[:, 2] = np.unwrap(pose[:, 2])
    normal, tangential = split_forces(normals, tangents, forces)
    hand_v_and_twist = np.concatenate([v[:, :grasp.M], twist], axis=1)
    relative = np.einsum("kij,kj->ki", A_O, hand_v_and_twist).reshape(T, L, d)
    return {
        "object_pose": pose,
        "object_twist": twist,
        "normal_forces": normal,
        "tangential_forces": tangential,
        "friction_margins": friction_margins(normals, tangents, forces, grasp.mu),
        "position_violation": np.linalg.norm(separation, axis=2).max(axis=1, initial=0.0),
        "velocity_violation": np.linalg.norm(relative, axis=2).max(axis=1, initial=0.0),
        "kinetic_energy": kinetic,
        "potential_energy": potential,
        "energy": kinetic + potential,
        "rank": _rank(A_O),
    }


def _rank(A: np.ndarray) -> np.ndarray | int:
    """Rank of a matrix, or of each matrix of a stack (batched SVD)."""
    if A.size == 0:
        return np.zeros(A.shape[:-2], dtype=int) if A.ndim > 2 else 0
    s = np.linalg.svd(A, compute_uv=False)
    threshold = RANK_RTOL * np.maximum(s[..., :1], 1e-300)
    return np.sum(s > threshold, axis=-1)


def _singular_events(t: np.ndarray, step: np.ndarray, rank: np.ndarray,
                     initial: int) -> list[Event]:
    """One event per episode of rows whose A_O rank is below the grasp's initial rank."""
    events, inside = [], False
    for k in range(t.size):
        lost = bool(rank[k] < initial)
        if lost and not inside:
            events.append(Event(
                SINGULAR_CONSTRAINT, float(t[k]), int(step[k]), None, None, float(rank[k]),
                f"the constraint Jacobian lost rank: {int(rank[k])} < {int(initial)} (initial)"))
        inside = lost
    return events


def _joint_names(grasp: Grasp) -> tuple[str, ...]:
    """One label per hand velocity: the joint names when every joint has one DoF."""
    names = tuple(grasp.hand.joint_names)
    return names if len(names) == grasp.M else tuple(f"v{i}" for i in range(grasp.M))
