"""Scenario files (TOML): a hand, an object, contacts, and the settings of a controlled run.

The loader only maps TOML keys to the fields of the library's own settings dataclasses
(:class:`~hybrid_grasp.controller.ControllerSettings`,
:class:`~hybrid_grasp.internal_forces.InternalForceSettings`,
:class:`~hybrid_grasp.trajectory.MotionSettings`,
:class:`~hybrid_grasp.simulation.SimulationSettings`, :class:`~hybrid_grasp.contacts.Contact`),
which validate themselves; an error names the key path and the bad value
(``contacts[2].normal: must be a unit vector ...``). Unknown keys are errors, with the closest
known key suggested. Every key is documented in the docs ("Scenario files"). The built-in
scenarios are the TOML files shipped in ``scenarios/``; :func:`load_scenario` accepts their names
(``paper-sec8``) or a path.
"""

from __future__ import annotations

import copy
import difflib
import importlib.resources
import math
import tomllib
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from . import validation
from .closing import DEFAULT_STEP, ClosedHand, close_hand
from .contact_detection import (
    DEFAULT_TOLERANCE,
    ContactDetector,
    GeometricContact,
    link_surface_distances,
)
from .contacts import Contact
from .controller import ControllerSettings
from .exceptions import (
    ConfigurationError,
    ContactError,
    ContactGeometryWarning,
    HybridGraspError,
    ScenarioError,
    shown,
)
from .grasp import GEOMETRY_TOL, Grasp
from .hand import HandModel
from .internal_forces import InternalForceSettings
from .rigid_object import RigidObject
from .shapes import Shape, shape_from_table
from .simulation.frictional import FrictionalSettings
from .simulation.settings import SimulationSettings
from .trajectory import MotionSettings

DEFAULT_SCENARIO = "paper-sec8"
#: The value of a key the file does not give (the settings' default applies).
ABSENT = object()
#: Relative tolerance on "the control period is a whole multiple of dt".
_MULTIPLE_RTOL = 1e-9


# ---------------------------------------------------------------------- reading tables
class _Table:
    """A TOML table being read: every key must be taken; the rest are reported as unknown."""

    def __init__(self, path: str, data: Any, known: tuple[str, ...]):
        if not isinstance(data, dict):
            raise ScenarioError(path, f"must be a table, got {shown(data)}")
        self.path = path
        self.data = dict(data)
        self.known = known
        unknown = sorted(set(self.data) - set(known))
        if unknown:
            hints = []
            for key in unknown:
                close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
                hints.append(f"unknown key {key!r}" + (f"; did you mean {close[0]!r}?"
                                                      if close else ""))
            raise ScenarioError(self.path or "<top level>",
                                "; ".join(hints) + f" (known keys: {', '.join(known)})")

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def has(self, name: str) -> bool:
        return name in self.data

    def get(self, name: str, default: Any = ...) -> Any:
        if name not in self.data:
            if default is ...:
                raise ScenarioError(self.key(name), "is required")
            return default
        return self.data[name]

    def table(self, name: str, known: tuple[str, ...]) -> _Table:
        return _Table(self.key(name), self.data.get(name, {}), known)


def _build(path_of: Callable[[str], str], cls, **values):
    """``cls(**values)`` without the absent keys (the dataclass's defaults apply), its
    ConfigurationError re-raised as a ScenarioError at the key path."""
    try:
        return cls(**{k: v for k, v in values.items() if v is not ABSENT})
    except ConfigurationError as exc:
        raise ScenarioError(path_of(exc.name), exc.detail) from exc


# ---------------------------------------------------------------------- the scenario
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
    internal_forces: InternalForceSettings = field(default_factory=InternalForceSettings)
    motion: MotionSettings = field(default_factory=MotionSettings)
    simulation: SimulationSettings = field(default_factory=SimulationSettings)
    source: str = ""

    def grasp(self) -> Grasp:
        """A new grasp at the initial configuration (contact errors named by key path)."""
        try:
            return Grasp(self.hand, self.object, self.contacts, self.q0)
        except ContactError as exc:
            path = "contacts" if exc.index is None else f"contacts[{exc.index}]"
            if exc.field:
                path += f".{exc.field}"
            raise ScenarioError(path, exc.detail) from exc


def check_timing(controller: ControllerSettings, simulation: SimulationSettings) -> None:
    """The rules that tie the control period to the simulation: a whole multiple of each time
    step (``simulation.dt``, ``simulation.frictional.dt``), not longer than the run, and a run of
    at most MAX_STEPS steps. Raises ScenarioError naming ``controller.period`` or the step."""
    for key, dt in simulation.time_steps().items():
        steps = simulation.duration / dt
        if steps > validation.MAX_STEPS:
            raise ScenarioError(key, f"must give at most {validation.MAX_STEPS:.0e} steps over "
                                f"simulation.duration = {simulation.duration} s, got {dt} "
                                f"({steps:.3g} steps)")
        ratio = controller.period / dt
        if ratio < 1 - _MULTIPLE_RTOL or abs(ratio - round(ratio)) > _MULTIPLE_RTOL * ratio:
            raise ScenarioError("controller.period", f"must be a whole multiple of {key} = "
                                f"{dt}, got {controller.period}")
    if controller.period > simulation.duration * (1 + _MULTIPLE_RTOL):
        raise ScenarioError("controller.period", f"must not exceed simulation.duration = "
                            f"{simulation.duration}, got {controller.period}")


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
    """Load a scenario by built-in name (default ``paper-sec8``) or from a TOML file path.

    A bare file name that is not in the current folder but is a built-in scenario's file
    (``paper-sec8.toml``) loads the built-in one.
    """
    data, path = read_scenario_file(source)
    return parse_scenario(data, source=str(path))


def read_scenario_file(source: str | Path | None = None) -> tuple[dict, Path]:
    """The parsed TOML of a scenario (built-in name, default ``paper-sec8``, or file path) and
    the file it came from (see :func:`load_scenario`)."""
    source = DEFAULT_SCENARIO if source is None else source
    if not isinstance(source, str | Path):
        raise ScenarioError("", f"a scenario is a built-in name or a file path, got "
                            f"{shown(source)}")
    builtins = builtin_scenarios()
    path = builtins.get(str(source), Path(source))
    if not path.is_file() and path.parent == Path(".") and path.suffix == ".toml":
        path = builtins.get(path.stem, path)
    if not path.is_file():
        close = difflib.get_close_matches(str(source), list(builtins), n=3, cutoff=0.5)
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        raise ScenarioError(
            "", f"no scenario {str(source)!r}: not a file, and the built-in ones are "
            f"{', '.join(builtins)}{hint}")
    try:
        text = path.read_bytes().decode("utf-8")
        data = tomllib.loads(text)
    except UnicodeDecodeError as exc:
        raise ScenarioError("", f"{path}: not UTF-8 text (byte {exc.start}: "
                            f"{exc.object[exc.start:exc.start + 1]!r})") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError("", f"{path}: invalid TOML: {exc}") from exc
    except OSError as exc:
        raise ScenarioError("", f"{path}: cannot be read: {exc}") from exc
    return data, path


_TOP = ("name", "description", "hand", "object", "contacts", "geometry", "closing",
        "controller", "internal_forces", "motion", "simulation")
_CLOSING = ("joints", "speeds", "step")
_HAND = ("urdf", "mode", "gravity", "q0", "q0_deg")
_OBJECT = ("mass", "shape", "size", "radius", "length", "mesh", "mesh_scale", "inertia",
           "center_of_gravity", "rotation_deg", "frame_origin")
_CONTACT = ("name", "link", "point", "normal", "mu", "frame", "normal_on", "near")
_GEOMETRY = ("tolerance", "mu")
_CONTROLLER = ("K_P", "K_V", "K_I", "period", "lambda", "posture_stiffness", "posture_damping",
               "least_norm")
_INTERNAL = ("mode", "criterion", "safety", "min_normal_force", "max_normal_force", "facets",
             "cones", "fallback", "external_wrench")
_MOTION = ("duration", "axis", "start", "end")
_DISPLACEMENT = ("rotation_deg", "translation")
_SIMULATION = ("dt", "duration", "integrator", "gravity", "stop_on_slip", "contacts",
               "frictional")
_FRICTIONAL = ("solver", "tolerance", "max_iterations", "baumgarte", "slop",
               "max_correction_speed", "compliance", "margin", "slip_speed", "lost_slip",
               "lost_separation", "dt")


def _string(table: _Table, name: str, default: Any = ...) -> str:
    value = table.get(name, default)
    if not isinstance(value, str):
        raise ScenarioError(table.key(name), f"must be a string, got {shown(value)}")
    return value


def parse_scenario(data: dict, source: str = "<dict>", *,
                   hands: dict | None = None) -> Scenario:
    """Validate a scenario given as a dict (the parsed TOML) and build its models.

    ``hands``: a cache of the hand models already built, by (URDF path, mode, gravity), shared
    by the scenarios of a dataset (a hand's URDF is read and checked once).
    """
    return parse_scenario_grasp(data, source, hands=hands)[0]


def parse_scenario_grasp(data: dict, source: str = "<dict>", *,
                         hands: dict | None = None) -> tuple[Scenario, Grasp]:
    """:func:`parse_scenario`, and the grasp at the initial configuration that validating it
    built (what ``Scenario.grasp()`` would build again: for a batch, one grasp per row)."""
    top = _Table("", data, _TOP)
    name = _string(top, "name", Path(source).stem)
    description = _string(top, "description", "")
    hand, q0 = _hand(top.table("hand", _HAND), source, required=top.has("hand"), hands=hands)
    obj = _object(top.table("object", _OBJECT), hand.mode, source, required=top.has("object"))
    contacts = _contacts(top.get("contacts"), _Geometry(top.table("geometry", _GEOMETRY), hand,
                                                        obj, q0))

    ctrl_t = top.table("controller", _CONTROLLER)
    if_t = top.table("internal_forces", _INTERNAL)
    controller_keys = {"lambda_choice": ctrl_t.key("lambda"), "design_mode": if_t.key("mode"),
                       "external_wrench": if_t.key("external_wrench")}
    controller = _build(lambda f: controller_keys.get(f, ctrl_t.key(f)), ControllerSettings,
                        K_P=ctrl_t.get("K_P", ABSENT), K_V=ctrl_t.get("K_V", ABSENT),
                        K_I=ctrl_t.get("K_I", ABSENT), period=ctrl_t.get("period", ABSENT),
                        lambda_choice=ctrl_t.get("lambda", ABSENT),
                        posture_stiffness=ctrl_t.get("posture_stiffness", ABSENT),
                        posture_damping=ctrl_t.get("posture_damping", ABSENT),
                        least_norm=ctrl_t.get("least_norm", ABSENT),
                        design_mode=if_t.get("mode", ABSENT),
                        external_wrench=if_t.get("external_wrench", ABSENT))
    if controller.external_wrench is not None and len(controller.external_wrench) != hand.D:
        raise ScenarioError(if_t.key("external_wrench"),
                            f"must have D = {hand.D} values for a {hand.mode} hand, got "
                            f"{list(controller.external_wrench)}")
    forces = _build(if_t.key, InternalForceSettings,
                    **{k: if_t.get(k, ABSENT) for k in ("criterion", "safety", "min_normal_force",
                                                     "max_normal_force", "facets", "cones",
                                                     "fallback")})
    motion = _motion(top.table("motion", _MOTION), hand.mode)
    sim_t = top.table("simulation", _SIMULATION)
    fr_t = sim_t.table("frictional", _FRICTIONAL)
    frictional = _build(fr_t.key, FrictionalSettings, **{k: fr_t.get(k, ABSENT)
                                                         for k in _FRICTIONAL})
    simulation = _build(sim_t.key, SimulationSettings, frictional=frictional,
                        **{k: sim_t.get(k, ABSENT) for k in _SIMULATION if k != "frictional"})
    check_timing(controller, simulation)
    if not simulation.gravity:
        hand = HandModel(hand.model, hand.mode, gravity=np.zeros(3), urdf_path=hand.urdf_path)
    scenario = Scenario(name, description, hand, obj, contacts, q0, controller, forces, motion,
                        simulation, source)
    grasp = scenario.grasp()  # surfaces contact errors with their key path now
    _check_typed_contacts(grasp, [i for i, entry in enumerate(top.get("contacts"))
                                  if isinstance(entry, dict) and "point" in entry]
                          if isinstance(top.get("contacts"), list) else [])
    return scenario, grasp


def _check_typed_contacts(grasp: Grasp, typed: list[int]) -> None:
    """A ContactGeometryWarning for each hand-typed contact whose point is more than
    GEOMETRY_TOL from its link's collision shapes (where the link has some)."""
    if not typed:
        return
    s = grasp.initial_state()
    distances = link_surface_distances(grasp.hand, grasp.q0, [grasp.links[i] for i in typed],
                                       s.points[typed])
    for i, distance in zip(typed, distances, strict=True):
        if distance is not None and abs(distance) > GEOMETRY_TOL:
            warnings.warn(f"contact {grasp.names[i]} (index {i}) is {abs(distance) * 1e3:.1f} mm "
                          f"{'inside' if distance < 0 else 'off'} the surface of link "
                          f"{grasp.links[i]!r} (its collision shapes)", ContactGeometryWarning,
                          stacklevel=3)


def _hand(t: _Table, source: str, required: bool,
          hands: dict | None = None) -> tuple[HandModel, np.ndarray]:
    if not required:
        raise ScenarioError("hand", "is required")
    urdf = _string(t, "urdf")
    mode = t.get("mode", "spatial")
    if mode not in ("planar", "spatial"):
        raise ScenarioError(t.key("mode"), f"must be 'planar' or 'spatial', got "
                            f"{shown(mode)}")
    gravity = None
    if t.has("gravity"):
        try:
            gravity = validation.vector(t.get("gravity"), "gravity", 3,
                                        what="a finite 3-vector [m/s^2]")
        except ConfigurationError as exc:
            raise ScenarioError(t.key("gravity"), exc.detail) from exc
        if mode == "planar" and gravity[2] != 0.0:
            raise ScenarioError(t.key("gravity"), f"a planar hand needs gravity in the x-y "
                                f"plane, got {gravity.tolist()}")
    if urdf.endswith(".urdf") and not Path(urdf).is_absolute() and source not in ("<dict>", ""):
        urdf = _next_to(source, urdf)
    key = (urdf, mode, None if gravity is None else tuple(gravity.tolist()))
    hand = None if hands is None else hands.get(key)
    if hand is None:
        try:
            hand = HandModel.from_urdf(urdf, mode, gravity=gravity)
        except HybridGraspError as exc:
            raise ScenarioError(t.key("urdf"), str(exc)) from exc
        if hands is not None:
            hands[key] = hand
    if t.has("q0") == t.has("q0_deg"):
        raise ScenarioError(t.key("q0"), "give exactly one of q0 and q0_deg")
    key = "q0_deg" if t.has("q0_deg") else "q0"
    try:
        q0 = validation.vector(t.get(key), key, hand.nq,
                               what=f"a finite vector of the hand's {hand.nq} joint values")
    except ConfigurationError as exc:
        raise ScenarioError(t.key(key), exc.detail) from exc
    return hand, np.radians(q0) if key == "q0_deg" else q0


def _object(t: _Table, mode: str, source: str, required: bool) -> RigidObject:
    if not required:
        raise ScenarioError("object", "is required")
    rotation = None
    if t.has("rotation_deg"):
        value = t.get("rotation_deg")
        try:
            if validation.is_real(value):
                rotation = math.radians(validation.real(value, "rotation_deg", unit="[deg]"))
            elif mode == "spatial":
                rpy = validation.vector(value, "rotation_deg", 3,
                                        what="an angle about z or [roll, pitch, yaw] [deg]")
                rotation = pin.rpy.rpyToMatrix(*np.radians(rpy))
            else:
                raise ConfigurationError("rotation_deg", value, "an angle about z [deg]")
        except ConfigurationError as exc:
            raise ScenarioError(t.key("rotation_deg"), exc.detail) from exc
    values = {k: t.get(k, None) for k in ("inertia", "frame_origin")}
    if t.has("shape"):
        values["shape"] = _shape(t, source)
    else:
        for key in ("radius", "length", "mesh", "mesh_scale"):
            if t.has(key):
                raise ScenarioError(t.key(key), "belongs to a shape: give object.shape too")
        values["size"] = t.get("size", None)
    if all(values.get(k) is None for k in ("size", "shape", "inertia")):
        raise ScenarioError(t.path, "give the object's size (a box), shape or inertia")
    mass, center = t.get("mass"), t.get("center_of_gravity")
    try:
        return RigidObject.create(mass, center_of_gravity=center, rotation=rotation, **values)
    except ConfigurationError as exc:
        raise ScenarioError(t.key(exc.name), exc.detail) from exc
    except HybridGraspError as exc:
        raise ScenarioError(t.path, str(exc)) from exc


def _next_to(source: str, path: str) -> str:
    """A file path of a scenario file: a relative one is read next to the scenario file."""
    return path if Path(path).is_absolute() else str((Path(source).parent / path).resolve())


def _shape(t: _Table, source: str) -> Shape:
    """``object.shape`` with its dimensions; a relative ``mesh`` path is read next to the file."""
    dims = {k: t.get(k, None) for k in ("size", "radius", "length", "mesh")}
    if isinstance(dims["mesh"], str):
        dims["mesh"] = _next_to(source, dims["mesh"])
    elif dims["mesh"] is not None:
        raise ScenarioError(t.key("mesh"), f"must be a file path, got {shown(dims['mesh'])}")
    try:
        return shape_from_table(t.get("shape"), scale=t.get("mesh_scale", 1.0), **dims)
    except ConfigurationError as exc:
        key = {"shape": "shape", "scale": "mesh_scale"}.get(exc.name, exc.name)
        raise ScenarioError(t.key(key), exc.detail) from exc
    except HybridGraspError as exc:
        raise ScenarioError(t.key("mesh" if dims["mesh"] else "shape"), str(exc)) from exc


class _Geometry:
    """Contacts from geometry for a scenario (``[geometry]``: tolerance, mu for "auto"), found
    at q0 and the object's initial pose on first use."""

    def __init__(self, t: _Table, hand: HandModel, obj: RigidObject, q0: np.ndarray):
        self.table, self.hand, self.object, self.q0 = t, hand, obj, q0
        self.tolerance = t.get("tolerance", DEFAULT_TOLERANCE)
        self._found: list[GeometricContact] | None = None

    def found(self, path: str) -> list[GeometricContact]:
        if self._found is None:
            try:
                detector = ContactDetector(self.hand, self.object, tolerance=self.tolerance)
            except ConfigurationError as exc:
                raise ScenarioError(self.table.key(exc.name), exc.detail) from exc
            except HybridGraspError as exc:
                raise ScenarioError(path, f"contacts from geometry: {exc}") from exc
            self._found = detector.find(self.q0, self.object.pose)
        return self._found

    def on_link(self, t: _Table, link) -> GeometricContact:
        """The contact found on ``link`` (the one nearest ``near`` if it has several)."""
        candidates = [c for c in self.found(t.path) if c.link == link]
        if not candidates:
            touching = sorted({c.link for c in self.found(t.path)})
            raise ScenarioError(t.key("link"), f"{link!r} does not touch the object at q0 "
                                f"(within {self.tolerance:g} m); the links that do: "
                                f"{', '.join(touching) or 'none'}")
        if not t.has("near"):
            if len(candidates) > 1:
                raise ScenarioError(t.path, f"{link!r} touches the object at "
                                    f"{len(candidates)} places: give near = [...] to choose")
            return candidates[0]
        try:
            near = validation.vector(t.get("near"), "near", (2, 3), bound=validation.MAX_LENGTH,
                                     what="a finite 2- or 3-vector [m]")
        except ConfigurationError as exc:
            raise ScenarioError(t.key("near"), exc.detail) from exc
        return min(candidates, key=lambda c: float(np.linalg.norm(c.point[:near.size] - near)))


def _contacts(raw, geometry: _Geometry) -> tuple[Contact, ...]:
    mode = geometry.hand.mode
    if raw == "auto":
        mu = geometry.table.get("mu")
        found = geometry.found("contacts")
        if not found:
            raise ScenarioError("contacts", f"\"auto\": no link touches the object at q0 (within "
                                f"{geometry.tolerance:g} m)")
        try:
            return tuple(c.to_contact(mu, f"C{i}", mode) for i, c in enumerate(found))
        except ContactError as exc:
            raise ScenarioError(geometry.table.key(exc.field or "mu"), exc.detail) from exc
    if not isinstance(raw, list) or not raw:
        raise ScenarioError("contacts", "must be \"auto\" or a non-empty array of tables "
                            "([[contacts]])")
    contacts = []
    for i, entry in enumerate(raw):
        t = _Table(f"contacts[{i}]", entry, _CONTACT)
        try:
            if not t.has("point") and not t.has("normal"):  # from the geometry
                for key in ("frame", "normal_on"):
                    if t.has(key):
                        raise ScenarioError(t.key(key), "is taken from the geometry when point "
                                            "and normal are not given")
                contact = geometry.on_link(t, t.get("link")).to_contact(
                    t.get("mu"), t.get("name", f"C{i}"), mode)
            else:
                if t.has("near"):
                    raise ScenarioError(t.key("near"), "only chooses among contacts found from "
                                        "geometry (give no point and normal)")
                contact = Contact(t.get("link"), t.get("point"), t.get("normal"), t.get("mu"),
                                  t.get("frame", "world"), t.get("name", f"C{i}"),
                                  t.get("normal_on", "link"))
            contacts.append(contact)
        except ContactError as exc:
            raise ScenarioError(t.key(exc.field) if exc.field else t.path, exc.detail) from exc
    return tuple(contacts)


def _motion(t: _Table, mode: str) -> MotionSettings:
    start = t.table("start", _DISPLACEMENT)
    end = t.table("end", _DISPLACEMENT)
    keys = {"start_angle_deg": start.key("rotation_deg"), "end_angle_deg": end.key("rotation_deg"),
            "start_translation": start.key("translation"),
            "end_translation": end.key("translation")}

    def translation(table: _Table, field_name: str):
        value = table.get("translation", ABSENT)
        if value is ABSENT or mode == "spatial":
            return value
        try:  # planar translations are 2-vectors in the plane
            return tuple(np.append(validation.vector(value, field_name, 2,
                                                     what="a finite 2-vector [m]"), 0.0))
        except ConfigurationError as exc:
            raise ScenarioError(table.key("translation"), exc.detail) from exc

    axis = t.get("axis", ABSENT)
    if axis is not ABSENT:  # any non-zero direction: the file gives an axis, not a unit vector
        try:
            axis = validation.vector(axis, "axis", 3, what="a non-zero 3-vector")
        except ConfigurationError as exc:
            raise ScenarioError(t.key("axis"), exc.detail) from exc
        if not np.any(axis):
            raise ScenarioError(t.key("axis"), f"must be a non-zero 3-vector, got {axis.tolist()}")
        axis = tuple((axis / np.linalg.norm(axis)).tolist())
    motion = _build(lambda f: keys.get(f, t.key(f)), MotionSettings,
                    duration=t.get("duration", ABSENT), axis=axis,
                    start_angle_deg=start.get("rotation_deg", ABSENT),
                    end_angle_deg=end.get("rotation_deg", ABSENT),
                    start_translation=translation(start, "start_translation"),
                    end_translation=translation(end, "end_translation"))
    if mode == "planar" and abs(abs(motion.axis[2]) - 1.0) > 1e-12:
        raise ScenarioError(t.key("axis"), f"must be [0, 0, 1] or [0, 0, -1] in planar mode, "
                            f"got {list(motion.axis)}")
    return motion


# ---------------------------------------------------------------------- closing a hand
@dataclass(frozen=True)
class ClosingProblem:
    """A scenario file read for closing its hand (``hybrid-grasp close``): the hand at its open
    configuration (``hand.q0``), the object, the ``[closing]`` settings (``joints``, ``speeds``,
    ``step``), ``geometry.tolerance`` and ``geometry.mu`` (the contacts' friction coefficient),
    and the file's data, from which the closed scenario is written."""

    hand: HandModel
    object: RigidObject
    q_open: np.ndarray
    joints: tuple[str, ...] | None
    speeds: tuple[float, ...] | None
    step: float
    tolerance: float
    mu: float
    data: dict
    source: str

    def close(self, detector: ContactDetector | None = None) -> ClosedHand:
        """:func:`~hybrid_grasp.closing.close_hand` with these settings; a bad setting is named
        by its key path (``closing.speeds``, ``geometry.tolerance``, ...)."""
        try:
            return close_hand(self.hand, self.object, self.q_open, self.object.pose,
                              joints=self.joints, speeds=self.speeds, step=self.step,
                              tolerance=None if detector is not None else self.tolerance,
                              detector=detector)
        except ConfigurationError as exc:
            table = "geometry" if exc.name == "tolerance" else "closing"
            raise ScenarioError(f"{table}.{exc.name}", exc.detail) from exc


def load_closing_problem(source: str | Path | None = None) -> ClosingProblem:
    """Read a scenario file for :func:`hybrid_grasp.closing.close_hand` (its contacts, if any,
    are not used: closing finds them)."""
    data, path = read_scenario_file(source)
    return parse_closing_problem(data, str(path))


def parse_closing_problem(data: dict, source: str = "<dict>", *,
                          hands: dict | None = None) -> ClosingProblem:
    """A closing problem from a scenario's data (see :func:`load_closing_problem`; ``hands`` as
    in :func:`parse_scenario`)."""
    path = source
    top = _Table("", data, _TOP)
    hand, q0 = _hand(top.table("hand", _HAND), str(path), required=top.has("hand"), hands=hands)
    obj = _object(top.table("object", _OBJECT), hand.mode, str(path), required=top.has("object"))
    closing = top.table("closing", _CLOSING)
    geometry = top.table("geometry", _GEOMETRY)
    joints = closing.get("joints", None)
    if joints is not None and (not isinstance(joints, list) or not joints
                               or not all(isinstance(j, str) for j in joints)):
        raise ScenarioError(closing.key("joints"), f"must be a non-empty list of joint names, "
                            f"got {shown(joints)}")
    speeds = closing.get("speeds", None)
    mu = geometry.get("mu")
    try:
        mu = validation.real(mu, "mu", positive=True)
    except ConfigurationError as exc:
        raise ScenarioError(geometry.key("mu"), exc.detail) from exc
    return ClosingProblem(hand, obj, q0, None if joints is None else tuple(joints),
                          None if speeds is None else tuple(speeds),
                          closing.get("step", DEFAULT_STEP),
                          geometry.get("tolerance", DEFAULT_TOLERANCE), mu, data, str(path))


def closed_scenario(problem: ClosingProblem, q: np.ndarray,
                    contacts: Sequence[GeometricContact]) -> dict:
    """The scenario file's data with the hand closed: ``hand.q0`` the closed configuration
    [rad], the contacts found (point, normal, ``normal_on``, ``geometry.mu``), no ``[closing]``
    table; every other key as in the problem's file."""
    data = copy.deepcopy(problem.data)
    data.pop("closing", None)
    data["name"] = f"{data.get('name', Path(problem.source).stem)}-closed"
    hand = data["hand"]
    hand.pop("q0_deg", None)
    hand["q0"] = [float(x) for x in q]
    # the new file may live elsewhere: its files by absolute paths
    if hand["urdf"].endswith(".urdf"):
        hand["urdf"] = _next_to(problem.source, hand["urdf"])
    if isinstance(data["object"].get("mesh"), str):
        data["object"]["mesh"] = _next_to(problem.source, data["object"]["mesh"])
    declared = [c.to_contact(problem.mu, f"C{i}", problem.hand.mode)
                for i, c in enumerate(contacts)]
    data["contacts"] = [{"name": c.name, "link": c.link, "point": list(c.point),
                         "normal": list(c.normal), "normal_on": c.normal_on, "mu": c.mu}
                        for c in declared]
    return data
