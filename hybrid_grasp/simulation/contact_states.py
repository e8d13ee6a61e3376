"""The designed contacts' states over a run with unilateral contacts: stick, slide or separated,
their accumulated slip and separation, the events they make, and when the grasp is lost.

A contact model that lets contacts slide and open (:mod:`~hybrid_grasp.simulation.frictional`,
or the MuJoCo peer) tells a :class:`ContactStates` after every step which designed contacts
pressed, how fast each slid over the object and whether its friction was saturated; the
bookkeeping and its rules are the same for every such model, so that their verdicts compare.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import validation
from .results import GRASP_LOST, SEPARATION, SLIP, Event

#: Contact states of the designed contacts, as recorded (``contact_state`` codes).
STICK, SLIDE, SEPARATED = 0, 1, 2
STATE_NAMES = ("stick", "slide", "separated")
#: A designed contact pressing with less than this normal force [N] is separated.
MIN_NORMAL_FORCE = 1e-9
#: A slip or separation episode ends after this long sticking [s].
EPISODE_GAP = 0.01


def designed_contact(joint: int, point: np.ndarray, object_point: np.ndarray,
                     design_joints: np.ndarray, design_points: np.ndarray,
                     design_object_points: np.ndarray) -> int:
    """The designed contact (index, or -1) a contact found belongs to: of the designed contacts
    on the same moving body (joint index ``joint``; ``design_joints`` (L,)), the nearest by its
    point on the link or its material point on the object (whichever is nearer: a contact sliding
    on the object keeps its link point, one sliding on the link its object point), as a force
    sensor on that body would measure it; -1 on a body without designed contacts.

    Args:
        point, object_point: (3,) the contact's points on the link and on the object [m].
        design_points, design_object_points: (L, 3) the designed contacts' points on their links
            and their material points on the object, at the same state, world axes [m].
    """
    same_body = np.flatnonzero(design_joints == joint)
    if not same_body.size:
        return -1
    distance = np.minimum(np.linalg.norm(design_points[same_body] - point, axis=1),
                          np.linalg.norm(design_object_points[same_body] - object_point, axis=1))
    return int(same_body[int(np.argmin(distance))])


@dataclass(frozen=True)
class StateRules:
    """When a designed contact slides, and when the grasp is lost (validated on construction).

    Attributes:
        slip_speed: a contact whose friction is saturated and whose tangential speed over the
            object exceeds this slides [m/s].
        lost_slip: the grasp is lost (the run stops with a ``"grasp_lost"`` event: the
            controller's model of its grasp no longer describes it) when a designed contact
            has slid this far [m] ...
        lost_separation: ... or when every designed contact has been separated this long
            without a break [s] (the object is free; one contact of an enveloping grasp that
            opens fails the held verdict but does not end the run).
    """

    slip_speed: float = 1e-6
    lost_slip: float = 0.01
    lost_separation: float = 0.02

    def __post_init__(self):
        values = {
            "slip_speed": validation.real(self.slip_speed, "slip_speed", positive=True,
                                          unit="[m/s]"),
            "lost_slip": validation.real(self.lost_slip, "lost_slip", positive=True,
                                         high=validation.MAX_LENGTH, unit="[m]"),
            "lost_separation": validation.duration(self.lost_separation, "lost_separation"),
        }
        for name, value in values.items():
            object.__setattr__(self, name, value)


class ContactStates:
    """The states, records and events of a grasp's L designed contacts (see the module
    docstring).

    Args:
        names: (L,) the contacts' names.
        mu: (L,) their friction coefficients (for the messages).
        rules: :class:`StateRules`.

    Attributes:
        state: (L,) each contact's state after the latest step: SEPARATED (no normal force),
            SLIDE (friction saturated and moving), else STICK.
        slip: (L,) accumulated slip distance of each contact [m]: the integral of its tangential
            speed over the object while it presses.
        separated_time: (L,) accumulated time each contact was separated [s].
        penetration: the largest penetration since the latest report [m].
        found: the number of contacts in the latest step (designed or not).
    """

    def __init__(self, names, mu, rules: StateRules):
        self.names = tuple(names)
        self.mu = np.array(mu, float)
        self.rules = rules
        L = len(self.names)
        self.state = np.full(L, STICK)
        self.slip = np.zeros(L)
        self.separated_time = np.zeros(L)
        self.penetration = 0.0
        self.found = 0
        self._in_episode = np.zeros(L, dtype=bool)
        self._last_moving = np.full(L, -np.inf)  # when each contact last slid or separated [s]
        self._free_since = np.inf  # since when no contact presses [s]

    def update(self, pressing: np.ndarray, speeds: np.ndarray, saturated: np.ndarray,
               dt: float, penetration: float, found: int) -> None:
        """After a step of dt [s]: which contacts pressed (L,) and with saturated friction (L,),
        their tangential speeds over the object (L,) [m/s], the step's largest penetration [m]
        and the number of contacts it had."""
        self.slip += np.where(pressing, speeds * dt, 0.0)
        self.separated_time += np.where(pressing, 0.0, dt)
        sliding = saturated & (speeds > self.rules.slip_speed)
        self.state = np.where(~pressing, SEPARATED, np.where(sliding, SLIDE, STICK))
        self.penetration = max(self.penetration, float(penetration))
        self.found = int(found)

    def events(self, t: float, step: int) -> tuple[list[Event], bool]:
        """Events of the latest step: a contact that starts to slide or separates, once per
        episode (an episode ends after EPISODE_GAP s of sticking, so the micro-slips of a force
        near its cone's boundary are one episode), and ``"grasp_lost"`` (see
        :class:`StateRules`), which ends the run; and whether some contact slides or is
        separated now."""
        names, events = self.names, []
        moving = self.state != STICK
        for i in np.flatnonzero(moving & ~self._in_episode):
            if self.state[i] == SLIDE:
                events.append(Event(SLIP, t, step, int(i), names[i], float(self.slip[i]),
                                    f"contact {names[i]} (index {i}) slides (slip so far "
                                    f"{self.slip[i]:.3g} m, mu = {self.mu[i]:g})"))
            else:
                events.append(Event(SEPARATION, t, step, int(i), names[i],
                                    float(self.separated_time[i]),
                                    f"contact {names[i]} (index {i}) separated from the object"))
        self._last_moving = np.where(moving, t, self._last_moving)
        self._in_episode = t - self._last_moving < EPISODE_GAP
        self._free_since = (min(self._free_since, t) if np.all(self.state == SEPARATED)
                            else np.inf)
        rules, worst = self.rules, int(np.argmax(self.slip))
        if self.slip[worst] > rules.lost_slip:
            slid = self.slip[worst]
            events.append(Event(GRASP_LOST, t, step, worst, names[worst], float(slid),
                                f"the grasp is lost: contact {names[worst]} (index {worst}) slid "
                                f"{slid * 1e3:.3g} mm (> {rules.lost_slip * 1e3:g} mm)"))
        elif t - self._free_since > rules.lost_separation:
            events.append(Event(GRASP_LOST, t, step, None, None, float(self.slip[worst]),
                                f"the grasp is lost: no contact has pressed for "
                                f"{(t - self._free_since) * 1e3:.3g} ms (> "
                                f"{rules.lost_separation * 1e3:g} ms)"))
        return events, bool(moving.any())

    def report(self) -> dict[str, np.ndarray]:
        """The records at a control instant: ``contact_state`` (L,) codes, ``slip_m`` (L,),
        ``separated_s`` (L,), the largest ``penetration_m`` since the previous report and
        ``contacts_found`` (the number of contacts in the latest step)."""
        report = {"contact_state": self.state.astype(float), "slip_m": self.slip.copy(),
                  "separated_s": self.separated_time.copy(),
                  "penetration_m": np.array([self.penetration]),
                  "contacts_found": np.array([float(self.found)])}
        self.penetration = 0.0
        return report
