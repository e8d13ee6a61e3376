"""Dynamics of the grasping system in the paper's coordinates: eqs. (12), (13), (29) and (34).

Hand:    M_q q'' + h_q + tau_c = tau,           tau_c = J^T f                     (12)
Object:  M_Or v_O' + h_Or = w_O = G_O f                                           (13)
Constraint (3), differentiated:  J q'' - G_O^T v_O' = -c,  c = J' q' - (G_O^T)' v_O.

The paper writes the admissible accelerations as v_O' = E~_P2^T zeta~'' + E~_P2'^T zeta~' and
q'' = E~_P1^T zeta~'' + E_P11^T zeta^'' + (basis derivatives), and folds the basis-derivative
terms into h~_Or (29) and h~_q (34). Differentiating SVD bases is ill-posed (their signs and
in-subspace rotation are arbitrary), so this module obtains the same terms from the constraint's
own acceleration instead: the *particular* admissible acceleration (q''_p, v'_p), the solution of
J q''_p - G_O^T v'_p = -c with v'_p ⊥ SAFC (v'_p in Im Xi) and q''_p ⊥ ker J. Then every admissible
acceleration is

    v_O' = E~_P2^T zeta~'' + v'_p,      q'' = E~_P1^T zeta~'' + E_P11^T zeta^'' + q''_p,

with zeta~'' = E~_P2 v_O'
(the SAFC component of the object's acceleration: the bases are transported
without rotating within their span, which is what :func:`hybrid_grasp.subspaces.align_basis` does
discretely), and

    h~_Or = h_Or + M_Or v'_p   (29),        h~_q = h_q + M_q q''_p   (34).

c is computed from Pinocchio's classical accelerations of the contact frames at zero joint
acceleration (J' q') and the centripetal acceleration of the object's material points at the
contacts, (G_O^T)' v_O = omega x (omega x (p_C - p_O)) (planar: -omega^2 (p_C - p_O)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .closure import ClosureDecomposition
from .contacts import ContactKinematics, Grasp
from .rigid_object import cross


@dataclass(frozen=True)
class GraspDynamics:
    """Dynamics terms at one state (world-aligned axes; SI units).

    Attributes:
        M_q: (M, M) joint-space inertia [kg m^2].
        h_q: (M,) Coriolis, centrifugal and gravity torques [N m].
        M_Or: (D, D) object inertia about Sigma_O's origin.
        h_Or: (D,) object velocity-product and gravity wrench about Sigma_O [N, N m].
        c: (Ld,) constraint acceleration term J' q' - (G_O^T)' v_O [m/s^2].
        qdd_p: (M,) particular joint acceleration (⊥ ker J) [rad/s^2].
        vdot_p: (D,) particular object acceleration (⊥ SAFC) [m/s^2, rad/s^2].
        h_tilde_q: (M,) h~_q = h_q + M_q qdd_p of eq. (34).
        h_tilde_Or: (D,) h~_Or = h_Or + M_Or vdot_p of eq. (29).
        compatibility_residual: norm of the part of c no admissible acceleration can satisfy
            (round-off for a consistent state; non-zero only for hyperstatic grasps off the
            manifold).
    """

    M_q: np.ndarray
    h_q: np.ndarray
    M_Or: np.ndarray
    h_Or: np.ndarray
    c: np.ndarray
    qdd_p: np.ndarray
    vdot_p: np.ndarray
    h_tilde_q: np.ndarray
    h_tilde_Or: np.ndarray
    compatibility_residual: float


def object_point_centripetal(kin: ContactKinematics, object_pose: pin.SE3, v_O: np.ndarray,
                             d: int) -> np.ndarray:
    """(G_O^T)' v_O (Ld,): centripetal accelerations of the object's material points at the
    contacts."""
    r = kin.points - object_pose.translation
    if d == 2:
        return (-(v_O[2] ** 2) * r[:, :2]).reshape(-1)
    omega = v_O[3:]
    return cross(omega, cross(omega, r)).reshape(-1)


def constraint_acceleration_term(grasp: Grasp, kin: ContactKinematics, q: np.ndarray,
                                 v: np.ndarray, object_pose: pin.SE3,
                                 v_O: np.ndarray) -> np.ndarray:
    """c = J' q' - (G_O^T)' v_O (Ld,) [m/s^2], so that J q'' - G_O^T v_O' = -c on the constraint."""
    return grasp.Jdot_qdot(q, v) - object_point_centripetal(kin, object_pose, v_O, grasp.d)


def particular_acceleration(dec: ClosureDecomposition,
                            c: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The admissible acceleration (qdd_p, vdot_p) with vdot_p in Im Xi and qdd_p ⊥ ker J.

    Solves J qdd_p - G_O^T vdot_p = -c. Writing vdot_p = Xi y, solvability in Im J requires
    N^T (G_O^T vdot_p - c) = 0 with N a basis of ker J^T, i.e. (G_O N)^T vdot_p = N^T c, whose
    solution in Im Xi = Im (G_O N) is vdot_p = (N (G_O N)^+)^T c (the decomposition's
    ``passive_force_map``, with its rank decision); then qdd_p = J^+ (G_O^T vdot_p - c).

    Returns:
        qdd_p (M,) [rad/s^2], vdot_p (D,) [m/s^2, rad/s^2], and the residual of the solvability
        condition [m/s^2] (round-off on the constraint manifold).
    """
    N = dec.ker_J_T
    vdot_p = dec.passive_force_map.T @ c
    residual = float(np.linalg.norm(N.T @ (dec.G_O.T @ vdot_p - c))) if N.size else 0.0
    qdd_p = dec.J_T_pinv.T @ (dec.G_O.T @ vdot_p - c)
    return qdd_p, vdot_p, residual


def grasp_dynamics(grasp: Grasp, kin: ContactKinematics, dec: ClosureDecomposition, q: np.ndarray,
                   v: np.ndarray, object_pose: pin.SE3, v_O: np.ndarray) -> GraspDynamics:
    """All dynamics terms of the hand and the object at one state.

    Args:
        grasp: the grasp (its hand model supplies M_q and h_q, its object M_Or and h_Or).
        kin: the contact layer at (q, object_pose).
        dec: the decomposition of (kin.J, kin.G_O).
        q: (nq,) hand configuration; v: (M,) joint velocities [rad/s].
        object_pose: world placement of Sigma_O; v_O: (D,) its twist, world-aligned.
    """
    hand, obj, mode = grasp.hand, grasp.object, grasp.mode
    M_q = hand.mass_matrix(q)
    h_q = hand.nonlinear_effects(q, v)
    M_Or = obj.M_Or(object_pose, mode)
    h_Or = obj.h_Or(object_pose, v_O, hand.gravity, mode)
    c = constraint_acceleration_term(grasp, kin, q, v, object_pose, v_O)
    qdd_p, vdot_p, residual = particular_acceleration(dec, c)
    return GraspDynamics(
        M_q=M_q,
        h_q=h_q,
        M_Or=M_Or,
        h_Or=h_Or,
        c=c,
        qdd_p=qdd_p,
        vdot_p=vdot_p,
        h_tilde_q=h_q + M_q @ qdd_p,
        h_tilde_Or=h_Or + M_Or @ vdot_p,
        compatibility_residual=residual,
    )
