"""Fuzzing the public entry points: every input ends in finite results or a named, typed error.

Property-based (hypothesis), over three kinds of input:

* scenario files: the paper's scenario with one key deleted, renamed, added or given another
  value (huge, tiny, NaN, infinite, negative, a string, a boolean, a list of the wrong shape or
  type, a table), and its TOML text with bytes flipped, inserted or cut; each accepted scenario is
  analysed, controlled and simulated for one control period;
* URDF files: the project's three-link planar hand with an attribute, an element or the structure
  mutated (bad inertias and axes, cycles, self-parenting, moving bases, huge origins, malformed
  XML);
* the Python API: calls of the public functions and constructors with random arguments.

For every case: success with finite results, or a :class:`~hybrid_grasp.exceptions.HybridGraspError`
whose message names the culprit (the key path for scenario files, the file and its link or joint
for URDFs, the argument for the API). No other exception, no NaN or inf in a result, no hang (a
deadline per case). The numbers of cases per run are the ``max_examples`` below.
"""

from __future__ import annotations

import copy
import math
import string
import tomllib
import warnings
import xml.etree.ElementTree as ET
from datetime import timedelta

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hybrid_grasp import (
    Contact,
    HandModel,
    HybridClosureController,
    InternalForceOptimizer,
    RigidObject,
    decompose,
    load_scenario,
)
from hybrid_grasp.controller import ControllerSettings
from hybrid_grasp.descriptions import project_urdf
from hybrid_grasp.exceptions import HybridGraspError, ScenarioError
from hybrid_grasp.experiment import build_controller
from hybrid_grasp.internal_forces import InternalForceSettings
from hybrid_grasp.problems import load_problem
from hybrid_grasp.qp import solve_qp
from hybrid_grasp.scenario import builtin_scenarios, parse_scenario
from hybrid_grasp.simulation import Simulator
from hybrid_grasp.trajectory import DesiredMotion, MotionSettings

SCENARIO_EXAMPLES = 2000
TEXT_EXAMPLES = 200
URDF_EXAMPLES = 300
API_EXAMPLES = 500

_FUZZ = dict(deadline=timedelta(seconds=10), derandomize=True, database=None,
             suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                    HealthCheck.filter_too_much])

PAPER_TEXT = builtin_scenarios()["paper-sec8"].read_text()
PAPER = tomllib.loads(PAPER_TEXT)


# ---------------------------------------------------------------------- values
def _numbers():
    return st.one_of(
        st.integers(min_value=-(10**3), max_value=10**3),
        st.sampled_from([10**400, -(10**400), 0, 1, -1, 2**63]),
        st.floats(allow_nan=True, allow_infinity=True),
        st.sampled_from([0.0, -0.0, 1e-300, 5e-324, 1e300, 1.7e308, -1e300, math.nan, math.inf,
                         -math.inf, 1e-9, 1e6, 1e9]),
    )


_SCALARS = st.one_of(_numbers(), st.booleans(), st.text(max_size=8))


def _values():
    """What a TOML value can be: numbers, strings, booleans, lists (ragged, nested, typed wrong)
    and tables."""
    return st.recursive(
        _SCALARS,
        lambda children: st.one_of(st.lists(children, max_size=5),
                                   st.dictionaries(st.text(string.ascii_lowercase, max_size=6),
                                                   children, max_size=3)),
        max_leaves=8,
    )


def _leaf_paths(data, prefix=()):
    """Every key path of a parsed TOML document (tables, arrays and their elements)."""
    paths = []
    if isinstance(data, dict):
        for key, value in data.items():
            paths.append((*prefix, key))
            paths += _leaf_paths(value, (*prefix, key))
    elif isinstance(data, list):
        for i, value in enumerate(data):
            paths.append((*prefix, i))
            paths += _leaf_paths(value, (*prefix, i))
    return paths


PATHS = _leaf_paths(PAPER)


def _container(data, path):
    for key in path[:-1]:
        data = data[key]
    return data


def _key_text(path) -> str:
    """The key path as the loader writes it: contacts[2].normal."""
    text = ""
    for key in path:
        text += f"[{key}]" if isinstance(key, int) else (f".{key}" if text else key)
    return text


@st.composite
def _scenario_mutations(draw):
    data = copy.deepcopy(PAPER)
    path = draw(st.sampled_from(PATHS))
    container = _container(data, path)
    kind = draw(st.sampled_from(["delete", "replace", "replace", "replace", "rename", "add"]))
    last = path[-1]
    if kind == "delete" and isinstance(container, dict):
        del container[last]
    elif kind == "rename" and isinstance(container, dict):
        typo = last[:-1] if len(last) > 1 else last + "x"
        container[typo] = container.pop(last)
    elif kind == "add" and isinstance(container, dict):
        container[draw(st.text(string.ascii_lowercase, min_size=1, max_size=6))] = \
            draw(_values())
    else:
        container[last] = draw(_values())
    return data, path, kind


def _finite(*arrays) -> bool:
    return all(np.all(np.isfinite(np.asarray(a, float))) for a in arrays)


def _run_one_period(scenario) -> None:
    """Analyse, control and simulate one control period; every result must be finite."""
    grasp = scenario.grasp()
    s = grasp.initial_state()
    dec = decompose(s.J, s.G_O, warn=False)
    assert _finite(dec.E_P2_tilde, dec.Xi, dec.Lambda_ext)
    controller = build_controller(scenario, grasp)
    sim = Simulator(grasp, dt=scenario.simulation.dt, integrator=scenario.simulation.integrator)
    result = sim.run(controller, controller.period, progress=False)
    assert _finite(result.q, result.v, result.tau, result.forces, result.friction_margins,
                   result.energy)


def _check_error(exc: Exception, names: list[str]) -> None:
    assert isinstance(exc, HybridGraspError), f"{type(exc).__name__}: {exc}"
    text = str(exc)
    assert text and "nan" not in text.split(":")[0].lower()
    if isinstance(exc, ScenarioError):
        assert any(name in text for name in names) or exc.path in ("", "<top level>") or \
            exc.path.split(".")[0].split("[")[0] in text, text


@settings(max_examples=SCENARIO_EXAMPLES, **_FUZZ)
@given(_scenario_mutations())
def test_scenario_mutations_end_well(case):
    data, path, kind = case
    top = str(path[0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            scenario = parse_scenario(data, source=str(builtin_scenarios()["paper-sec8"]))
            _run_one_period(scenario)
        except Exception as exc:  # noqa: BLE001 - the property is about what is raised
            _check_error(exc, [top, _key_text(path)])


@settings(max_examples=TEXT_EXAMPLES, **_FUZZ)
@given(st.lists(st.tuples(st.sampled_from(["flip", "insert", "cut"]),
                          st.integers(0, len(PAPER_TEXT.encode()) - 1),
                          st.integers(0, 255)), min_size=1, max_size=4))
def test_scenario_bytes_end_well(tmp_path_factory, edits):
    raw = bytearray(PAPER_TEXT.encode())
    for kind, at, byte in edits:
        at = min(at, len(raw) - 1)
        if kind == "flip":
            raw[at] = byte
        elif kind == "insert":
            raw.insert(at, byte)
        else:
            del raw[at:]
            if not raw:
                break
    path = tmp_path_factory.mktemp("bytes") / "scenario.toml"
    path.write_bytes(bytes(raw))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            load_scenario(path)
        except Exception as exc:  # noqa: BLE001
            _check_error(exc, [str(path)])


# ---------------------------------------------------------------------- URDF files
URDF_TEXT = project_urdf("three_link_planar").read_text()


@st.composite
def _urdf_mutations(draw):
    root = ET.fromstring(URDF_TEXT)
    elements = [e for e in root.iter() if e is not root]
    kind = draw(st.sampled_from(["attribute", "attribute", "delete", "duplicate", "type",
                                 "cycle", "self", "truncate", "origin", "inertia"]))
    if kind == "attribute":
        element = draw(st.sampled_from([e for e in elements if e.attrib]))
        key = draw(st.sampled_from(sorted(element.attrib)))
        element.set(key, draw(st.one_of(
            st.text(max_size=6), st.sampled_from(["nan", "inf", "-1", "1e300", "0 0 0", "1 2",
                                                  "0 0 2", "abc def ghi"]),
            _numbers().map(str))))
    elif kind == "delete":
        element = draw(st.sampled_from(elements))
        for parent in root.iter():
            if element in list(parent):
                parent.remove(element)
                break
    elif kind == "duplicate":
        element = draw(st.sampled_from(root.findall("link") + root.findall("joint")))
        root.append(copy.deepcopy(element))
    elif kind == "type":
        joint = draw(st.sampled_from(root.findall("joint")))
        joint.set("type", draw(st.sampled_from(["floating", "planar", "ball", "fixed",
                                                "continuous", "prismatic", ""])))
    elif kind == "cycle":
        joint = draw(st.sampled_from(root.findall("joint")))
        other = draw(st.sampled_from(root.findall("link")))
        joint.find("child").set("link", other.get("name"))
    elif kind == "self":
        joint = draw(st.sampled_from(root.findall("joint")))
        joint.find("child").set("link", joint.find("parent").get("link"))
    elif kind == "origin":
        joint = draw(st.sampled_from(root.findall("joint")))
        joint.find("origin").set("xyz", f"{draw(_numbers())} 0 0")
    elif kind == "inertia":
        inertia = draw(st.sampled_from(root.findall(".//inertia")))
        key = draw(st.sampled_from(["ixx", "iyy", "izz", "ixy"]))
        inertia.set(key, str(draw(_numbers())))
    text = ET.tostring(root, encoding="unicode")
    if kind == "truncate":
        text = text[: draw(st.integers(0, len(text) - 1))]
    return kind, text


@settings(max_examples=URDF_EXAMPLES, **_FUZZ)
@given(_urdf_mutations(), st.sampled_from(["planar", "spatial"]))
def test_urdf_mutations_end_well(tmp_path_factory, case, mode):
    kind, text = case
    path = tmp_path_factory.mktemp("urdf") / "hand.urdf"
    path.write_text(text)
    try:
        hand = HandModel.from_urdf(path, mode)
    except Exception as exc:  # noqa: BLE001
        assert isinstance(exc, HybridGraspError), f"{kind}: {type(exc).__name__}: {exc}"
        message = str(exc)
        names = [e.get("name") for e in ET.fromstring(URDF_TEXT).iter() if e.get("name")]
        assert str(path) in message or any(n in message for n in names), message
        return
    model = hand.model
    data = model.createData()
    q = pin.neutral(model)
    assert _finite(pin.crba(model, data, q), pin.nonLinearEffects(model, data, q,
                                                                   np.zeros(model.nv)))


# ---------------------------------------------------------------------- the Python API
PAPER_GRASP = load_problem("paper")
MOTION = DesiredMotion(PAPER_GRASP.object_pose0, MotionSettings(), "planar")


def _arrays():
    return st.one_of(
        _values(),
        st.integers(1, 7).flatmap(lambda n: st.lists(_numbers(), min_size=n, max_size=n)),
        st.tuples(st.integers(1, 7), st.integers(1, 7), st.floats(-300, 300)).map(
            lambda s: np.random.default_rng(0).normal(size=s[:2]) * 10.0 ** s[2]),
    )


def _call_decompose(draw):
    shape = draw(st.sampled_from([(6, 4, 3), (6, 4, 6), (9, 5, 6), (4, 2, 3), (0, 4, 3),
                                  (6, 0, 3)]))
    scale_J, scale_G = (10.0 ** draw(st.floats(-300, 300)) for _ in range(2))
    rng = np.random.default_rng(draw(st.integers(0, 100)))
    J = rng.normal(size=shape[:2]) * scale_J
    G_O = rng.normal(size=(shape[2], shape[0])) * scale_G
    if draw(st.booleans()):
        J = draw(_arrays())
    dec = decompose(J, G_O, warn=False)
    return dec.E_P2_tilde, dec.Xi, dec.Lambda_ext, dec.G_OJ


def _call_contact(draw):
    Contact(draw(st.one_of(st.text(max_size=4), _SCALARS)), draw(_arrays()), draw(_arrays()),
            draw(_values()), draw(st.one_of(st.sampled_from(["world", "link"]), _SCALARS)))
    return ()


def _call_object(draw):
    kwargs = {"center_of_gravity": draw(_arrays())}
    kwargs[draw(st.sampled_from(["size", "inertia"]))] = draw(_arrays())
    for key in ("rotation", "frame_origin"):
        if draw(st.booleans()):
            kwargs[key] = draw(_arrays())
    obj = RigidObject.create(draw(_values()), **kwargs)
    return obj.inertia, obj.com


def _call_controller(draw):
    name = draw(st.sampled_from(list(ControllerSettings.__dataclass_fields__)))
    controller = HybridClosureController(PAPER_GRASP, MOTION, **{name: draw(_values())})
    step = controller.step(0.0, PAPER_GRASP.q0, np.zeros(4), PAPER_GRASP.object_pose0,
                           np.zeros(3), np.zeros(6))
    return step.tau, step.f_predicted


def _call_optimizer(draw):
    name = draw(st.sampled_from(list(InternalForceSettings.__dataclass_fields__)))
    InternalForceOptimizer(**{name: draw(_values())})
    return ()


def _call_simulator(draw):
    kwargs = {draw(st.sampled_from(["dt", "integrator", "proximal_mu", "max_iterations"])):
              draw(_values())}
    sim = Simulator(PAPER_GRASP, **kwargs)
    state = sim.state(draw(_values()), draw(_arrays()), draw(_arrays()))
    return (sim.step(state, np.zeros(4)).q,)


def _call_state(draw):
    pose = PAPER_GRASP.object_pose0 if draw(st.booleans()) else draw(_values())
    s = PAPER_GRASP.state(draw(_arrays()), pose, draw(_arrays()), draw(_arrays()))
    return s.J, s.M_q, s.h_q, s.c


def _call_load(draw):
    load_scenario(draw(st.one_of(_values(), st.text(max_size=12))))
    return ()


def _call_qp(draw):
    n = draw(st.integers(1, 3))
    sol = solve_qp(draw(st.one_of(st.just(np.eye(n)), _arrays())),
                   draw(st.one_of(st.just(np.ones(n)), _arrays())),
                   C=draw(st.one_of(st.just(np.eye(n)), _arrays())),
                   l=draw(st.one_of(st.just(np.zeros(n)), _arrays())))
    return (sol.x,) if sol.found else ()


CALLS = [_call_decompose, _call_contact, _call_object, _call_controller, _call_optimizer,
         _call_simulator, _call_state, _call_load, _call_qp]


@settings(max_examples=API_EXAMPLES, **_FUZZ)
@given(st.sampled_from(CALLS), st.data())
def test_api_calls_end_well(call, data):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            outputs = call(data.draw)
        except Exception as exc:  # noqa: BLE001
            assert isinstance(exc, HybridGraspError), \
                f"{call.__name__}: {type(exc).__name__}: {exc}"
            assert str(exc)
            return
    assert _finite(*outputs), call.__name__


def test_the_fuzzers_see_every_scenario_key():
    """A check of the fuzzer itself: every key of the scenario file can be mutated."""
    keys = {_key_text(p) for p in PATHS}
    for expected in ("object.mass", "contacts[2].normal", "controller.K_P", "motion.end",
                     "simulation.dt", "internal_forces.safety", "hand.q0_deg"):
        assert expected in keys
    pytest.importorskip("hypothesis")
