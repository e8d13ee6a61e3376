"""Tests of hybrid_grasp.dynamics and of the grasp's dynamic state (hybrid_grasp.grasp.GraspState):
M_q, h_q, M_Or, h_Or, the constraint term c, the particular admissible acceleration and h~_q, h~_Or
of eqs. (29) and (34).

References are written in the test helpers (``spatial_grasps.py``) independently of the package:
Pinocchio's CRBA/RNEA for the hand, Newton-Euler about G for the object, Pinocchio's classical
contact accelerations for c, and finite differences along the motion for the velocity products.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hybrid_grasp.closure import decompose
from hybrid_grasp.controller import evaluate_state
from hybrid_grasp.dynamics import particular_acceleration, reduced_dynamics
from hybrid_grasp.problems import load_problem
from tests.spatial_grasps import (
    STATE_KINDS,
    constrained_dynamics,
    constraint_term,
    hand_inertia_terms,
    object_inertia_terms,
    random_state,
    relative_error,
)

SEEDS = (0, 1, 2)
FD_STEP = 1e-6


def _dynamics(sample):
    """The grasp's state with velocities (M_q, h_q, M_Or, h_Or, c), its decomposition and the
    reduced dynamics."""
    state = sample.grasp.state(sample.q, sample.pose, sample.v, sample.v_O)
    dec = decompose(state.J, state.G_O)
    return state, dec, reduced_dynamics(state, dec)


@pytest.mark.parametrize("kind", STATE_KINDS)
@pytest.mark.parametrize("seed", SEEDS)
def test_inertia_terms_match_independent_models(kind, seed):
    sample = random_state(kind, seed)
    dyn, _, _ = _dynamics(sample)
    M_q, h_q = hand_inertia_terms(sample.grasp, sample.q, sample.v)
    M_Or, h_Or = object_inertia_terms(sample.grasp.object, sample.pose, sample.v_O,
                                      sample.grasp.hand.gravity, sample.grasp.mode)
    assert relative_error(dyn.M_q, M_q) < 1e-12
    assert relative_error(dyn.h_q, h_q) < 1e-12
    assert relative_error(dyn.M_Or, M_Or) < 1e-12
    assert relative_error(dyn.h_Or, h_Or) < 1e-12
    np.testing.assert_allclose(dyn.M_Or, dyn.M_Or.T, rtol=0, atol=1e-15 * np.abs(M_Or).max())


@pytest.mark.parametrize("kind", STATE_KINDS)
@pytest.mark.parametrize("seed", SEEDS)
def test_constraint_term_matches_pinocchio_classical_accelerations(kind, seed):
    sample = random_state(kind, seed)
    dyn, _, _ = _dynamics(sample)
    c = constraint_term(sample.grasp, sample.q, sample.v, sample.pose, sample.v_O)
    assert np.linalg.norm(c) > 1e-3  # velocities are not trivial
    assert relative_error(dyn.c, c) < 1e-12


def _rigid_motion(pose: pin.SE3, v_O: np.ndarray, t: float, mode: str) -> pin.SE3:
    """Pose after time t of the motion with constant world-aligned twist v_O."""
    if mode == "planar":
        linear, omega = np.array([v_O[0], v_O[1], 0.0]), np.array([0.0, 0.0, v_O[2]])
    else:
        linear, omega = v_O[:3], v_O[3:]
    return pin.SE3(pin.exp3(omega * t) @ pose.rotation, pose.translation + linear * t)


def _material_point_velocities(grasp, q, pose: pin.SE3, v_O: np.ndarray) -> np.ndarray:
    """G_O^T v_O (Ld,) at the object's material points: v + omega x (p - p_O)."""
    d = grasp.d
    points = grasp.state(q, pose).object_points
    if grasp.mode == "planar":
        linear, omega = np.array([v_O[0], v_O[1], 0.0]), np.array([0.0, 0.0, v_O[2]])
    else:
        linear, omega = v_O[:3], v_O[3:]
    return (linear + np.cross(omega, points - pose.translation))[:, :d].reshape(-1)


@pytest.mark.parametrize("kind", STATE_KINDS)
@pytest.mark.parametrize("seed", SEEDS)
def test_constraint_term_is_the_time_derivative_of_the_constraint(kind, seed):
    """c = J' q' - (G_O^T)' v_O by central differences along q + eps q' and the rigid motion."""
    sample = random_state(kind, seed)
    grasp, q, v, pose, v_O = sample.grasp, sample.q, sample.v, sample.pose, sample.v_O
    model, h = grasp.hand.model, FD_STEP

    def finger_velocity(t):
        return grasp.state(pin.integrate(model, q, t * v), pose).J @ v

    def object_velocity(t):
        moved = _rigid_motion(pose, v_O, t, grasp.mode)
        return _material_point_velocities(grasp, q, moved, v_O)

    Jdot_qdot = (finger_velocity(h) - finger_velocity(-h)) / (2 * h)
    centripetal = (object_velocity(h) - object_velocity(-h)) / (2 * h)
    kin = grasp.state(q, pose, v, v_O)
    np.testing.assert_allclose(kin.Jdot_qdot, Jdot_qdot, rtol=0,
                               atol=1e-6 * np.linalg.norm(Jdot_qdot))
    # c = J' q' - (G_O^T)' v_O: the object points' centripetal term is J' q' - c
    np.testing.assert_allclose(kin.Jdot_qdot - kin.c, centripetal,
                               rtol=0, atol=1e-6 * np.linalg.norm(centripetal))
    c = kin.c
    expected = Jdot_qdot - centripetal
    assert relative_error(c, expected) < 1e-6
    # the material-point and finger-point velocities agree (the state is admissible)
    np.testing.assert_allclose(kin.J @ v, _material_point_velocities(grasp, q, pose, v_O),
                               atol=1e-12)


@pytest.mark.parametrize("kind", STATE_KINDS)
@pytest.mark.parametrize("seed", SEEDS)
def test_particular_acceleration_is_the_passive_part_of_every_admissible_acceleration(kind, seed):
    """At random torques, the KKT acceleration splits into SAFC, ker J and the particular parts.

    (I - E~_P2^T E~_P2) v_O' = vdot_p, q'' - E~_P1^T E~_P2 v_O' - E_P11^T E_P11 q'' = qdd_p, and
    h~_Or = h_Or + M_Or vdot_p, h~_q = h_q + M_q qdd_p with the independent inertia terms.
    """
    sample = random_state(kind, seed)
    grasp = sample.grasp
    state = evaluate_state(grasp, sample.q, sample.v, sample.pose, sample.v_O)
    dyn = state.dyn
    E2, E1, E11 = state.E_P2, state.E_P1, state.E_P11
    rng = np.random.default_rng(100 + seed)
    M_q, h_q = hand_inertia_terms(grasp, sample.q, sample.v)
    M_Or, h_Or = object_inertia_terms(grasp.object, sample.pose, sample.v_O, grasp.hand.gravity,
                                      grasp.mode)
    scale = float(np.abs(h_q).max()) + 1e-3
    for _ in range(2):
        tau = scale * rng.normal(size=grasp.M)
        motion = constrained_dynamics(grasp, sample.q, sample.v, sample.pose, sample.v_O, tau)
        vdot, qdd = motion.vdot_O, motion.qdd
        passive = vdot - E2.T @ (E2 @ vdot)
        joint_rest = qdd - E1.T @ (E2 @ vdot) - E11.T @ (E11 @ qdd)
        # relative to the whole acceleration: vdot_p vanishes for the paper's grasp (it rotates
        # about Sigma_O, whose origin has no centripetal acceleration)
        assert np.linalg.norm(dyn.vdot_p - passive) <= 1e-8 * np.linalg.norm(vdot)
        assert np.linalg.norm(dyn.qdd_p - joint_rest) <= 1e-8 * np.linalg.norm(qdd)
    # the particular acceleration solves the constraint and is orthogonal to SAFC and ker J
    kin = state.grasp_state
    np.testing.assert_allclose(kin.J @ dyn.qdd_p - kin.G_O.T @ dyn.vdot_p, -kin.c,
                               atol=1e-10 * np.linalg.norm(kin.c))
    np.testing.assert_allclose(E2 @ dyn.vdot_p, 0.0, atol=1e-12 * np.linalg.norm(kin.c))
    if E11.size:
        np.testing.assert_allclose(E11 @ dyn.qdd_p, 0.0, atol=1e-12 * np.linalg.norm(dyn.qdd_p))
    assert dyn.compatibility_residual < 1e-10 * np.linalg.norm(kin.c)
    assert relative_error(dyn.h_tilde_Or, h_Or + M_Or @ dyn.vdot_p) < 1e-12
    assert relative_error(dyn.h_tilde_q, h_q + M_q @ dyn.qdd_p) < 1e-12


def _hyperstatic_planar():
    """Two palm contacts (zero rows of J) and one fingertip: ker J^T ∩ ker G_O != 0."""
    points = np.array([[0.0, 0.0], [0.1, 0.05], [0.05, 0.2]])
    G_O = np.hstack([np.array([[1.0, 0.0], [0.0, 1.0], [-p[1], p[0]]]) for p in points])
    J = np.zeros((6, 2))
    J[4:] = [[0.3, -0.1], [0.2, 0.25]]
    return J, G_O


def test_particular_acceleration_reports_incompatible_constraint_terms():
    """Off the manifold of a hyperstatic grasp no acceleration satisfies J q'' - G_O^T v' = -c."""
    J, G_O = _hyperstatic_planar()
    dec = decompose(J, G_O)
    assert dec.classes.hyperstatic
    rng = np.random.default_rng(7)
    consistent = -(J @ rng.normal(size=2) - G_O.T @ rng.normal(size=3))
    qdd_p, vdot_p, residual = particular_acceleration(dec, consistent)
    assert residual < 1e-12
    np.testing.assert_allclose(J @ qdd_p - G_O.T @ vdot_p, -consistent, atol=1e-12)
    # the pair of opposite palm forces along the line between the palm points is orthogonal to
    # every admissible acceleration: a c with that component cannot be satisfied
    line = np.array([0.1, 0.05]) / np.linalg.norm([0.1, 0.05])
    incompatible = consistent + np.concatenate([line, -line, [0.0, 0.0]])
    _, _, residual = particular_acceleration(dec, incompatible)
    assert residual > 0.1


@pytest.mark.parametrize(
    ("mode", "v_O", "r", "expected"),
    [
        ("planar", [0.3, -0.2, 2.0], [0.1, 0.2, 0.0], [-0.4, -0.8]),  # -omega^2 r
        ("spatial", [0.0, 0.0, 0.0, 0.0, 0.0, 3.0], [0.1, 0.0, 0.5], [-0.9, 0.0, 0.0]),
        ("spatial", [1.0, 2.0, 3.0, 1.0, 0.0, 0.0], [0.0, 0.2, 0.0], [0.0, -0.2, 0.0]),
    ],
)
def test_object_point_centripetal_known_values(mode, v_O, r, expected):
    """(G_O^T)' v_O = J' q' - c of the grasp's state, for a contact at r = p_C - p_O (the one
    contact of the single-joint problem, with Sigma_O placed at p_C - r)."""
    grasp = load_problem("single-joint", mode=mode)
    p_C = grasp.initial_state().points[0]
    pose = pin.SE3(np.eye(3), p_C - np.array(r, float))
    state = grasp.state(grasp.q0, pose, np.zeros(grasp.M), np.array(v_O, float))
    np.testing.assert_allclose(state.Jdot_qdot - state.c, expected, atol=1e-15)
