"""The control step in compiled code (``hybrid_grasp._core``, C++ and nanobind).

A :class:`CompiledControlStep` runs one step of the hybrid closure controller in the core: the
grasp's state (Pinocchio's passes on the grasp's one model, J, G_O, the contact frames, M_q, h_q,
M_Or, h_Or, c), its closure decomposition, the reduced dynamics (29) and (34), the bases aligned to
the previous step's, the law (36) with the servos (45) and (46), the force maps and the
internal-force design (51) on friction pyramids with a persistent ProxQP, tried first on the
previous active set. These are the operations of the readable reference
(:class:`~hybrid_grasp.controller.HybridClosureController` with ``backend="python"``), in the same
order, so that both agree to round-off; the sources are ``cpp/grasp_state.cpp``,
``cpp/control_step.cpp`` and ``cpp/qp_solver.cpp``.

The core has the design of the default optimiser's kind: pyramids, ProxQP, the ``"force"`` or
``"torque"`` criterion (:func:`supports`). When it finds no design (the QP not solved, or b = 0
with a contact outside its cone), the reference optimiser takes over for that step, from the
core's force map, with its own fallbacks, warnings and errors.

A step's record holds read-only views of the core's arrays; the full
:class:`~hybrid_grasp.grasp.GraspState`, :class:`~hybrid_grasp.closure.ClosureDecomposition` and
:class:`~hybrid_grasp.dynamics.ReducedDynamics` are built from them only when asked for
(:class:`StateParts`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from . import _core, qp
from .closure import ClosureDecomposition
from .dynamics import ReducedDynamics
from .exceptions import ShapeError, SolverError
from .grasp import Grasp, GraspState
from .internal_forces import (
    CRITERION_REGULARISATION,
    FEASIBILITY_TOL,
    InternalForceMap,
    InternalForceSettings,
    InternalForceSolution,
)

_NO_TORQUE = np.zeros(0)


def supports(settings: InternalForceSettings) -> bool:
    """Whether the core has this design: friction pyramids solved by ProxQP with the ``"force"``
    or ``"torque"`` criterion (the default optimiser's kind)."""
    return (settings.cones == "pyramid" and settings.qp_solver == "proxqp"
            and settings.criterion in ("force", "torque"))


def grasp_model(grasp: Grasp) -> _core.GraspModel:
    """The grasp's model in the core (its one Pinocchio model, passed once as text)."""
    obj = grasp.object
    return _core.GraspModel(
        grasp.model.saveToString(), grasp.M, grasp.mode == "planar", list(grasp.frame_ids),
        np.asarray(grasp.normals_local), np.asarray(grasp.tangents_local).reshape(-1, 3),
        [bool(x) for x in grasp.normal_on_object], float(obj.mass), np.asarray(obj.com, float),
        np.asarray(obj.inertia, float), np.asarray(grasp.hand.gravity, float))


class CompiledControlStep:
    """The controller's step in the core, for one grasp, controller settings and design settings.

    Args:
        grasp: the grasp (its core model is built once, here).
        model: the grasp's core model (:func:`grasp_model`), shared between kernels.
        settings: the controller's :class:`~hybrid_grasp.controller.ControllerSettings`.
        gains: (K_P (a~, a~), K_V (a~, a~), K_I (b, b)), sized.
        external_wrench: (D,) [N, N m].
        design: the optimiser's :class:`~hybrid_grasp.internal_forces.InternalForceSettings`
            (:func:`supports` must hold).
    """

    def __init__(self, grasp: Grasp, model: _core.GraspModel, settings, gains, external_wrench,
                 design: InternalForceSettings):
        K_P, K_V, K_I = gains
        self.grasp = grasp
        self.design = design
        control = _filled(
            _core.ControlSettings(), K_P=K_P, K_V=K_V, K_I=K_I, period=settings.period,
            lambda_ext=settings.lambda_choice == "ext", least_norm=settings.least_norm,
            rtol=settings.rtol, external_wrench=np.asarray(external_wrench, float),
            posture_stiffness=settings.posture_stiffness,
            posture_damping=settings.posture_damping, q0=grasp.q0)
        design_settings = _filled(
            _core.DesignSettings(), torque_criterion=design.criterion == "torque",
            safety=design.safety, min_normal_force=design.min_normal_force,
            facets=design.facets, mu=np.asarray(grasp.mu, float),
            regularisation=CRITERION_REGULARISATION, feasibility_tol=FEASIBILITY_TOL,
            eps_abs=qp.EPS_ABS, max_iter=qp.MAX_ITER, max_iter_in=qp.MAX_ITER_IN,
            qp_feasibility_tol=qp.FEASIBILITY_TOL)
        self._kernel = _core.ControlKernel(model, control, design_settings)
        self.finish = self._kernel.finish
        self.rollback = self._kernel.rollback
        # The packed results' slices, by the packed vector's size: M, a~, b, Ld and L are fixed
        # for a kernel (a step of other a~ or b ends in dimension_change), so the size tells
        # whether the core designed f~_d and how long d_zeta_d (dim ker J) is.
        self._slices: dict[int, dict[str, slice]] = {}

    def results(self, record) -> dict[str, np.ndarray]:
        """A finished step's results (tau, u_p, u_I, f_tilde_d, f_tilde_measured, f_predicted,
        zeta, zeta_d, zeta_dot, zeta_dot_d, d_zeta_d, outside_safc and, when the core designed
        f~_d, f_tilde_design, f_design, margins, design_margins) as read-only views of its one
        packed vector."""
        packed = record.packed
        slices = self._slices.get(packed.size)
        if slices is None:
            slices, start = {}, 0
            for name, size in record.layout():
                slices[name] = slice(start, start + size)
                start += size
            self._slices[packed.size] = slices
        return {name: packed[where] for name, where in slices.items()}

    def step(self, q: np.ndarray, v: np.ndarray, pose: np.ndarray, v_O: np.ndarray,
             desired, f_measured: np.ndarray, internal_torque: np.ndarray | None):
        """One step at hand q (nq_hand,), q' (M,), the pose of Sigma_O (4, 4) and its twist
        (D,) (as :meth:`~hybrid_grasp.grasp.Grasp.checked_state` returns them), with
        ``desired`` the motion's sample at the instant, f_measured (Ld,) and
        ``internal_torque`` Lambda f~_d (M,) offline, or ``None``. Returns the core's record,
        its ``outcome`` one of ``"done"``, ``"design_needed"`` (call :meth:`finish` with f~_d),
        ``"dimension_change"``, ``"hyperstatic"``, ``"inconsistent"``."""
        try:
            return self._kernel.step(q, v, pose, v_O, desired.pose.homogeneous,
                                     desired.twist, desired.acceleration, f_measured,
                                     _NO_TORQUE if internal_torque is None else internal_torque)
        except (TypeError, ValueError) as exc:  # the core's size checks, or a desired motion's
            raise ShapeError(f"the compiled control step: {exc}") from exc  # non-array sample
        except RuntimeError as exc:  # ProxQP's own errors
            raise SolverError(f"the compiled control step: {exc}") from exc


def _filled(settings, **fields):
    """The core's settings struct with these fields set (every field, by name)."""
    for name, value in fields.items():
        setattr(settings, name, value)
    return settings


def planned_force_map(record) -> InternalForceMap:
    """The force map f = f0 + F f~ the record's design plans with (for the law's required wrench
    minus the expected external one)."""
    return InternalForceMap(record.planned_f0, record.planned_F, record.planned_tau_c0,
                            record.Lambda)


@dataclass(frozen=True)
class ContactFrames:
    """The contact frames of a step, what the optimiser reads of a state.

    Attributes:
        normals: (L, 3) inward unit normals, world axes.
        tangents: (L, d - 1, 3) unit tangents, world axes.
    """

    normals: np.ndarray
    tangents: np.ndarray

    @classmethod
    def of(cls, record, grasp: Grasp) -> ContactFrames:
        """The frames of a core record."""
        return cls(record.normals, record.tangents.reshape(grasp.L, grasp.d - 1, 3))


def design_solution(record, results: dict[str, np.ndarray],
                    criterion: str) -> InternalForceSolution:
    """The core's design of a step (its record and :meth:`CompiledControlStep.results`) as the
    optimiser's solution."""
    solution = qp.QPSolution(results["f_tilde_design"], *record.qp) if record.has_qp else None
    return InternalForceSolution(f_tilde=results["f_tilde_design"], f=results["f_design"],
                                 margins=results["margins"],
                                 design_margins=results["design_margins"], criterion=criterion,
                                 fallback=False, solution=solution)


class StateParts:
    """The parts of a compiled step's :class:`~hybrid_grasp.controller.ControlState`, built from
    its record when asked for (``parts(name)``): the grasp state, the decomposition, the reduced
    dynamics and the orthogonality residual, at the state the step was taken at (q (nq_hand,),
    v (M,), object_pose, v_O (D,))."""

    def __init__(self, record, grasp: Grasp, rtol: float, q: np.ndarray, v: np.ndarray,
                 object_pose: pin.SE3, v_O: np.ndarray):
        self._record, self._grasp, self._rtol = record, grasp, rtol
        self._state = (q, v, object_pose, v_O)

    def __call__(self, name: str):
        return getattr(self, "_" + name)()

    def _grasp_state(self) -> GraspState:
        record, grasp = self._record, self._grasp
        q, v, object_pose, v_O = self._state
        R, p = object_pose.rotation, object_pose.translation
        object_points = grasp.points_in_object @ R.T + p
        tangents = record.tangents.reshape(grasp.L, grasp.d - 1, 3)
        for a in (object_points, tangents, q, v, v_O):
            a.setflags(write=False)
        return GraspState(q=q, v=v, object_pose=object_pose.copy(), object_twist=v_O,
                          J=record.J, G_O=record.G_O, points=record.points,
                          object_points=object_points, normals=record.normals,
                          tangents=tangents, Jdot_qdot=record.Jdot_qdot, c=record.c,
                          M_q=record.M_q, h_q=record.h_q, M_Or=record.M_Or, h_Or=record.h_Or)

    def _dec(self) -> ClosureDecomposition:
        record = self._record
        return ClosureDecomposition.from_core(record.J, record.G_O, self._rtol, record.canonical,
                                              record.decomposition())

    def _dyn(self) -> ReducedDynamics:
        record = self._record
        return ReducedDynamics(record.qdd_p, record.vdot_p, record.h_tilde_q, record.h_tilde_Or,
                               record.compatibility_residual)

    def _orthogonality_residual(self) -> float:
        return self._record.orthogonality_residual

    def _J(self) -> np.ndarray:
        return self._record.J
