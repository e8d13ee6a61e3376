"""Hand configurations that keep the contacts on the object: inverse kinematics of the grasp.

Given an object pose, find the hand configuration q at which every contact point on its link
coincides with the object's material point (the grasp's closure equations, the integral of eq. (3)).
Used to follow a desired motion (offline internal-force design) and to place a hand on an object.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .exceptions import UnreachablePose
from .grasp import Grasp


def solve_hand_configuration(grasp: Grasp, q_guess, object_pose: pin.SE3, *,
                             tol: float = 1e-13, max_iter: int = 50) -> np.ndarray:
    """Hand configuration (nq_hand,) keeping every contact at its object point.

    Gauss-Newton on the stacked separations p_finger(q) - p_object(pose) (Ld,) with the hand
    Jacobian J (least-squares steps, so redundant hands take the least-norm correction), from
    ``q_guess``; each step is taken on the configuration manifold (``pin.integrate``).

    Args:
        grasp: the grasp.
        q_guess: (nq_hand,) the starting configuration (e.g. the previous one along a motion).
        object_pose: the world placement of Sigma_O to follow.
        tol: largest separation accepted [m] (infinity norm).
        max_iter: iterations before giving up.

    Raises:
        UnreachablePose: the separation is still above ``tol`` after ``max_iter`` iterations.
    """
    q = grasp.hand.configuration(q_guess)
    d = grasp.d
    separation = np.inf
    for _ in range(max(1, max_iter)):
        s = grasp.state(q, object_pose)
        residual = (s.points - s.object_points)[:, :d].reshape(-1)
        separation = float(np.linalg.norm(residual, np.inf))
        if separation <= tol:
            return q
        step = np.linalg.lstsq(s.J, -residual, rcond=None)[0]
        q = pin.integrate(grasp.hand.model, q, step)
    raise UnreachablePose(separation, max_iter)
