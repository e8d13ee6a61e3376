"""Tests of hybrid_grasp.controller: the law (36) with the servos (45)-(46).

The central test checks the decoupling (43)-(44) independently of the controller's algebra: the
torque of one control step is applied to the constrained forward dynamics written in the test
helpers (Pinocchio's M_q, h_q; Newton-Euler for the object; Pinocchio's contact accelerations), and
the resulting SAFC acceleration, internal force and redundant-motion acceleration must equal u_p,
u_I and d_zeta_d.
"""

from __future__ import annotations

import warnings
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from hybrid_grasp import load_scenario
from hybrid_grasp.controller import (
    HybridClosureController,
    evaluate_state,
)
from hybrid_grasp.exceptions import (
    ConfigurationError,
    FrictionFallbackWarning,
    UnreachableMotionWarning,
)
from hybrid_grasp.internal_forces import InternalForceOptimizer
from hybrid_grasp.inverse_kinematics import solve_hand_configuration
from hybrid_grasp.problems import load_problem
from hybrid_grasp.spatial import pose_error
from hybrid_grasp.subspaces import projector
from hybrid_grasp.trajectory import (
    DesiredMotion,
    DesiredState,
    MotionSettings,
)
from hybrid_grasp.validation import gain_matrix
from tests.spatial_grasps import (
    STATE_KINDS,
    constrained_dynamics,
    random_state,
    relative_error,
)

LAMBDAS = ("ext", "paper")


def _paper_setup(settings: MotionSettings | None = None):
    """The paper's grasp (registry) and a desired motion (default: the scenario's, Sec. VIII)."""
    grasp = load_problem("paper")
    motion = DesiredMotion(grasp.object.pose, settings or load_scenario("paper-sec8").motion,
                           grasp.mode)
    return grasp, motion


def _motion_for(sample, kind):
    if kind == "paper":
        return DesiredMotion(sample.grasp.object.pose, load_scenario("paper-sec8").motion,
                             "planar")
    return DesiredMotion(sample.grasp.object.pose, MotionSettings(), sample.grasp.mode)


# ---------------------------------------------------------------------- decoupling (43)-(44)
@pytest.mark.parametrize("kind", STATE_KINDS)
@pytest.mark.parametrize("lambda_choice", LAMBDAS)
@pytest.mark.parametrize("seed", (0, 1, 2))
def test_closed_loop_decouples(kind, lambda_choice, seed):
    """zeta~'' = E~_P2 v_O' = u_p, f~ = Lambda^T J^T f = u_I, E_P11 q'' = d_zeta_d (rel. 1e-8)."""
    sample = random_state(kind, seed)
    grasp = sample.grasp
    controller = HybridClosureController(
        grasp, _motion_for(sample, kind), lambda_choice=lambda_choice,
        optimizer=InternalForceOptimizer(fallback=True), posture_stiffness=20.0,
        posture_damping=2.0)
    rng = np.random.default_rng(10 + seed)
    t = float(rng.uniform(0.0, 1.0))
    q = sample.q
    if kind != "paper":  # move the fingers within ker J so that the posture task is active
        kin = grasp.state(q, sample.pose)
        null = np.linalg.svd(kin.J)[2][np.linalg.matrix_rank(kin.J):]
        q = pin.integrate(grasp.hand.model, q, 0.05 * null.T @ rng.normal(size=null.shape[0]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FrictionFallbackWarning)
        step = controller.step(t, q, sample.v, sample.pose, sample.v_O, rng.normal(size=grasp.Ld))
    motion = constrained_dynamics(grasp, q, sample.v, sample.pose, sample.v_O, step.tau)
    E2, Lam, E11 = step.state.E_P2, step.state.Lambda, step.state.E_P11
    J = grasp.state(q, sample.pose).J
    assert relative_error(E2 @ motion.vdot_O, step.u_p) < 1e-8
    assert relative_error(Lam.T @ (J.T @ motion.f), step.u_I) < 1e-8
    assert np.linalg.norm(step.u_p) > 1e-2 and np.linalg.norm(step.u_I) > 1e-2
    assert Lam.shape[1] == (step.state.dec.Lambda_ext if lambda_choice == "ext"
                            else step.state.dec.Lambda).shape[1]
    if E11.size:
        assert np.linalg.norm(step.d_zeta_d) > 1e-3
        assert relative_error(E11 @ motion.qdd, step.d_zeta_d) < 1e-8
    else:
        assert step.d_zeta_d.shape == (0,)


def test_servo_outputs_follow_eq_45():
    """u_p = zeta~_d'' + K_V (zeta~_d' - zeta~') + K_P (zeta~_d - zeta~); e_p from pose_error."""
    grasp, motion = _paper_setup()
    sample = random_state("paper", 4)
    controller = HybridClosureController(grasp, motion, K_P=400.0, K_V=[30.0], K_I=50.0)
    t = 0.37
    step = controller.step(t, sample.q, sample.v, sample.pose, sample.v_O, np.zeros(grasp.Ld))
    desired = motion.at(t)
    E2 = step.state.E_P2
    e_p = E2 @ pose_error(desired.pose, sample.pose, "planar")
    np.testing.assert_allclose(step.zeta_d - step.zeta, e_p, atol=1e-15)
    np.testing.assert_allclose(step.zeta_dot, E2 @ sample.v_O, atol=1e-15)
    expected = (E2 @ desired.acceleration + 30.0 * (E2 @ desired.twist - E2 @ sample.v_O)
                + 400.0 * e_p)
    np.testing.assert_allclose(step.u_p, expected, rtol=1e-14)
    assert abs(e_p[0]) > 1e-3


# ---------------------------------------------------------------------- gains
@pytest.mark.parametrize(
    ("value", "n", "expected"),
    [
        (3.0, 2, [[3.0, 0.0], [0.0, 3.0]]),
        ([1.0, 2.0], 2, [[1.0, 0.0], [0.0, 2.0]]),
        ([[1.0, 0.5], [0.5, 2.0]], 2, [[1.0, 0.5], [0.5, 2.0]]),
        (np.float64(7.0), 1, [[7.0]]),
    ],
)
def test_gain_matrix_forms(value, n, expected):
    np.testing.assert_array_equal(gain_matrix(value, n, "K"), expected)


@pytest.mark.parametrize("value", [[1.0, 2.0, 3.0], [[1.0, 0.0, 0.0]], np.ones((3, 3)), np.ones(4)])
def test_gain_matrix_rejects_wrong_sizes(value):
    with pytest.raises(ConfigurationError, match="K_X"):
        gain_matrix(value, 2, "K_X")


@pytest.mark.parametrize(
    ("gains", "expected_shapes"),
    [
        ({"K_P": 1e4, "K_V": 100.0, "K_I": 100.0}, {"K_P": (1, 1), "K_V": (1, 1), "K_I": (3, 3)}),
        ({"K_P": [1e4], "K_V": [[100.0]], "K_I": [10.0, 20.0, 30.0]},
         {"K_P": (1, 1), "K_V": (1, 1), "K_I": (3, 3)}),
        ({"K_I": np.diag([1.0, 2.0, 3.0]) + 0.1}, {"K_I": (3, 3)}),
    ],
)
def test_controller_sizes_its_gains(gains, expected_shapes):
    """Paper's grasp with Lambda_ext: a~ = 1, b' = 3."""
    grasp, motion = _paper_setup()
    controller = HybridClosureController(grasp, motion, **gains)
    controller.reset()
    for name, shape in expected_shapes.items():
        matrix = getattr(controller, name)
        assert matrix.shape == shape
        np.testing.assert_array_equal(matrix, gain_matrix(gains[name], shape[0], name))


@pytest.mark.parametrize(
    ("gains", "name"),
    [
        ({"K_P": [1.0, 2.0]}, "K_P"),
        ({"K_V": np.eye(2)}, "K_V"),
        ({"K_I": [1.0, 2.0]}, "K_I"),  # b' = 3
        ({"K_I": np.eye(1)}, "K_I"),
    ],
)
def test_controller_rejects_wrong_gain_sizes(gains, name):
    grasp, motion = _paper_setup()
    controller = HybridClosureController(grasp, motion, **gains)
    with pytest.raises(ConfigurationError, match=name):
        controller.step(0.0, grasp.q0, np.zeros(grasp.M), grasp.object.pose, np.zeros(grasp.D),
                        np.zeros(grasp.Ld))


def test_paper_lambda_gains_have_size_b():
    grasp, motion = _paper_setup()
    controller = HybridClosureController(grasp, motion, lambda_choice="paper", K_I=[5.0])
    controller.reset()
    assert controller.K_I.shape == (1, 1)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"design_mode": "batch"}, "design_mode"), ({"period": 0.0}, "period"),
     ({"period": -1e-3}, "period")],
)
def test_controller_rejects_bad_options(kwargs, message):
    grasp, motion = _paper_setup()
    with pytest.raises(ConfigurationError, match=message):
        HybridClosureController(grasp, motion, **kwargs)


# ---------------------------------------------------------------------- unreachable motions
@pytest.mark.parametrize(
    "settings",
    [
        MotionSettings(end_translation=(0.01, 0.0, 0.0)),
        MotionSettings(end_angle_deg=5.0, end_translation=(0.0, -0.02, 0.0)),
    ],
)
def test_translation_of_the_papers_object_is_unreachable(settings):
    grasp, motion = _paper_setup(settings)
    controller = HybridClosureController(grasp, motion)
    with pytest.warns(UnreachableMotionWarning, match="leaves the SAFC") as record:
        controller.step(0.5, grasp.q0, np.zeros(grasp.M), grasp.object.pose, np.zeros(grasp.D),
                        np.zeros(grasp.Ld))
    # checked over the whole trajectory before the first step: the worst case, at the mid-point
    assert "at t = 0.500 s" in str(record[0].message)
    assert controller.motion_outside_safc > 1e-3


def test_rotation_of_the_papers_object_is_reachable():
    grasp, motion = _paper_setup()
    controller = HybridClosureController(grasp, motion)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnreachableMotionWarning)
        for t in (0.0, 0.3, 0.5, 0.9):
            controller.step(t, grasp.q0, np.zeros(grasp.M), grasp.object.pose, np.zeros(grasp.D),
                            np.zeros(grasp.Ld))


# ---------------------------------------------------------------------- integral servo (46)
@pytest.mark.parametrize(
    "K_I",
    [[50.0, 100.0, 200.0], [[120.0, 30.0, 0.0], [10.0, 80.0, -20.0], [0.0, 15.0, 150.0]]],
)
def test_integral_servo_error_decays_geometrically(K_I):
    """Constant f~_d, f_measured = the forces the previous torque produced plus a sensor bias
    whose internal-force part is delta: the reading error e(k) = f~_d - f~(k) starts at -delta
    (the integral is zero at t_0) and obeys e(k+1) = (I - K_I T) e(k), the discrete form of (48)."""
    grasp, motion = _paper_setup(MotionSettings())  # the object held still: f~_d is constant
    T = 1e-3
    controller = HybridClosureController(grasp, motion, K_I=K_I, period=T)
    q, v, pose, v_O = grasp.q0, np.zeros(grasp.M), grasp.object.pose, np.zeros(grasp.D)
    f_measured = np.zeros(grasp.Ld)
    bias = 0.05 * np.arange(1.0, grasp.Ld + 1.0)  # [N], a miscalibrated sensor
    errors, targets = [], []
    for k in range(12):
        step = controller.step(k * T, q, v, pose, v_O, f_measured)
        errors.append(step.f_tilde_d - step.f_tilde_measured)
        targets.append(step.f_tilde_d)
        f_measured = constrained_dynamics(grasp, q, v, pose, v_O, step.tau).f + bias
    np.testing.assert_allclose(np.array(targets) - targets[0], 0.0, atol=1e-12)
    decay = np.eye(3) - np.asarray(controller.K_I) * T
    assert np.linalg.norm(errors[0]) > 0.1  # the first measurement (zero forces) is far off
    assert np.linalg.norm(errors[1]) > 1e-3
    for k in range(1, 11):
        np.testing.assert_allclose(errors[k + 1], decay @ errors[k],
                                   atol=1e-9 * np.linalg.norm(errors[1]))
    np.testing.assert_allclose(errors[11], np.linalg.matrix_power(decay, 10) @ errors[1],
                               atol=1e-9 * np.linalg.norm(errors[1]))


# ---------------------------------------------------------------------- modes and posture
def test_offline_mode_runs():
    grasp, motion = _paper_setup()
    optimizer = InternalForceOptimizer(safety=0.8, min_normal_force=0.5)
    controller = HybridClosureController(grasp, motion, design_mode="offline", optimizer=optimizer)
    controller.reset()
    assert controller.offline is not None and len(controller.offline.solutions) == 101
    q, v = grasp.q0, np.zeros(grasp.M)
    pose, v_O = grasp.object.pose, np.zeros(grasp.D)
    f_measured = np.zeros(grasp.Ld)
    for k, t in enumerate((0.0, 0.1, 0.25)):
        step = controller.step(t, q, v, pose, v_O, f_measured)
        assert step.design is None
        np.testing.assert_allclose(step.f_tilde_d,
                                   step.state.Lambda.T @ controller.offline.internal_torque(t),
                                   atol=1e-14)
        assert np.all(np.isfinite(step.tau))
        true = constrained_dynamics(grasp, q, v, pose, v_O, step.tau)
        J = step.state.grasp_state.J
        assert relative_error(step.state.Lambda.T @ (J.T @ true.f), step.u_I) < 1e-8
        if k:
            assert np.linalg.norm(step.f_tilde_d) > 0.1
        f_measured = true.f


@pytest.mark.parametrize(("stiffness", "damping"), [(20.0, 0.0), (0.0, 3.0), (15.0, 2.5)])
def test_posture_task_in_ker_J_coordinates(stiffness, damping):
    """d_zeta_d = E_P11 (K (q0 - q) - D q'): (dim ker J,) coordinates of the redundant motion."""
    sample = random_state("allegro_hybrid", 5)
    grasp = sample.grasp
    motion = DesiredMotion(grasp.object.pose, MotionSettings(), grasp.mode)
    controller = HybridClosureController(grasp, motion, posture_stiffness=stiffness,
                                         posture_damping=damping,
                                         optimizer=InternalForceOptimizer(fallback=True))
    rng = np.random.default_rng(0)
    q = pin.integrate(grasp.hand.model, sample.q, 0.05 * rng.normal(size=grasp.M))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FrictionFallbackWarning)
        step = controller.step(0.0, q, sample.v, sample.pose, sample.v_O, np.zeros(grasp.Ld))
    E11 = step.state.E_P11
    assert E11.shape == (6, grasp.M)
    np.testing.assert_allclose(E11 @ E11.T, np.eye(6), atol=1e-12)
    np.testing.assert_allclose(grasp.state(q, sample.pose).J @ E11.T, 0.0, atol=1e-12)
    expected = E11 @ (stiffness * (grasp.q0 - q) - damping * sample.v)
    np.testing.assert_allclose(step.d_zeta_d, expected, rtol=1e-12, atol=1e-14)
    true = constrained_dynamics(grasp, q, sample.v, sample.pose, sample.v_O, step.tau)
    assert relative_error(E11 @ true.qdd, step.d_zeta_d) < 1e-8


def test_no_posture_task_without_gains_or_redundancy():
    sample = random_state("allegro_hybrid", 1)
    grasp = sample.grasp
    motion = DesiredMotion(grasp.object.pose, MotionSettings(), grasp.mode)
    controller = HybridClosureController(grasp, motion,
                                         optimizer=InternalForceOptimizer(fallback=True))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FrictionFallbackWarning)
        step = controller.step(0.0, sample.q, sample.v, sample.pose, sample.v_O,
                               np.zeros(grasp.Ld))
    np.testing.assert_array_equal(step.d_zeta_d, np.zeros(6))
    grasp, motion = _paper_setup()  # not redundant
    step = HybridClosureController(grasp, motion, posture_stiffness=10.0).step(
        0.0, grasp.q0, np.zeros(grasp.M), grasp.object.pose, np.zeros(grasp.D), np.zeros(grasp.Ld))
    assert step.d_zeta_d.shape == (0,)


def test_call_with_a_state_object_and_report():
    grasp, motion = _paper_setup()
    state = SimpleNamespace(hand_q=grasp.q0, hand_v=np.zeros(grasp.M),
                            object_pose=grasp.object.pose, object_twist=np.zeros(grasp.D))
    f = np.ones(grasp.Ld)
    first, second = HybridClosureController(grasp, motion), HybridClosureController(grasp, motion)
    assert first.report() == {}
    tau = first(0.2, state, f)
    step = second.step(0.2, grasp.q0, np.zeros(grasp.M), grasp.object.pose, np.zeros(grasp.D), f)
    np.testing.assert_array_equal(tau, step.tau)
    report = first.report()
    assert {"zeta", "zeta_d", "u_p", "f_tilde_d", "u_I"} <= set(report)
    for name in ("zeta", "zeta_d", "u_p", "f_tilde_d", "u_I"):
        np.testing.assert_array_equal(report[name], getattr(step, name))


# ---------------------------------------------------------------------- bases along a motion
@pytest.mark.parametrize("lambda_choice", LAMBDAS)
def test_bases_are_aligned_to_the_previous_step(lambda_choice):
    """Recomputed bases are rotated within their span to stay close to the previous ones."""
    grasp, _ = _paper_setup()
    previous = None
    q = grasp.q0
    for angle in np.radians([0.0, 0.5, 1.0, 1.5]):
        pose = pin.SE3(pin.utils.rotate("z", angle), np.zeros(3)) * grasp.object.pose
        q = solve_hand_configuration(grasp, q, pose)
        state = evaluate_state(grasp, q, np.zeros(grasp.M), pose, np.zeros(grasp.D),
                               lambda_choice=lambda_choice, previous=previous)
        fresh = state.dec.lambda_basis(lambda_choice)
        np.testing.assert_allclose(projector(state.Lambda), projector(fresh), atol=1e-12)
        np.testing.assert_allclose(state.Lambda.T @ state.Lambda, np.eye(fresh.shape[1]),
                                   atol=1e-12)
        np.testing.assert_allclose(state.E_P1, state.E_P2 @ state.dec.G_OJ, atol=1e-15)
        if previous is not None:
            assert np.linalg.norm(state.Lambda - previous.Lambda) < 0.05
            assert np.linalg.norm(state.E_P2 - previous.E_P2) < 0.05
        previous = state


class _SineRotation:
    """A user-defined motion (any object with at(t) and duration): phi_d = A sin(w t) about z."""

    duration = 0.5

    def __init__(self, initial_pose, amplitude=0.05, frequency=4.0):
        self.initial_pose, self.A, self.w = initial_pose, amplitude, frequency

    def at(self, t):
        phi = self.A * np.sin(self.w * t)
        rate = self.A * self.w * np.cos(self.w * t)
        acc = -self.A * self.w**2 * np.sin(self.w * t)
        pose = pin.SE3(pin.utils.rotate("z", phi) @ self.initial_pose.rotation,
                       self.initial_pose.translation)
        return DesiredState(pose, np.array([0.0, 0.0, rate]), np.array([0.0, 0.0, acc]))


def test_controller_follows_a_user_defined_motion():
    grasp, _ = _paper_setup()
    motion = _SineRotation(grasp.object.pose)
    controller = HybridClosureController(grasp, motion, K_P=400.0, K_V=40.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnreachableMotionWarning)  # a rotation about Sigma_O
        step = controller.step(0.1, grasp.q0, np.zeros(grasp.M), grasp.object.pose,
                               np.zeros(grasp.D), np.zeros(grasp.Ld))
    desired = motion.at(0.1)
    phi_d = motion.A * np.sin(motion.w * 0.1)
    expected = desired.acceleration[2] + 40.0 * desired.twist[2] + 400.0 * phi_d  # E~_P2 = +z
    np.testing.assert_allclose(step.u_p, [expected], rtol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "ok"),
    [({"K_P": [1e4]}, True), ({"K_P": np.int64(100)}, True), ({"period": np.float32(1e-3)}, True),
     ({"K_P": [[1e4]]}, True), ({"K_P": [-1.0]}, False), ({"K_V": np.ones((1, 1, 1))}, False),
     ({"period": True}, False)],
)
def test_controller_option_types(kwargs, ok):
    grasp, motion = _paper_setup()
    if ok:
        HybridClosureController(grasp, motion, **kwargs).reset()
    else:
        with pytest.raises(ConfigurationError):
            HybridClosureController(grasp, motion, **kwargs)


def test_reset_checks_the_grasp_at_the_given_state(monkeypatch):
    """reset(state) decomposes the grasp at that state, not at q0 and the initial pose."""
    grasp, motion = _paper_setup()
    controller = HybridClosureController(grasp, motion)
    q1 = grasp.q0 + np.array([0.01, -0.02, 0.0, 0.01])
    pose1 = pin.SE3(grasp.object_pose0.rotation, grasp.object_pose0.translation + [1e-3, 0, 0])
    calls = []
    original = grasp.state

    def recording(q, pose, *args):
        calls.append((np.array(q), pose.copy()))
        return original(q, pose, *args)

    monkeypatch.setattr(grasp, "state", recording)
    controller.reset(SimpleNamespace(hand_q=q1, object_pose=pose1))
    np.testing.assert_array_equal(calls[0][0], q1)
    assert calls[0][1].isApprox(pose1, 0.0)


def test_an_overlong_period_is_refused_on_the_command_line_as_in_a_file(capsys):
    from hybrid_grasp.cli import main

    assert main(["run", "--period", "1", "--duration", "0.01", "--no-progress"]) == 2
    assert capsys.readouterr().err.strip() == (
        "hybrid-grasp: error: controller.period: must not exceed simulation.duration = 0.01, "
        "got 1.0")


def test_the_package_exposes_the_main_job():
    import hybrid_grasp

    assert callable(hybrid_grasp.experiment.run_scenario)
