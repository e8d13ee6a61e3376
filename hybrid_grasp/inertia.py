"""Physical checks of masses and rotational inertias, and the inertia of uniform shapes.

Pinocchio accepts physically impossible bodies (negative mass, a non-positive-definite inertia);
:func:`check_inertia` is the one place that decides what is physical, for the hand's links and for
the object.
"""

from __future__ import annotations

import numpy as np

from .exceptions import ModelError


def check_inertia(
    name: str, mass: float, inertia: np.ndarray, *, allow_massless: bool = False,
    strict: bool = True,
) -> None:
    """Raise ModelError unless mass > 0 [kg] and the 3x3 rotational inertia [kg m^2] is physical.

    Physical means symmetric, positive definite, and its principal moments satisfying the triangle
    inequality (each at most the sum of the other two). With ``strict=False`` only the mass and the
    symmetry are checked: for a URDF link that Pinocchio may merge with the links fixed to it, whose
    merged body is checked strictly (example-robot-data's Allegro ``link_3.0`` violates the
    triangle inequality and finger_edu's ``finger_lower_link`` has a zero moment; their merged
    bodies do not).

    Args:
        name: the body's name for the message (a link, ``"object"``).
        mass: [kg].
        inertia: (3, 3) about the centre of mass [kg m^2].
        allow_massless: accept mass = 0 with a zero inertia (a URDF frame link).
        strict: also check positive definiteness and the triangle inequality.
    """
    if not np.isfinite(mass) or not np.all(np.isfinite(inertia)):
        raise ModelError(f"link {name!r}: mass or inertia is not finite", element=name)
    if mass <= 0.0:
        if allow_massless and mass == 0.0 and not np.any(inertia):
            return
        raise ModelError(f"link {name!r}: mass must be > 0 kg, got {mass}", element=name)
    if not np.allclose(inertia, inertia.T, rtol=0.0, atol=1e-12 * max(1.0, np.abs(inertia).max())):
        raise ModelError(f"link {name!r}: inertia is not symmetric:\n{inertia}", element=name)
    if not strict:
        return
    moments = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))
    if moments[0] <= 0.0:
        raise ModelError(
            f"link {name!r}: inertia is not positive definite (principal moments "
            f"{np.array2string(moments, precision=4)} kg m^2)",
            element=name,
        )
    slack = 1e-9 * moments[-1]
    if moments[2] > moments[0] + moments[1] + slack:
        raise ModelError(
            f"link {name!r}: principal moments {np.array2string(moments, precision=4)} kg m^2 "
            "violate the triangle inequality (I3 <= I1 + I2)",
            element=name,
        )


def box_inertia(mass: float, size: np.ndarray) -> np.ndarray:
    """Rotational inertia (3, 3) [kg m^2] of a uniform box of sides ``size`` (3,) [m] about its
    centre; a zero third side is a thin plate in the x-y plane."""
    a, b, c = np.asarray(size, float)
    return mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
