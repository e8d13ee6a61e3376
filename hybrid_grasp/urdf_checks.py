"""Checking URDF files before Pinocchio reads them: every error names the link or joint at fault.

Pinocchio and yourdfpy accept much that is not a fixed-base hand, or fail with messages that name
no element ("does not contain a valid URDF model", "could not convert string to float"). The
hand's URDF is therefore read here first, as XML, and checked:

* structure: a ``<robot>`` root; every link and joint named, names unique; every joint's parent
  and child links exist and differ; every link the child of at most one joint; one root link; no
  cycle; no link unconnected; an ``<inertial>`` has ``<mass>`` and ``<inertia>``, a revolute or
  prismatic joint a ``<limit>``;
* a fixed base: joints are ``revolute``, ``continuous``, ``prismatic`` or ``fixed``
  (``floating`` and ``planar`` joints, a moving base or a free sub-tree, are refused);
* numbers: every ``xyz``, ``rpy`` (joint, inertial, visual and collision origins), ``axis``, mass,
  inertia and limit parses as finite numbers, the
  origins lie within ``MAX_LENGTH`` of their parent frame, axes are unit vectors, masses and
  moments are within ``MAX_MASS``, joint limits have lower <= upper.

Physical checks of the bodies Pinocchio builds (merged inertias) are :mod:`hybrid_grasp.hand`'s.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .exceptions import ModelError
from .inertia import check_inertia
from .validation import MAX_LENGTH, MAX_MASS

#: Joint types of a fixed-base hand.
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")
#: A joint's axis may differ from unit length by this much.
AXIS_TOL = 1e-6


def _numbers(element: ET.Element, attribute: str, count: int, at: tuple[str, str],
             default: str | None = None) -> list[float]:
    """``count`` finite numbers from an attribute of a link's or joint's element; ``at`` is
    (its description for messages, e.g. ``"link 'palm'"``, its name)."""
    where, name = at
    text = element.get(attribute, default)
    if text is None:
        raise ModelError(f"{where}: <{element.tag}> has no {attribute!r} attribute",
                         element=name)
    parts = text.split()
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise ModelError(f"{where}: <{element.tag} {attribute}=\"{text}\"> must be {count} finite "
                         f"number{'s' if count > 1 else ''}", element=name)
    return values


def _origin(parent: ET.Element, at: tuple[str, str]) -> None:
    origin = parent.find("origin")
    if origin is None:
        return
    xyz = _numbers(origin, "xyz", 3, at, "0 0 0")
    _numbers(origin, "rpy", 3, at, "0 0 0")
    if math.sqrt(sum(x * x for x in xyz)) > MAX_LENGTH:
        raise ModelError(f"{at[0]}: origin xyz {xyz} is more than {MAX_LENGTH:g} m from its "
                         "parent frame", element=at[1])


def _check_link(link: ET.Element, name: str) -> None:
    where = f"link {name!r}"
    at = (where, name)
    for tag in ("visual", "collision"):
        for element in link.findall(tag):
            _origin(element, (f"{where} <{tag}>", name))
    inertial = link.find("inertial")
    if inertial is None:
        return
    _origin(inertial, at)
    mass = inertial.find("mass")
    for tag in ("mass", "inertia"):
        if inertial.find(tag) is None:
            raise ModelError(f"{where}: <inertial> has no <{tag}>", element=name)
    value = _numbers(mass, "value", 1, at)[0]
    if value > MAX_MASS:
        raise ModelError(f"{where}: mass must be at most {MAX_MASS:g} kg, got {value}",
                         element=name)
    inertia = inertial.find("inertia")
    m = {}
    for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
        (m[key],) = _numbers(inertia, key, 1, at, "0")
        if abs(m[key]) > MAX_MASS:
            raise ModelError(f"{where}: inertia {key} = {m[key]} exceeds {MAX_MASS:g} kg m^2",
                             element=name)
    tensor = np.array([[m["ixx"], m["ixy"], m["ixz"]], [m["ixy"], m["iyy"], m["iyz"]],
                       [m["ixz"], m["iyz"], m["izz"]]])
    # one link alone may be unphysical where the body Pinocchio merges it into is not (the hand
    # checks merged bodies strictly): only its mass is checked here
    check_inertia(name, value, tensor, allow_massless=True, strict=False)


def _check_joint(joint: ET.Element, name: str, links: dict[str, ET.Element]) -> tuple[str, str]:
    where = f"joint {name!r}"
    at = (where, name)
    kind = joint.get("type")
    if kind in ("floating", "planar"):
        raise ModelError(f"{where} is {kind!r}: a hand's base is fixed and every joint a "
                         f"revolute, continuous, prismatic or fixed one", element=name)
    if kind not in JOINT_TYPES:
        raise ModelError(f"{where}: type must be one of {', '.join(JOINT_TYPES)}, got {kind!r}",
                         element=name)
    ends = []
    for tag in ("parent", "child"):
        element = joint.find(tag)
        link = None if element is None else element.get("link")
        if link is None:
            raise ModelError(f"{where} has no <{tag} link=...>", element=name)
        if link not in links:
            raise ModelError(f"{where}: its {tag} link {link!r} is not defined", element=name)
        ends.append(link)
    if ends[0] == ends[1]:
        raise ModelError(f"{where}: its child link {ends[1]!r} is also its parent",
                         element=name)
    _origin(joint, at)
    if kind != "fixed":
        axis_element = joint.find("axis")
        axis = [1.0, 0.0, 0.0] if axis_element is None else _numbers(axis_element, "xyz", 3,
                                                                      at, "1 0 0")
        norm = math.sqrt(sum(a * a for a in axis))
        if abs(norm - 1.0) > AXIS_TOL:
            raise ModelError(f"{where}: axis must be a unit vector, got {axis} (norm {norm:.6g})",
                             element=name)
    limit = joint.find("limit")
    if limit is None and kind in ("revolute", "prismatic"):
        raise ModelError(f"{where}: a {kind} joint needs a <limit>", element=name)
    if limit is not None and kind in ("revolute", "prismatic"):
        lower = _numbers(limit, "lower", 1, at, "0")[0]
        upper = _numbers(limit, "upper", 1, at, "0")[0]
        if lower > upper:
            raise ModelError(f"{where}: limit lower = {lower} exceeds upper = {upper}",
                             element=name)
    return ends[0], ends[1]


def _named_elements(root: ET.Element, tag: str, path: Path) -> dict[str, ET.Element]:
    """The ``<tag>`` children of the robot by name; each must have a name, used once."""
    elements: dict[str, ET.Element] = {}
    for element in root.findall(tag):
        name = element.get("name")
        if not name:
            raise ModelError(f"{path}: a <{tag}> has no name")
        if name in elements:
            raise ModelError(f"{path}: {tag} {name!r} is defined twice", element=name)
        elements[name] = element
    return elements


def _named(path: Path, check, *args):
    """Run a link's or joint's check; its errors are prefixed with the file's path."""
    try:
        return check(*args)
    except ModelError as exc:
        raise ModelError(f"{path}: {exc}", element=exc.element) from None


def check_urdf(path: str | Path) -> None:
    """Check a URDF file as a fixed-base hand (see the module docstring).

    Raises:
        ModelError: naming the file and the link or joint at fault (``.element``).
    """
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ModelError(f"{path}: not well-formed XML ({exc})") from exc
    except OSError as exc:
        raise ModelError(f"{path}: cannot be read ({exc})") from exc
    if root.tag != "robot":
        raise ModelError(f"{path}: the root element must be <robot>, got <{root.tag}>")
    links = _named_elements(root, "link", path)
    for name, link in links.items():
        _named(path, _check_link, link, name)
    if not links:
        raise ModelError(f"{path}: the robot has no link")
    parent_of: dict[str, tuple[str, str]] = {}
    for name, joint in _named_elements(root, "joint", path).items():
        parent, child = _named(path, _check_joint, joint, name, links)
        if child in parent_of:
            raise ModelError(f"{path}: link {child!r} is the child of two joints "
                             f"({parent_of[child][1]!r} and {name!r})", element=child)
        parent_of[child] = (parent, name)
    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        what = ", ".join(repr(r) for r in roots) if roots else "none (a cycle)"
        raise ModelError(f"{path}: a hand has one root link (its base), found {what}",
                         element=roots[1] if len(roots) > 1 else None)
    for name in links:  # follow parents to the root: a cycle never gets there
        seen = {name}
        link = name
        while link in parent_of:
            link = parent_of[link][0]
            if link in seen:
                raise ModelError(f"{path}: the joints form a cycle through link {link!r}",
                                 element=link)
            seen.add(link)
