"""The bilateral contacts' dynamics in compiled code (``hybrid_grasp._core``, C++ and nanobind).

:class:`CompiledBilateralDynamics` has the interface of the reference
:class:`~hybrid_grasp.simulation.bilateral_dynamics.BilateralDynamics` and performs the same
operations in the same order: Pinocchio's ``constraintDynamics`` through its C++ API on the same
model (passed once, as the text of ``pin.Model.saveToString``), the commutator-free RK4 or
semi-implicit Euler step of :mod:`~hybrid_grasp.simulation.integrators`, and the mass-metric
projection. What it saves is the Python around them: a simulator step is one call into the core
(``advance``: the integrator's ``constraintDynamics`` calls, the bound check and the projection
inside), with numpy arrays across the boundary. The sources are ``cpp/bilateral_dynamics.cpp`` and
``cpp/module.cpp``, built by ``pip install`` (scikit-build-core) against the ``pin`` wheel's
headers and libraries.
"""

from __future__ import annotations

import numpy as np

from .. import _core
from ..exceptions import SimulationError
from ..grasp import Grasp
from .bilateral_dynamics import (
    PROXIMAL_ACCURACY,
    RANGE_RTOL,
    constraint_frames,
    is_hyperstatic,
    proximal_settings,
)
from .state import RUNAWAY_SPEED


class CompiledBilateralDynamics:
    """The bilateral dynamics of a grasp in the compiled core (see the module docstring).

    Args:
        grasp: the grasp.
        proximal_mu: damping of Pinocchio's proximal constraint solver; ``None``: the
            reference's default.
        max_iterations: cap on its proximal iterations; ``None``: the reference's default.
        integrator: ``"rk4"`` or ``"euler"``, for :meth:`step`.

    Attributes:
        hyperstatic: whether the constraint rows are dependent: the multipliers read are then
            the least-norm ones.
    """

    def __init__(self, grasp: Grasp, proximal_mu: float | None, max_iterations: int | None,
                 integrator: str):
        joints1, placements1, joint2, placements2 = constraint_frames(grasp)
        self.L = grasp.L
        self.hyperstatic = is_hyperstatic(grasp)
        self.proximal_mu, self.max_iterations = proximal_settings(self.hyperstatic, proximal_mu,
                                                                  max_iterations)
        self._core = _core.BilateralDynamics(
            grasp.model.saveToString(), joints1, list(placements1), joint2, list(placements2),
            grasp.mode == "planar", PROXIMAL_ACCURACY, self.proximal_mu, self.max_iterations,
            integrator, RUNAWAY_SPEED, self.hyperstatic, RANGE_RTOL)
        # the methods of the reference, bound straight to the core's
        self.accelerations = self._core.accelerations
        self.step = self._core.step
        self.project = self._core.project
        self.hold = self._core.hold
        self.advance = self._core.advance

    @property
    def lambda_c(self) -> np.ndarray:
        """(3L,) the multipliers of the latest accelerations, in the constraint frames [N]."""
        return self._core.lambda_c()

    @property
    def latest_lambda(self) -> np.ndarray:
        """(3L,) lambda at the latest state held or reached [N]."""
        lam = self._core.latest_lambda
        if lam.size == 0:  # (the core's answer before any hold)
            raise SimulationError("no state held yet: hold(q, v, tau) starts a run")
        return lam

    def set_friction(self, normals_c: np.ndarray, tangents_c: np.ndarray, mu: np.ndarray,
                     grasp: Grasp) -> None:
        """The friction model of :meth:`friction_margins`: normals_c (L, 3) and tangents_c
        (L, d - 1, 3) in the constraint frames at q0, mu (L,), and the grasp's object-fixed
        normals and tangents (in Sigma_O's axes)."""
        d = grasp.d
        self._core.set_friction(d, normals_c, tangents_c.reshape(-1, 3),
                                [bool(x) for x in grasp.normal_on_object],
                                np.asarray(grasp.normals_local),
                                np.asarray(grasp.tangents_local).reshape(-1, 3), mu)

    def friction_margins(self) -> np.ndarray:
        """Exact margins mu f_n - |f_t| (L,) [N] of the latest lambda (see
        :meth:`~hybrid_grasp.simulation.bilateral.BilateralContacts.friction_margins`, the
        reference)."""
        return self._core.friction_margins()

    def constraint_rotations(self) -> np.ndarray:
        """(L, 3, 3) the constraint frames' world rotations at the latest accelerations."""
        return self._core.constraint_rotations().reshape(self.L, 3, 3)

    def object_rotation(self) -> np.ndarray:
        """(3, 3) the object joint's world rotation at the latest accelerations."""
        return self._core.object_rotation()
