"""What a simulation run records (Sec. VIII): the :class:`SimulationResult` container.

:class:`SimulationResult` holds one row per control instant of a run of
:meth:`hybrid_grasp.simulation.Simulator.run` (plus the state at which the run stopped, if it
stopped early) and the :class:`Event` list (friction-cone violations, constraint singularities).
Its files (CSV, JSON, NPZ) are written atomically through :mod:`hybrid_grasp.files`; its pictures
are drawn by :mod:`hybrid_grasp.plots`.

Conventions (as in :mod:`hybrid_grasp.contacts`): world axes, forces applied **by the fingers on the
object**, d = 2 (planar: x, y) or 3 components per contact, v_O the twist of Sigma_O in
world-aligned axes (origin velocity, then angular velocity).
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..files import atomic_write, write_csv, write_json
from ..spatial import joint_pose, planar_pose

_FORMAT_VERSION = 2

#: Event kinds.
SLIP = "slip"
SEPARATION = "separation"
GRASP_LOST = "grasp_lost"
SINGULAR_CONSTRAINT = "singular_constraint"
DIMENSION_CHANGE = "dimension_change"


def _readonly(a: Any, dtype=float) -> np.ndarray:
    out = np.array(a, dtype=dtype)  # a copy: the result never aliases the simulator's buffers
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class Event:
    """Something noteworthy that happened during a run.

    Attributes:
        kind: ``"slip"`` (bilateral contacts: a contact force left its friction cone: margin
            mu f_n - |f_t| < 0; frictional contacts: a designed contact started to slide;
            reported once per episode, i.e. again only after the force came back inside) or
            ``"separation"`` (frictional contacts: a designed contact stopped pressing) or
            ``"grasp_lost"`` (frictional contacts: a designed contact slid or stayed separated
            beyond the limits of ``FrictionalSettings``; the run stops there) or
            ``"singular_constraint"`` (the rank of the constraint Jacobian A_O dropped below its
            initial rank; reported once per episode, checked at control instants) or
            ``"dimension_change"`` (the controller met a configuration where the grasp's
            subspace dimensions changed; the run stops there).
        t: time [s] of the simulation step at which it was detected.
        step: index of that simulation step (t = step * dt).
        contact: contact index (``None`` for a constraint singularity).
        contact_name: the contact's name (``None`` for a constraint singularity).
        value: the friction margin [N] (slip, bilateral), the slip so far [m] (slip,
            frictional; grasp lost), the time separated so far [s] (separation), the rank of
            A_O (singular constraint) or the new a~ (dimension change).
        message: a sentence for people.
    """

    kind: str
    t: float
    step: int
    contact: int | None
    contact_name: str | None
    value: float
    message: str

    def to_dict(self) -> dict:
        return {
            "kind": self.kind,
            "t": float(self.t),
            "step": int(self.step),
            "contact": None if self.contact is None else int(self.contact),
            "contact_name": self.contact_name,
            "value": float(self.value),
            "message": self.message,
        }


#: Array fields of SimulationResult, in CSV / NPZ order.
_ARRAY_FIELDS = (
    "t",
    "q",
    "v",
    "object_pose",
    "object_twist",
    "tau",
    "forces",
    "normal_forces",
    "tangential_forces",
    "friction_margins",
    "position_violation",
    "velocity_violation",
    "kinetic_energy",
    "potential_energy",
    "energy",
)


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """A recorded run: one row per control instant (T rows), all arrays read-only.

    Rows are the control instants t_k = t_0 + k * period, k = 0 .. K, the last one the end of the
    run. The row at t_k holds the state at t_k, the controller's torque computed there (applied from
    t_k on; at the end of the run it is computed but not applied) and the forces and margins that
    torque produces at that state. If the run stopped early (``stop_on_slip``) a last row holds the
    state at which it stopped under the torque held, with NaN controller columns.

    Attributes:
        t: (T,) time [s].
        q: (T, nq) configuration of the whole model: the hand's joints then the object's joint
            (planar: x, y, cos, sin; spatial: x, y, z, qx, qy, qz, qw).
        v: (T, nv) velocity of the whole model (the object's part in its body frame, Pinocchio's).
        object_pose: (T, 3) planar (x [m], y [m], theta [rad], theta unwrapped; the height is
            ``object_height``) or (T, 7) spatial (x, y, z [m], qx, qy, qz, qw) of Sigma_O in the
            world; :meth:`pose_at` gives the ``pin.SE3``.
        object_twist: (T, D) v_O, world-aligned [m/s, rad/s].
        tau: (T, M) joint torques [N m or N].
        forces: (T, L, d) contact forces by the fingers on the object, world axes [N].
        normal_forces: (T, L) f . n, n the contact's inward normal [N] (> 0 pushes).
        tangential_forces: (T, L, d - 1) f . t along the contact's tangents [N].
        friction_margins: (T, L) mu f_n - |f_t| [N], with each contact's mu (< 0: outside the cone).
        position_violation: (T,) max over contacts of the distance between the finger point and the
            object point [m].
        velocity_violation: (T,) max over contacts of |J_i q' - G_O,i^T v_O| [m/s].
        kinetic_energy: (T,) of the whole model (hand + object) [J].
        potential_energy: (T,) of gravity [J].
        energy: (T,) their sum [J].
        controller: what ``controller.report()`` returned, stacked: key -> (T, ...) arrays (rows
            where a key was missing are NaN).
        contact_records: what the contact model recorded, stacked the same way (frictional
            contacts: ``contact_state`` (T, L) codes 0 stick, 1 slide, 2 separated; ``slip_m``
            (T, L) accumulated slip [m]; ``separated_s`` (T, L) accumulated separation time [s];
            ``penetration_m`` (T, 1) the largest penetration since the previous row [m];
            ``contacts_found`` (T, 1); none for bilateral contacts).
        contact_model: ``"bilateral"`` or ``"frictional"``.
        events: the events, in time order.
        mode: ``"planar"`` or ``"spatial"``.
        object_height: planar runs: the constant z of Sigma_O [m] (0 for spatial runs).
        dt: simulation time step [s].
        period: control period [s].
        integrator: ``"rk4"`` or ``"euler"`` (bilateral contacts), ``"velocity-level"`` (the
            unilateral ones).
        contact_names: labels of the L contacts.
        joint_names: labels of the M hand joints.
        mu: (L,) friction coefficients.
        steps: number of simulation steps taken.
        wall_time: wall-clock duration of the run [s].
        stopped_early: whether the run stopped before its end (``stop_on_slip``).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    object_pose: np.ndarray
    object_twist: np.ndarray
    tau: np.ndarray
    forces: np.ndarray
    normal_forces: np.ndarray
    tangential_forces: np.ndarray
    friction_margins: np.ndarray
    position_violation: np.ndarray
    velocity_violation: np.ndarray
    kinetic_energy: np.ndarray
    potential_energy: np.ndarray
    energy: np.ndarray
    controller: Mapping[str, np.ndarray] = field(default_factory=dict)
    contact_records: Mapping[str, np.ndarray] = field(default_factory=dict)
    contact_model: str = "bilateral"
    events: tuple[Event, ...] = ()
    mode: str = "spatial"
    object_height: float = 0.0
    dt: float = 1e-4
    period: float = 1e-3
    integrator: str = "rk4"
    contact_names: tuple[str, ...] = ()
    joint_names: tuple[str, ...] = ()
    mu: np.ndarray = field(default_factory=lambda: np.zeros(0))
    steps: int = 0
    wall_time: float = 0.0
    stopped_early: bool = False

    def __post_init__(self):
        for name in _ARRAY_FIELDS:
            object.__setattr__(self, name, _readonly(getattr(self, name)))
        object.__setattr__(self, "mu", _readonly(self.mu))
        for name in ("controller", "contact_records"):
            object.__setattr__(self, name, {str(k): _readonly(v)
                                            for k, v in dict(getattr(self, name)).items()})
        object.__setattr__(self, "events", tuple(self.events))
        object.__setattr__(self, "contact_names", tuple(self.contact_names))
        object.__setattr__(self, "joint_names", tuple(self.joint_names))

    # ------------------------------------------------------------------ derived figures
    @property
    def n_records(self) -> int:
        """T, the number of recorded rows."""
        return int(self.t.shape[0])

    @property
    def duration(self) -> float:
        """Simulated time covered by the records [s]."""
        return float(self.t[-1] - self.t[0]) if self.n_records else 0.0

    def pose_at(self, k: int) -> pin.SE3:
        """The world placement of Sigma_O at row k (planar: at ``object_height``)."""
        p = self.object_pose[k]
        if self.mode == "planar":
            return planar_pose(p[0], p[1], p[2], self.object_height)
        return joint_pose(p, "spatial")

    @property
    def slip_events(self) -> tuple[Event, ...]:
        return tuple(e for e in self.events if e.kind == SLIP)

    def energy_drift(self) -> float:
        """max_k |E(t_k) - E(t_0)| / |E(t_0)| (absolute [J] if E(t_0) = 0)."""
        if self.n_records == 0:
            return 0.0
        deviation = float(np.max(np.abs(self.energy - self.energy[0])))
        scale = abs(float(self.energy[0]))
        return deviation / scale if scale > 0.0 else deviation

    def max_position_violation(self) -> float:
        """[m]"""
        return float(np.max(self.position_violation)) if self.n_records else 0.0

    def max_velocity_violation(self) -> float:
        """[m/s]"""
        return float(np.max(self.velocity_violation)) if self.n_records else 0.0

    # ------------------------------------------------------------------ for people
    def summary(self) -> str:
        """A few lines for people: span, constraint violation, energy drift, margins, events."""
        if self.n_records:
            stepping = (self.integrator if self.contact_model == "bilateral"
                        else "frictional contacts")
            head = (f"{self.mode} run, {stepping}, dt = {self.dt:g} s, control period = "
                    f"{self.period:g} s: {self.steps} steps, {self.n_records} records, "
                    f"t = {self.t[0]:.4f} .. {self.t[-1]:.4f} s")
        else:
            head = f"{self.mode} run: no records"
        lines = [head, f"  wall time {self.wall_time:.3f} s"
                 + (" (stopped early)" if self.stopped_early else "")]
        if self.n_records:
            lines.append(
                f"  constraint violation: position <= {self.max_position_violation():.3e} m, "
                f"velocity <= {self.max_velocity_violation():.3e} m/s"
            )
            lines.append(f"  energy: {self.energy[0]:.6g} J -> {self.energy[-1]:.6g} J "
                         f"(max relative drift {self.energy_drift():.3e})")
            for i, name in enumerate(self.contact_names):
                lines.append(
                    f"  {name}: mu = {self.mu[i]:g}, min friction margin "
                    f"{np.min(self.friction_margins[:, i]):+.4g} N, normal force "
                    f"{np.min(self.normal_forces[:, i]):.4g} .. "
                    f"{np.max(self.normal_forces[:, i]):.4g} N"
                )
        if self.events:
            lines.append(f"  {len(self.events)} event(s):")
            lines.extend(f"    t = {e.t:.4f} s: {e.message}" for e in self.events)
        else:
            lines.append("  no events")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.summary()

    # ------------------------------------------------------------------ plain data
    def metadata(self) -> dict:
        """The run's settings and labels, JSON-ready."""
        return {
            "format_version": _FORMAT_VERSION,
            "mode": self.mode,
            "object_height": float(self.object_height),
            "dt": float(self.dt),
            "period": float(self.period),
            "integrator": self.integrator,
            "contact_model": self.contact_model,
            "contact_names": list(self.contact_names),
            "joint_names": list(self.joint_names),
            "mu": self.mu.tolist(),
            "steps": int(self.steps),
            "wall_time": float(self.wall_time),
            "stopped_early": bool(self.stopped_early),
        }

    def to_dict(self) -> dict:
        """Everything as JSON-ready plain data (arrays as nested lists)."""
        out = self.metadata()
        for name in _ARRAY_FIELDS:
            out[name] = getattr(self, name).tolist()
        out["controller"] = {k: v.tolist() for k, v in self.controller.items()}
        out["contact_records"] = {k: v.tolist() for k, v in self.contact_records.items()}
        out["events"] = [e.to_dict() for e in self.events]
        return out

    @classmethod
    def from_dict(cls, data: Mapping) -> SimulationResult:
        """Inverse of :meth:`to_dict` (and of :meth:`to_json` once parsed)."""
        arrays = {name: np.asarray(data[name], float) for name in _ARRAY_FIELDS}
        return cls(
            **arrays,
            controller={k: np.asarray(v, float) for k, v in data.get("controller", {}).items()},
            contact_records={k: np.asarray(v, float)
                             for k, v in data.get("contact_records", {}).items()},
            contact_model=data.get("contact_model", "bilateral"),
            events=tuple(Event(**e) for e in data.get("events", ())),
            mode=data["mode"],
            object_height=float(data.get("object_height", 0.0)),
            dt=float(data["dt"]),
            period=float(data["period"]),
            integrator=data["integrator"],
            contact_names=tuple(data["contact_names"]),
            joint_names=tuple(data["joint_names"]),
            mu=np.asarray(data["mu"], float),
            steps=int(data["steps"]),
            wall_time=float(data["wall_time"]),
            stopped_early=bool(data["stopped_early"]),
        )

    # ------------------------------------------------------------------ files
    def csv_columns(self) -> list[tuple[str, np.ndarray]]:
        """(header, (T,) column) pairs of the CSV table."""
        cols: list[tuple[str, np.ndarray]] = [("t", self.t)]
        cols += [(f"q_{i}", self.q[:, i]) for i in range(self.q.shape[1])]
        cols += [(f"v_{i}", self.v[:, i]) for i in range(self.v.shape[1])]
        pose_names = ("x", "y", "theta") if self.mode == "planar" else (
            "x", "y", "z", "qx", "qy", "qz", "qw")
        cols += [(f"object_{n}", self.object_pose[:, i]) for i, n in enumerate(pose_names)]
        twist_names = ("vx", "vy", "wz") if self.mode == "planar" else (
            "vx", "vy", "vz", "wx", "wy", "wz")
        cols += [(f"object_{n}", self.object_twist[:, i]) for i, n in enumerate(twist_names)]
        joints = self.joint_names or tuple(str(i) for i in range(self.tau.shape[1]))
        cols += [(f"tau_{name}", self.tau[:, i]) for i, name in enumerate(joints)]
        axes = "xyz"
        for i, name in enumerate(self.contact_names):
            cols += [(f"f_{name}_{axes[k]}", self.forces[:, i, k])
                     for k in range(self.forces.shape[2])]
        for i, name in enumerate(self.contact_names):
            cols.append((f"fn_{name}", self.normal_forces[:, i]))
            n_t = self.tangential_forces.shape[2]
            for k in range(n_t):
                suffix = "" if n_t == 1 else f"_{k + 1}"
                cols.append((f"ft_{name}{suffix}", self.tangential_forces[:, i, k]))
            cols.append((f"margin_{name}", self.friction_margins[:, i]))
        cols += [
            ("position_violation", self.position_violation),
            ("velocity_violation", self.velocity_violation),
            ("kinetic_energy", self.kinetic_energy),
            ("potential_energy", self.potential_energy),
            ("energy", self.energy),
        ]
        for key, values in [*self.controller.items(), *self.contact_records.items()]:
            flat = values.reshape(values.shape[0], -1)
            if flat.shape[1] == 1 and values.ndim == 1:
                cols.append((key, flat[:, 0]))
            else:
                cols += [(f"{key}_{j}", flat[:, j]) for j in range(flat.shape[1])]
        return cols

    def to_csv(self, path: str | os.PathLike) -> Path:
        """One row per record, a header line first (:func:`hybrid_grasp.files.write_csv`)."""
        return write_csv(path, self.csv_columns())

    def to_json(self, path: str | os.PathLike) -> Path:
        """:meth:`to_dict` as JSON (NaN allowed: the controller columns of a row where the
        controller was not sampled are NaN)."""
        return write_json(path, self.to_dict(), strict=False)

    def to_npz(self, path: str | os.PathLike) -> Path:
        """The arrays (controller keys as ``controller/<key>``) and the metadata (JSON), one NPZ."""
        arrays = {name: getattr(self, name) for name in _ARRAY_FIELDS}
        arrays["mu"] = self.mu
        arrays.update({f"controller/{k}": v for k, v in self.controller.items()})
        arrays.update({f"contact_records/{k}": v for k, v in self.contact_records.items()})
        meta = self.metadata()
        meta["events"] = [e.to_dict() for e in self.events]
        arrays["metadata"] = np.array(json.dumps(meta))
        buffer = io.BytesIO()
        np.savez_compressed(buffer, **arrays)
        return atomic_write(path, lambda fh: fh.write(buffer.getvalue()), binary=True)

    @classmethod
    def from_npz(cls, path: str | os.PathLike) -> SimulationResult:
        """Read a file written by :meth:`to_npz`."""
        with np.load(path, allow_pickle=False) as npz:
            meta = json.loads(str(npz["metadata"]))
            data = dict(meta)
            for name in _ARRAY_FIELDS:
                data[name] = npz[name]
            for group in ("controller", "contact_records"):
                data[group] = {k.split("/", 1)[1]: npz[k] for k in npz.files
                               if k.startswith(f"{group}/")}
        return cls.from_dict(data)
