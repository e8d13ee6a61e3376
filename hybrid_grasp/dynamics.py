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

c is read from the grasp's state (:class:`~hybrid_grasp.grasp.GraspState`): Pinocchio's classical
accelerations of the contact frames at zero joint acceleration (J' q') minus the centripetal
acceleration of the object's material points at the contacts, (G_O^T)' v_O =
omega x (omega x (p_C - p_O)) (planar: -omega^2 (p_C - p_O)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .closure import ClosureDecomposition
from .grasp import GraspState


@dataclass(frozen=True)
class ReducedDynamics:
    """The velocity-product terms of the decomposed dynamics at one state (world-aligned axes).

    Attributes:
        qdd_p: (M,) particular joint acceleration (⊥ ker J) [rad/s^2].
        vdot_p: (D,) particular object acceleration (⊥ SAFC) [m/s^2, rad/s^2].
        h_tilde_q: (M,) h~_q = h_q + M_q qdd_p of eq. (34) [N m].
        h_tilde_Or: (D,) h~_Or = h_Or + M_Or vdot_p of eq. (29) [N, N m].
        compatibility_residual: norm of the part of c no admissible acceleration can satisfy
            [m/s^2] (round-off for a consistent state; non-zero only for hyperstatic grasps off
            the manifold).
    """

    qdd_p: np.ndarray
    vdot_p: np.ndarray
    h_tilde_q: np.ndarray
    h_tilde_Or: np.ndarray
    compatibility_residual: float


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
    rhs = dec.G_O.T @ vdot_p - c
    residual = math.sqrt(float(np.sum((N.T @ rhs) ** 2))) if N.size else 0.0
    qdd_p = dec.J_T_pinv.T @ rhs
    return qdd_p, vdot_p, residual


def reduced_dynamics(state: GraspState, dec: ClosureDecomposition) -> ReducedDynamics:
    """h~_q (34) and h~_Or (29) at a state with velocities, from its constraint term c.

    Args:
        state: a :class:`~hybrid_grasp.grasp.GraspState` updated with velocities.
        dec: the decomposition of (state.J, state.G_O).
    """
    qdd_p, vdot_p, residual = particular_acceleration(dec, state.c)
    return ReducedDynamics(
        qdd_p=qdd_p,
        vdot_p=vdot_p,
        h_tilde_q=state.h_q + state.M_q @ qdd_p,
        h_tilde_Or=state.h_Or + state.M_Or @ vdot_p,
        compatibility_residual=residual,
    )
