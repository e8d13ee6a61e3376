"""Time stepping on the configuration manifold: commutator-free RK4 and semi-implicit Euler.

Both advance (q, v) by h under a held torque, given the acceleration function a(q, v) and the
acceleration a1 = a(q, v) at the start of the step (the projection of the previous step made it).

* ``"rk4"``: classical RK4 in its commutator-free Lie-group form (CF4, Celledoni, Marthinsen and
  Owren 2003) with ``pin.integrate`` (q (+) u = q exp(u)). The object's joint is a Lie group
  (SE(2) / SE(3), body-frame velocity) on which the naive update q (+) h (v1 + 2 v2 + 2 v3 + v4)/6
  is only second order; CF4 composes two exponentials instead,

      q2 = q (+) h/2 v1,   q3 = q (+) h/2 v2,   q4 = q2 (+) h (v3 - v1/2),
      q+ = (q (+) h (v1/4 + v2/6 + v3/6 - v4/12)) (+) h (-v1/12 + v2/6 + v3/6 + v4/4),

  with the usual RK4 stage velocities v_i and v+ = v + h (a1 + 2 a2 + 2 a3 + a4) / 6. For the
  hand's revolute and prismatic joints (a vector space) it is exactly classical RK4; on the
  object's joint it is fourth order (checked against a converged reference in the tests).
* ``"euler"``: semi-implicit Euler, v+ = v + h a(q, v), q+ = q (+) h v+.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

INTEGRATORS = ("rk4", "euler")

Acceleration = Callable[[np.ndarray, np.ndarray], np.ndarray]


def rk4_step(model: pin.Model, accel: Acceleration, q: np.ndarray, v: np.ndarray,
             a1: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """One commutator-free RK4 step (CF4, see the module docstring); a1 = accel(q, v).

    The CF4 increments, rewritten with v2 = v + h/2 a1, v3 = v + h/2 a2, v4 = v + h a3:
    q4 = q2 (+) (h/2 v + h^2/2 a2); first = c - h^2/12 a3, second = c + h^2/4 a3 with
    c = h/2 v + h^2/12 (a1 + a2).
    """
    integrate = pin.integrate
    hh, h2_12 = 0.5 * h, h * h / 12.0
    half_step = hh * v
    q2 = integrate(model, q, half_step)
    a2 = accel(q2, v + hh * a1)
    a3 = accel(integrate(model, q, hh * (v + hh * a1)), v + hh * a2)
    a4 = accel(integrate(model, q2, half_step + 0.5 * h * h * a2), v + h * a3)
    c = half_step + h2_12 * (a1 + a2)
    q_next = integrate(model, integrate(model, q, c - h2_12 * a3), c + 0.25 * h * h * a3)
    return q_next, v + (h / 6.0) * (a1 + a4) + (h / 3.0) * (a2 + a3)


def euler_step(model: pin.Model, accel: Acceleration, q: np.ndarray, v: np.ndarray,
               a1: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """One semi-implicit Euler step; a1 = accel(q, v)."""
    v_next = v + h * a1
    return pin.integrate(model, q, h * v_next), v_next


STEPPERS = {"rk4": rk4_step, "euler": euler_step}
