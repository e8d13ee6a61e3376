"""Scenario files (TOML): a hand, an object, contacts, and the settings of a controlled run.

Every key is documented in the README ("Scenario files"). Validation names the key path and the bad
value (``contacts[2].normal: must be a non-zero 2-vector, got [0, 0]``); unknown keys are errors.
The built-in scenarios are the TOML files shipped in ``scenarios/``; :func:`load_scenario` accepts
their names (``paper-sec8``) or a path.
"""

from __future__ import annotations

import importlib.resources
import math
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .closure import decompose
from .contacts import Contact, Grasp
from .exceptions import ContactError, HybridGraspError, ScenarioError
from .hand import HandModel
from .internal_forces import InternalForceOptimizer
from .rigid_object import RigidObject
from .trajectory import MotionSettings

DEFAULT_SCENARIO = "paper-sec8"


# ---------------------------------------------------------------------- typed reading of tables
class _Table:
    """A TOML table being read: every key must be taken, the rest are reported as unknown."""

    def __init__(self, path: str, data: Any):
        if not isinstance(data, dict):
            raise ScenarioError(path, f"must be a table, got {data!r}")
        self.path = path
        self.data = dict(data)

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def has(self, name: str) -> bool:
        return name in self.data

    def raw(self, name: str, default: Any = ...) -> Any:
        if name not in self.data:
            if default is ...:
                raise ScenarioError(self.key(name), "is required")
            return default
        return self.data.pop(name)

    def number(self, name: str, default: Any = ..., *, positive: bool = False,
               nonnegative: bool = False) -> float:
        value = self.raw(name, default)
        if (isinstance(value, bool) or not isinstance(value, int | float)
                or not math.isfinite(value)):
            raise ScenarioError(self.key(name), f"must be a finite number, got {value!r}")
        if positive and value <= 0:
            raise ScenarioError(self.key(name), f"must be > 0, got {value!r}")
        if nonnegative and value < 0:
            raise ScenarioError(self.key(name), f"must be >= 0, got {value!r}")
        return float(value)

    def string(self, name: str, default: Any = ..., choices: tuple[str, ...] | None = None) -> str:
        value = self.raw(name, default)
        if not isinstance(value, str):
            raise ScenarioError(self.key(name), f"must be a string, got {value!r}")
        if choices is not None and value not in choices:
            raise ScenarioError(self.key(name),
                                f"must be one of {', '.join(choices)}; got {value!r}")
        return value

    def boolean(self, name: str, default: Any = ...) -> bool:
        value = self.raw(name, default)
        if not isinstance(value, bool):
            raise ScenarioError(self.key(name), f"must be true or false, got {value!r}")
        return value

    def vector(self, name: str, sizes: tuple[int, ...], default: Any = ..., *,
               nonzero: bool = False, what: str | None = None) -> np.ndarray:
        value = self.raw(name, default)
        size_text = " or ".join(str(s) for s in sizes)
        kind = what or f"{'non-zero ' if nonzero else ''}{size_text}-vector"
        ok = isinstance(value, list) and all(
            isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
            for x in value
        )
        if not ok or len(value) not in sizes or (nonzero and not any(value)):
            raise ScenarioError(self.key(name), f"must be a {kind}, got {value!r}")
        return np.array(value, float)

    def table(self, name: str, required: bool = False) -> _Table:
        if name not in self.data:
            if required:
                raise ScenarioError(self.key(name), "is required")
            return _Table(self.key(name), {})
        return _Table(self.key(name), self.data.pop(name))

    def done(self) -> None:
        if self.data:
            unknown = ", ".join(sorted(self.data))
            raise ScenarioError(self.path or "<top level>", f"unknown key(s): {unknown}")


def _gain(table: _Table, name: str, default: float, size_hint: str) -> float | np.ndarray:
    value = table.raw(name, default)
    if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value):
        if value < 0:
            raise ScenarioError(table.key(name), f"must be >= 0, got {value!r}")
        return float(value)
    array = np.array(value, dtype=float) if isinstance(value, list) else None
    if array is None or array.ndim not in (1, 2) or not np.all(np.isfinite(array)):
        raise ScenarioError(
            table.key(name),
            f"must be a number, a list (diagonal) or a matrix {size_hint}, got {value!r}"
        )
    return array


# ---------------------------------------------------------------------- settings
@dataclass(frozen=True)
class ControllerSettings:
    """Gains and options of the hybrid closure controller (Sec. VI, eqs. (36), (45), (46))."""

    K_P: float | np.ndarray = 1e4
    K_V: float | np.ndarray = 100.0
    K_I: float | np.ndarray = 100.0
    period: float = 1e-3
    lambda_choice: str = "ext"
    posture_stiffness: float = 0.0
    posture_damping: float = 0.0
    design_mode: str = "online"
    external_wrench: tuple[float, ...] | None = None
    least_norm: bool = False


@dataclass(frozen=True)
class SimulationSettings:
    """Options of the simulator (:mod:`hybrid_grasp.simulator`)."""

    dt: float = 1e-4
    duration: float = 1.0
    integrator: str = "rk4"
    gravity: bool = True
    stop_on_slip: bool = False


@dataclass(frozen=True)
class Scenario:
    """A loaded, validated scenario."""

    name: str
    description: str
    hand: HandModel
    object: RigidObject
    contacts: tuple[Contact, ...]
    q0: np.ndarray
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    internal_forces: InternalForceOptimizer = field(default_factory=InternalForceOptimizer)
    motion: MotionSettings = field(default_factory=MotionSettings)
    simulation: SimulationSettings = field(default_factory=SimulationSettings)
    source: str = ""

    def grasp(self) -> Grasp:
        """The grasp at the initial configuration."""
        try:
            return Grasp(self.hand, self.object, self.contacts, self.q0)
        except ContactError as exc:
            path = "contacts" if exc.index is None else f"contacts[{exc.index}]"
            if exc.field:
                path += f".{exc.field}"
            raise ScenarioError(path, exc.detail) from exc


# ---------------------------------------------------------------------- loading
def builtin_scenarios() -> dict[str, Path]:
    """The built-in scenarios, by name (the stem of their file in ``scenarios/``)."""
    folder = importlib.resources.files("hybrid_grasp.scenarios")
    return {
        Path(str(p)).stem: Path(str(p))
        for p in sorted(folder.iterdir(), key=lambda p: p.name)
        if p.name.endswith(".toml")
    }


def load_scenario(source: str | Path | None = None) -> Scenario:
    """Load a scenario by built-in name (default ``paper-sec8``) or from a TOML file path."""
    source = DEFAULT_SCENARIO if source is None else source
    builtins = builtin_scenarios()
    path = builtins.get(str(source), Path(source))
    if not path.is_file():
        raise ScenarioError(
            "", f"no scenario {str(source)!r}: not a file, and the built-in ones are "
            f"{', '.join(builtins)}"
        )
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError("", f"{path}: invalid TOML: {exc}") from exc
    return parse_scenario(data, source=str(path))


def _angles(table: _Table, name_rad: str, name_deg: str, sizes: tuple[int, ...]) -> np.ndarray:
    if table.has(name_rad) == table.has(name_deg):
        raise ScenarioError(table.key(name_rad), f"give exactly one of {name_rad} and {name_deg}")
    if table.has(name_deg):
        return np.radians(table.vector(name_deg, sizes))
    return table.vector(name_rad, sizes)


def _check_gain_sizes(grasp: Grasp, controller: ControllerSettings) -> None:
    """Gains must fit the grasp: K_P, K_V a~ x a~; K_I b x b (b: columns of the chosen Lambda)."""
    kin = grasp.kinematics(grasp.q0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # rank warnings are for analyze and run to report
        dec = decompose(kin.J, kin.G_O)
    a_tilde = dec.dims["a_tilde"]
    b = dec.lambda_basis(controller.lambda_choice).shape[1]
    for name, value, n in (("K_P", controller.K_P, a_tilde), ("K_V", controller.K_V, a_tilde),
                           ("K_I", controller.K_I, b)):
        shape = np.shape(value)
        if shape not in ((), (n,), (n, n)):
            raise ScenarioError(f"controller.{name}", f"must be a number, a {n}-vector or a "
                                f"{n}x{n} matrix for this grasp, got shape {shape}")


def parse_scenario(data: dict, source: str = "<dict>") -> Scenario:
    """Validate a scenario given as a dict (the parsed TOML) and build its models."""
    top = _Table("", data)
    name = top.string("name", Path(source).stem)
    description = top.string("description", "")

    hand_t = top.table("hand", required=True)
    urdf = hand_t.string("urdf")
    mode = hand_t.string("mode", "spatial", ("planar", "spatial"))
    gravity = hand_t.vector("gravity", (3,), None) if hand_t.has("gravity") else None
    if gravity is not None and mode == "planar" and gravity[2] != 0.0:
        raise ScenarioError(hand_t.key("gravity"),
                            f"a planar hand needs gravity in the x-y plane, got {gravity.tolist()}")
    if urdf.endswith(".urdf") and not Path(urdf).is_absolute() and source not in ("<dict>", ""):
        urdf = str(Path(source).parent / urdf)  # relative to the scenario file
    try:
        hand = HandModel.from_urdf(urdf, mode, gravity=gravity)
    except HybridGraspError as exc:
        raise ScenarioError(hand_t.key("urdf"), str(exc)) from exc
    q0 = _angles(hand_t, "q0", "q0_deg", (hand.nq,))
    hand_t.done()

    dim = (2,) if mode == "planar" else (3,)
    obj_t = top.table("object", required=True)
    mass = obj_t.number("mass", positive=True)
    inertia = None
    size = None
    if obj_t.has("inertia"):
        value = obj_t.raw("inertia")
        ok = isinstance(value, list) and len(value) == 3 and all(
            isinstance(row, list) and len(row) == 3 and all(
                isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
                for x in row)
            for row in value
        )
        if not ok:
            raise ScenarioError(obj_t.key("inertia"),
                                f"must be a 3x3 matrix [kg m^2], got {value!r}")
        inertia = np.array(value, float)
    if obj_t.has("size"):
        size = obj_t.vector("size", dim)
        if np.any(size <= 0):
            raise ScenarioError(obj_t.key("size"), f"must have positive sides, got {size.tolist()}")
    if (inertia is None) == (size is None):
        raise ScenarioError(obj_t.path, "give exactly one of size and inertia")
    cog = obj_t.vector("center_of_gravity", dim)
    rotation = None
    if obj_t.has("rotation_deg"):
        value = obj_t.raw("rotation_deg")
        if isinstance(value, int | float) and not isinstance(value, bool):
            rotation = math.radians(value)
        elif mode == "spatial" and isinstance(value, list) and len(value) == 3:
            rotation = pin.rpy.rpyToMatrix(*np.radians(np.array(value, float)))
        else:
            raise ScenarioError(obj_t.key("rotation_deg"),
                                f"must be an angle about z or [roll, pitch, yaw], got {value!r}")
    origin = obj_t.vector("frame_origin", dim) if obj_t.has("frame_origin") else None
    obj_t.done()
    try:
        obj = RigidObject.create(mass, center_of_gravity=cog, inertia=inertia, size=size,
                                 rotation=rotation, frame_origin=origin)
    except HybridGraspError as exc:
        raise ScenarioError("object", str(exc)) from exc

    raw_contacts = top.raw("contacts")
    if not isinstance(raw_contacts, list) or not raw_contacts:
        raise ScenarioError("contacts", "must be a non-empty array of tables ([[contacts]])")
    contacts = []
    for i, entry in enumerate(raw_contacts):
        c = _Table(f"contacts[{i}]", entry)
        link = c.string("link")
        if link not in hand.link_names:
            raise ScenarioError(c.key("link"), f"no link {link!r}; the links are: "
                                f"{', '.join(hand.link_names)}")
        point = c.vector("point", dim)
        normal = c.vector("normal", dim, nonzero=True)
        mu = c.number("mu", positive=True)
        frame = c.string("frame", "world", ("world", "link"))
        label = c.string("name", f"C{i}")
        if any(existing.name == label for existing in contacts):
            raise ScenarioError(c.key("name"), f"must be unique, {label!r} is used twice")
        c.done()
        contacts.append(Contact(link, point.tolist(), normal.tolist(), mu, frame, label))

    ctrl_t = top.table("controller")
    if_t = top.table("internal_forces")
    external = if_t.vector("external_wrench", (hand.D,)) if if_t.has("external_wrench") else None
    controller = ControllerSettings(
        K_P=_gain(ctrl_t, "K_P", 1e4, "(a~ x a~)"),
        K_V=_gain(ctrl_t, "K_V", 100.0, "(a~ x a~)"),
        K_I=_gain(ctrl_t, "K_I", 100.0, "(b x b)"),
        period=ctrl_t.number("period", 1e-3, positive=True),
        lambda_choice=ctrl_t.string("lambda", "ext", ("ext", "paper")),
        posture_stiffness=ctrl_t.number("posture_stiffness", 0.0, nonnegative=True),
        posture_damping=ctrl_t.number("posture_damping", 0.0, nonnegative=True),
        least_norm=ctrl_t.boolean("least_norm", False),
        design_mode=if_t.string("mode", "online", ("online", "offline")),
        external_wrench=None if external is None else tuple(external.tolist()),
    )
    ctrl_t.done()
    safety = if_t.number("safety", 0.8, positive=True)
    if safety > 1.0:
        raise ScenarioError(if_t.key("safety"), f"must be in (0, 1], got {safety}")
    facets = if_t.number("facets", 8, positive=True)
    if facets != int(facets) or facets < 3:
        raise ScenarioError(if_t.key("facets"), f"must be an integer >= 3, got {facets}")
    min_normal = if_t.number("min_normal_force", 0.5, nonnegative=True)
    max_normal = if_t.number("max_normal_force", 50.0, positive=True)
    if max_normal <= min_normal:
        raise ScenarioError(if_t.key("max_normal_force"),
                            f"must exceed min_normal_force = {min_normal}, got {max_normal}")
    forces = InternalForceOptimizer(
        criterion=if_t.string("criterion", "force", ("force", "torque", "margin")),
        safety=safety,
        min_normal_force=min_normal,
        max_normal_force=max_normal,
        facets=int(facets),
        fallback=if_t.boolean("fallback", False),
    )
    if_t.done()

    mo_t = top.table("motion")
    start = mo_t.table("start")
    end = mo_t.table("end")
    axis = mo_t.vector("axis", (3,), [0.0, 0.0, 1.0], nonzero=True)

    def _translation(t: _Table) -> tuple[float, float, float]:
        v = t.vector("translation", dim, [0.0] * dim[-1])
        return tuple(np.append(v, 0.0).tolist()) if v.size == 2 else tuple(v.tolist())

    motion = MotionSettings(
        duration=mo_t.number("duration", 1.0, positive=True),
        axis=tuple((axis / np.linalg.norm(axis)).tolist()),
        start_angle_deg=start.number("rotation_deg", 0.0),
        end_angle_deg=end.number("rotation_deg", 0.0),
        start_translation=_translation(start),
        end_translation=_translation(end),
    )
    start.done()
    end.done()
    if mode == "planar" and abs(abs(motion.axis[2]) - 1.0) > 1e-12:
        raise ScenarioError(mo_t.key("axis"),
                            f"must be [0, 0, 1] or [0, 0, -1] in planar mode, got {axis.tolist()}")
    mo_t.done()

    sim_t = top.table("simulation")
    simulation = SimulationSettings(
        dt=sim_t.number("dt", 1e-4, positive=True),
        duration=sim_t.number("duration", 1.0, positive=True),
        integrator=sim_t.string("integrator", "rk4", ("rk4", "euler")),
        gravity=sim_t.boolean("gravity", True),
        stop_on_slip=sim_t.boolean("stop_on_slip", False),
    )
    sim_t.done()
    top.done()
    ratio = controller.period / simulation.dt
    if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-9 * ratio:
        raise ScenarioError("controller.period", f"must be a whole multiple of simulation.dt = "
                            f"{simulation.dt}, got {controller.period}")
    if controller.period > simulation.duration * (1 + 1e-9):
        raise ScenarioError("controller.period", f"must not exceed simulation.duration = "
                            f"{simulation.duration}, got {controller.period}")

    if not simulation.gravity:
        hand = HandModel(hand.model, mode, gravity=np.zeros(3), urdf_path=hand.urdf_path)
    scenario = Scenario(name, description, hand, obj, tuple(contacts), q0, controller, forces,
                        motion, simulation, source)
    grasp = scenario.grasp()  # surfaces contact errors with their key path now
    _check_gain_sizes(grasp, controller)
    return scenario
