"""The exceptions of hybrid_grasp: one root, specific subclasses that carry the offending data.

Every error the library raises on bad input or on a failed computation is a
:class:`HybridGraspError`, so ``except HybridGraspError`` catches all of them and nothing else.
"""

from __future__ import annotations

from collections.abc import Sequence


class HybridGraspError(Exception):
    """Root of every error raised by hybrid_grasp."""


class ModelError(HybridGraspError):
    """A hand or object model is physically invalid (mass, inertia, joint axis, URDF content)."""

    def __init__(self, message: str, *, element: str | None = None):
        super().__init__(message)
        self.element = element


class LinkNotFound(HybridGraspError):
    """A link name that the hand does not have; lists the links that exist."""

    def __init__(self, name: str, links: Sequence[str]):
        self.name = name
        self.links = list(links)
        super().__init__(
            f"link {name!r} is not in the hand; its links are: {', '.join(self.links)}"
        )


class RobotNotFound(HybridGraspError):
    """A hand name that is neither a project hand nor an installed example-robot-data robot;
    suggests the closest names.

    Attributes:
        name: the name asked for.
        suggestions: the closest known names (may be empty).
    """

    def __init__(self, name: str, suggestions: Sequence[str]):
        self.name = name
        self.suggestions = list(suggestions)
        hint = (f"; did you mean {' or '.join(repr(s) for s in self.suggestions)}?"
                if self.suggestions else "")
        super().__init__(
            f"no hand {name!r}: not a URDF file, a project hand or an example-robot-data "
            f"robot{hint} (hybrid_grasp.descriptions.available_hands() lists them all)"
        )


class ContactError(HybridGraspError):
    """A contact declaration is invalid (link, point, normal, friction coefficient, frame).

    Attributes:
        index: the contact's position in the grasp (``None`` while it is being constructed).
        name: the contact's name, when known.
        field: the offending field (``point``, ``normal``, ``mu``, ...).
        detail: the message without the contact and field (a scenario error names its key).
    """

    def __init__(self, message: str, *, index: int | None = None, field: str | None = None,
                 name: str | None = None):
        where = ""
        if index is not None:
            where = f"contact {name} (index {index}): " if name else f"contact {index}: "
        super().__init__(where + (f"{field} " if field else "") + message)
        self.index = index
        self.name = name
        self.field = field
        self.detail = message


class ShapeError(HybridGraspError):
    """An array has the wrong shape or holds non-finite values."""


def shown(value, limit: int = 120) -> str:
    """``repr(value)``, shortened to about ``limit`` characters for messages."""
    try:
        text = repr(value)
    except Exception:  # a broken __repr__ must not hide the real error
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 15] + " ... " + text[-10:]


class ConfigurationError(HybridGraspError):
    """An option or argument has an invalid value; names it, shows the value and says what is
    allowed.

    Attributes:
        name: the option's name (a key path in scenario files, e.g. ``controller.period``).
        value: the value found.
        allowed: what is allowed, in words.
        detail: the message without the name (``must be ..., got ...``).
    """

    def __init__(self, name: str, value, allowed: str):
        self.name = name
        self.value = value
        self.allowed = allowed
        self.detail = f"must be {allowed}, got {shown(value)}"
        super().__init__(f"{name} {self.detail}")


class UnreachablePose(HybridGraspError):
    """The hand cannot keep its contacts on the object at a requested object pose."""

    def __init__(self, separation: float, iterations: int):
        self.separation = separation
        super().__init__(
            f"the hand cannot follow the object to this pose: contact separation "
            f"{separation:.3e} m after {iterations} iterations"
        )


class DecompositionError(HybridGraspError):
    """The closure decomposition cannot be formed (e.g. an assumption of the paper fails)."""


class GraspDimensionChange(DecompositionError):
    """The grasp's subspace dimensions changed between two control steps (a singular
    configuration): the bases of the law cannot be continued. A simulation stops there with a
    ``"dimension_change"`` event.

    Attributes:
        before: the dimensions (a~, b) at the previous step.
        after: the dimensions (a~, b) now.
    """

    def __init__(self, before: tuple[int, int], after: tuple[int, int]):
        self.before = before
        self.after = after
        super().__init__(
            f"the grasp changed its dimensions (a~ {before[0]} -> {after[0]}, b {before[1]} -> "
            f"{after[1]}): a singular configuration; the controller cannot continue its bases"
        )


class HyperstaticGraspError(HybridGraspError):
    """Contact forces are not unique: ker J^T and ker G_O intersect (a hyperstatic grasp)."""

    def __init__(self, dimension: int):
        self.dimension = dimension
        super().__init__(
            f"the grasp is hyperstatic (dim(ker J^T ∩ ker G_O) = {dimension}): the contact forces "
            "are not determined by the torques and the object wrench; pass least_norm=True "
            "(in a scenario file: controller.least_norm = true) to choose the least-norm forces "
            "explicitly"
        )


class InfeasibleInternalForces(HybridGraspError):
    """No internal force keeps every contact inside its (safety-scaled) friction cone.

    Attributes:
        contacts: indices of the contacts that cannot be kept inside their cones.
        names: their names (when the caller gave the contacts' names), else ``None``.
        time: the instant of the desired trajectory [s], or ``None`` for a single solve.
        margins: friction margins [N] of the best (maximum-margin) internal force, per contact.
    """

    def __init__(self, contacts: Sequence[int], time: float | None, margins: Sequence[float],
                 names: Sequence[str] | None = None):
        self.contacts = list(contacts)
        self.names = None if names is None else [names[i] for i in self.contacts]
        self.time = time
        self.margins = list(margins)
        when = f" at t = {time:.4f} s" if time is not None else ""
        label = (lambda i: f"contact {i}") if names is None else (
            lambda i: f"contact {names[i]} (index {i})")
        worst = ", ".join(f"{label(i)}: {margins[i]:+.4g} N" for i in self.contacts)
        super().__init__(
            f"no internal force satisfies the friction constraints{when}; best achievable "
            f"margins of the failing contacts: {worst}"
        )


class SolverError(HybridGraspError):
    """The QP backend failed for a reason other than infeasibility."""


class ScenarioError(HybridGraspError):
    """A scenario file is invalid; the message names the key path and the bad value."""

    def __init__(self, path: str, message: str):
        self.path = path
        super().__init__(f"{path}: {message}" if path else message)


class SimulationError(HybridGraspError):
    """The simulation cannot continue (non-finite or runaway state, singular constraint)."""

    def __init__(self, message: str, *, step: int | None = None, time: float | None = None):
        where = ""
        if step is not None:
            where = f"step {step}" + (f" (t = {time:.6f} s)" if time is not None else "") + ": "
        super().__init__(where + message)
        self.step = step
        self.time = time


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C (SIGINT) during a simulation, with how far it got. A KeyboardInterrupt, not a
    HybridGraspError, so that ``except Exception`` does not swallow it.

    Attributes:
        t: simulated time reached [s] (from the run's start).
        duration: simulated time requested [s].
    """

    def __init__(self, t: float, duration: float):
        self.t = t
        self.duration = duration
        super().__init__(f"interrupted at simulated t = {t:.4f} s of {duration:g} s")


class VisualizationError(HybridGraspError):
    """The meshcat server could not be started or did not answer, or the scene is closed."""


class ContactGeometryWarning(UserWarning):
    """A contact looks mistyped: its normal points away from the object, or its point is off the
    surface of a box object."""


class RankWarning(UserWarning):
    """A rank decision was not clear-cut: a singular value lies close to the threshold."""


class ConditioningWarning(UserWarning):
    """A grasp matrix is ill-conditioned (condition number above
    :data:`hybrid_grasp.closure.CONDITION_WARNING`): torques and forces are amplified by about
    that factor."""


class UnreachableMotionWarning(UserWarning):
    """A desired object motion has a component outside the SAFC, which the hand cannot produce."""


class SearchWarning(UserWarning):
    """A quality measure's search (mu*) stopped at its trial limit: the value it returns is
    attained by a force but not proved to be the least."""


class FrictionFallbackWarning(UserWarning):
    """The internal-force optimiser fell back to the maximum-margin solution (cones violated)."""
