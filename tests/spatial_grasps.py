"""Reference dynamics for the tests of dynamics, internal forces and control.

The grasps come from the package's registry (:func:`hybrid_grasp.problems.load_problem`):
``"paper"`` is the scenario of the paper's Sec. VIII (planar, two fingers, three contacts, a~ = 1,
p = 2); ``"allegro-hybrid"`` puts contacts on two proximal phalanges of the Allegro hand (each moved
by two joints) and two fingertips, so ker J^T != 0 and the grasp has passive directions (a~ = 4,
p = 2, b = 4, b' = 6, dim ker J = 6); ``"allegro-active"`` uses three fingertips (a~ = 6, p = 0).
Both Allegro grasps are redundant (ker J != 0) and not hyperstatic; their box has its frame Sigma_O
rotated and offset from its centre of gravity.

What lives here is the **reference dynamics, written independently of the package's algebra.** The
hand's M_q and h_q come straight from ``pinocchio.crba`` / ``pinocchio.nonLinearEffects`` on the
hand's own model; the object's M_Or and h_Or from Newton-Euler equations about G moved to Sigma_O's
origin; the constraint term c from Pinocchio's classical accelerations of the contact points (frames
added here to a copy of the hand's model) at zero joint acceleration minus the centripetal
accelerations of the object's material points. :func:`constrained_dynamics` solves the constrained
forward dynamics (the KKT system)

    M_q q'' + J^T f = tau - h_q,     M_Or v_O' - G_O f = -h_Or,     J q'' - G_O^T v_O' = -c,

with f the forces applied by the fingers on the object (world axes). It is unique when the grasp
is not hyperstatic (A_O = [J, -G_O^T] has full row rank).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from hybrid_grasp import Grasp, RigidObject
from hybrid_grasp.closure import decompose
from hybrid_grasp.inverse_kinematics import solve_hand_configuration
from hybrid_grasp.problems import ALLEGRO_Q0, load_problem


# ---------------------------------------------------------------------- reference dynamics
def _embed(x: np.ndarray, mode: str) -> tuple[np.ndarray, np.ndarray]:
    """(linear, angular) 3-vectors of a twist or acceleration (D,) (planar: z / xy zero)."""
    x = np.asarray(x, float)
    if mode == "planar":
        return np.array([x[0], x[1], 0.0]), np.array([0.0, 0.0, x[2]])
    return x[:3], x[3:]


def object_wrench(obj: RigidObject, pose: pin.SE3, v_O, vdot_O, gravity, mode: str) -> np.ndarray:
    """Wrench w_O (D,) the fingers must apply about Sigma_O for acceleration vdot_O: Newton-Euler.

    About G: F = m (a_G - g), n_G = I_w alpha + omega x I_w omega, with
    a_G = a_O + alpha x r + omega x (omega x r), r = p_G - p_O; moved to Sigma_O: n_O = n_G + r x F.
    """
    r = pose.rotation @ obj.com
    _, omega = _embed(v_O, mode)
    a_O, alpha = _embed(vdot_O, mode)
    I_w = pose.rotation @ obj.inertia @ pose.rotation.T
    a_G = a_O + np.cross(alpha, r) + np.cross(omega, np.cross(omega, r))
    force = obj.mass * (a_G - np.asarray(gravity, float))
    moment = I_w @ alpha + np.cross(omega, I_w @ omega) + np.cross(r, force)
    if mode == "planar":
        return np.array([force[0], force[1], moment[2]])
    return np.concatenate([force, moment])


def object_inertia_terms(obj: RigidObject, pose: pin.SE3, v_O, gravity, mode: str):
    """(M_Or (D, D), h_Or (D,)) with M_Or v_O' + h_Or = w_O, read off :func:`object_wrench`."""
    D = 3 if mode == "planar" else 6
    h = object_wrench(obj, pose, v_O, np.zeros(D), gravity, mode)
    M = np.column_stack([object_wrench(obj, pose, v_O, e, gravity, mode) - h for e in np.eye(D)])
    return M, h


def hand_inertia_terms(grasp: Grasp, q, v) -> tuple[np.ndarray, np.ndarray]:
    """(M_q (M, M), h_q (M,)) from Pinocchio's CRBA and RNEA on the hand's own model."""
    model = grasp.hand.model
    data = model.createData()
    M = pin.crba(model, data, np.asarray(q, float))
    M = np.triu(M) + np.triu(M, 1).T
    h = pin.nonLinearEffects(model, data, np.asarray(q, float), np.asarray(v, float))
    return M, np.array(h)


def _contact_point_model(grasp: Grasp) -> tuple[pin.Model, list[int]]:
    """A copy of the hand's own model with one frame per contact at its point on the link."""
    hand = grasp.hand
    model = hand.model.copy()
    frame_ids = []
    for i, (link, point) in enumerate(zip(grasp.links, grasp.points_in_link, strict=True)):
        parent = model.frames[hand.link_frame_id(link)]
        placement = parent.placement * pin.SE3(np.eye(3), np.asarray(point, float))
        frame_ids.append(model.addFrame(pin.Frame(f"reference_contact_{i}", parent.parentJoint,
                                                  hand.link_frame_id(link), placement,
                                                  pin.FrameType.OP_FRAME)))
    return model, frame_ids


def constraint_term(grasp: Grasp, q, v, pose: pin.SE3, v_O) -> np.ndarray:
    """c (Ld,): contact points' classical accelerations at q'' = 0 minus omega x (omega x r)."""
    model, frame_ids = _contact_point_model(grasp)
    data = model.createData()
    pin.forwardKinematics(model, data, np.asarray(q, float), np.asarray(v, float),
                          np.zeros(model.nv))
    pin.updateFramePlacements(model, data)
    d = grasp.d
    _, omega = _embed(v_O, grasp.mode)
    out = []
    for frame_id in frame_ids:
        a = pin.getFrameClassicalAcceleration(model, data, frame_id,
                                              pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).linear
        r = data.oMf[frame_id].translation - pose.translation
        out.append((a - np.cross(omega, np.cross(omega, r)))[:d])
    return np.concatenate(out)


@dataclass(frozen=True)
class ConstrainedMotion:
    """Solution of the KKT system: q'' (M,), v_O' (D,) and the contact forces f (Ld,) [N]."""

    qdd: np.ndarray
    vdot_O: np.ndarray
    f: np.ndarray


def constrained_dynamics(grasp: Grasp, q, v, pose: pin.SE3, v_O, tau,
                         least_norm: bool = False) -> ConstrainedMotion:
    """Forward dynamics of hand + object under the no-sliding constraint (module docstring).

    ``least_norm``: solve the KKT system in the least-norm sense (a hyperstatic grasp's is
    singular: its forces are then the least-norm ones, the motion is unique)."""
    kin = grasp.state(q, pose)
    J, G_O = kin.J, kin.G_O
    M_q, h_q = hand_inertia_terms(grasp, q, v)
    M_Or, h_Or = object_inertia_terms(grasp.object, pose, v_O, grasp.hand.gravity, grasp.mode)
    c = constraint_term(grasp, q, v, pose, v_O)
    M, D, Ld = M_q.shape[0], M_Or.shape[0], J.shape[0]
    K = np.zeros((M + D + Ld, M + D + Ld))
    K[:M, :M] = M_q
    K[:M, M + D:] = J.T
    K[M:M + D, M:M + D] = M_Or
    K[M:M + D, M + D:] = -G_O
    K[M + D:, :M] = J
    K[M + D:, M:M + D] = -G_O.T
    rhs = np.concatenate([np.asarray(tau, float) - h_q, -h_Or, -c])
    x = np.linalg.lstsq(K, rhs, rcond=None)[0] if least_norm else np.linalg.solve(K, rhs)
    return ConstrainedMotion(x[:M], x[M:M + D], x[M + D:])


def admissible_velocities(grasp: Grasp, q, pose: pin.SE3, rng: np.random.Generator,
                          scale: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """A random admissible state velocity (v (M,), v_O (D,)) at (q, pose).

    v_O = E~_P2^T zeta~' with a random SAFC velocity zeta~'; v = J^+ G_O^T v_O plus a random
    component in ker J (redundant hands).
    """
    kin = grasp.state(q, pose)
    dec = decompose(kin.J, kin.G_O, warn=False)
    v_O = dec.E_P2_tilde.T @ (scale * rng.normal(size=dec.E_P2_tilde.shape[0]))
    v = np.linalg.pinv(kin.J) @ (kin.G_O.T @ v_O)
    v = v + dec.E_P11.T @ (scale * rng.normal(size=dec.E_P11.shape[0]))
    return v, v_O


#: The grasps of :func:`random_state`.
STATE_KINDS = ("paper", "allegro_hybrid", "allegro_active")


@dataclass(frozen=True)
class GraspStateSample:
    """A grasp and an admissible state of it: q (nq,), v (M,), object pose, v_O (D,)."""

    grasp: Grasp
    q: np.ndarray
    v: np.ndarray
    pose: pin.SE3
    v_O: np.ndarray


def random_state(kind: str, seed: int) -> GraspStateSample:
    """A random admissible state of one of :data:`STATE_KINDS`.

    ``"paper"``: the Sec. VIII grasp with the object rotated by -3..12 deg about Sigma_O and the
    hand following it (:func:`~hybrid_grasp.inverse_kinematics.solve_hand_configuration`).
    ``"allegro_*"``: the Allegro grasp (``load_problem("allegro-hybrid" / "allegro-active")``)
    declared at ALLEGRO_Q0 + U(-0.15, 0.15) rad. Velocities from
    :func:`admissible_velocities` (scale 2 for the paper's grasp, whose only SAFC motion is a
    rotation; 0.5 for the Allegro ones).
    """
    rng = np.random.default_rng(seed)
    if kind == "paper":
        grasp = load_problem("paper")
        angle = np.radians(rng.uniform(-3.0, 12.0))
        pose = pin.SE3(pin.utils.rotate("z", angle), np.zeros(3)) * grasp.object_pose0
        q = solve_hand_configuration(grasp, grasp.q0, pose)
    else:
        q0 = ALLEGRO_Q0 + rng.uniform(-0.15, 0.15, 16)
        grasp = load_problem("allegro-" + kind.removeprefix("allegro_"), q0=q0)
        pose, q = grasp.object_pose0, grasp.q0
    v, v_O = admissible_velocities(grasp, q, pose, rng, scale=2.0 if kind == "paper" else 0.5)
    return GraspStateSample(grasp, q, v, pose, v_O)


def relative_error(actual, expected) -> float:
    """||actual - expected|| / max(||expected||, 1e-300)."""
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    return float(np.linalg.norm(actual - expected) / max(np.linalg.norm(expected), 1e-300))
