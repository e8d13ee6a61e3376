"""Closing a hand on an object: joints move until the links they carry touch it.

From an open configuration the closing joints move together, each at its relative speed (the
sign is the closing direction), in steps of at most ``step`` rad (or m) for the fastest. After
each step every link shape's signed distance to the object is measured
(:class:`~hybrid_grasp.contact_detection.ContactDetector`); a step that would push a link into
the object deeper than the tolerance is halved until it does not. A joint stops when a link it
moves touches the object (within the tolerance) or when it reaches its limit; joints further out
along the finger go on, so a finger wraps around the object (an enveloping grasp: proximal and
middle phalanges first, then the distal ones), as in GraspIt!'s auto-grasp. The palm does not move;
its contacts are collected at the end like every other.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from . import validation
from .contact_detection import DEFAULT_TOLERANCE, ContactDetector, GeometricContact
from .exceptions import ConfigurationError
from .hand import HandModel
from .rigid_object import RigidObject

#: Largest joint motion per closing step [rad or m] (for the fastest joint).
DEFAULT_STEP = 2e-3
#: A step is halved at most this many times before the joint is taken as touching.
MAX_HALVINGS = 12

#: Why a joint stopped.
TOUCHED, AT_LIMIT, STILL_OPEN = "touched", "at_limit", "still_open"


@dataclass(frozen=True)
class ClosedHand:
    """The result of :func:`close_hand`.

    Attributes:
        q: (nq,) the closed configuration.
        contacts: the contacts at q, in the hand's collision-shape order.
        stopped: joint name -> ``"touched"``, ``"at_limit"`` or ``"still_open"`` (the step
            budget ran out) for each closing joint.
        steps: the number of accepted steps.
    """

    q: np.ndarray
    contacts: tuple[GeometricContact, ...]
    stopped: dict[str, str]
    steps: int


def close_hand(hand: HandModel, obj: RigidObject, q_open, object_pose: pin.SE3, *,
               joints: Sequence[str] | None = None, speeds: Sequence[float] | None = None,
               step: float = DEFAULT_STEP, tolerance: float | None = None,
               max_steps: int = 20_000, detector: ContactDetector | None = None) -> ClosedHand:
    """Close a hand on an object (see the module docstring).

    Args:
        hand: a hand with collision shapes (one-degree-of-freedom joints).
        obj: the object, with a shape.
        q_open: (nq,) the open configuration.
        object_pose: the object's pose (it does not move).
        joints: the closing joints (default every joint).
        speeds: their relative speeds, signed (default +1 each: most hands flex with positive
            angles).
        step: the largest motion per step of the fastest joint [rad or m].
        tolerance: a link within this of the object touches it [m] (default DEFAULT_TOLERANCE,
            or the detector's).
        max_steps: the step budget.
        detector: a detector of this hand and object to reuse (its tolerance is the closing's).
    """
    model = hand.model
    q = hand.configuration(q_open)
    names = list(hand.joint_names) if joints is None else list(joints)
    for name in names:
        if name not in hand.joint_names:
            raise ConfigurationError("joints", name, f"joint names of the hand "
                                     f"({', '.join(hand.joint_names)})")
        if model.joints[model.getJointId(name)].nq != 1:
            raise ConfigurationError("joints", name, "joints of one degree of freedom")
    rates = np.ones(len(names)) if speeds is None else validation.vector(
        speeds, "speeds", len(names), what=f"{len(names)} relative speeds")
    if not np.all(rates != 0.0):
        raise ConfigurationError("speeds", speeds, "non-zero relative speeds")
    step = validation.real(step, "step", positive=True, high=1.0)
    max_steps = validation.integer(max_steps, "max_steps", minimum=1)
    if detector is None:
        detector = ContactDetector(hand, obj, tolerance=DEFAULT_TOLERANCE if tolerance is None
                                   else tolerance)
    elif tolerance is not None and tolerance != detector.tolerance:
        raise ConfigurationError("tolerance", tolerance, f"the detector's, "
                                 f"{detector.tolerance:g} m (or not given)")
    tolerance = detector.tolerance
    index = np.array([model.joints[model.getJointId(n)].idx_q for n in names])
    lower, upper = model.lowerPositionLimit[index], model.upperPositionLimit[index]
    moved = _moved_links(hand, names)
    rates = rates / np.max(np.abs(rates))
    active = np.ones(len(names), dtype=bool)
    stopped = {n: STILL_OPEN for n in names}
    steps = 0
    gaps = detector.link_gaps(q, object_pose)
    while active.any() and steps < max_steps:
        watched = set().union(*(moved[k] for k in np.flatnonzero(active)))
        delta = step
        for _ in range(MAX_HALVINGS):
            trial = q.copy()
            trial[index[active]] = np.clip(q[index[active]] + delta * rates[active],
                                           lower[active], upper[active])
            new = detector.link_gaps(trial, object_pose)
            # no moved link goes deeper into the object than the tolerance (or than it was)
            if all(new[link] >= min(-tolerance, gaps[link]) for link in watched if link in new):
                break
            delta /= 2.0
        else:  # even the smallest step goes in: the links in the way touch already
            trial, new = q, gaps
        q, gaps = trial, new
        steps += 1
        for k in np.flatnonzero(active):
            if any(gaps.get(link, np.inf) <= tolerance for link in moved[k]):
                active[k], stopped[names[k]] = False, TOUCHED
            elif (rates[k] > 0 and q[index[k]] >= upper[k]) or (
                    rates[k] < 0 and q[index[k]] <= lower[k]):
                active[k], stopped[names[k]] = False, AT_LIMIT
    contacts = tuple(detector.find(q, object_pose))
    return ClosedHand(q, contacts, stopped, steps)


def _moved_links(hand: HandModel, joints: Sequence[str]) -> list[set[str]]:
    """For each joint, the links it moves (those whose frames hang below it)."""
    model = hand.model
    subtrees = {j: set(model.subtrees[j]) for j in range(1, model.njoints)}
    links = [f for f in model.frames if f.type == pin.FrameType.BODY]
    return [{f.name for f in links if f.parentJoint in subtrees[model.getJointId(name)]}
            for name in joints]
