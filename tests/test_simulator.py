"""Tests of hybrid_grasp.simulation: accuracy against independent solutions, and the run machinery.

The reference dynamics here are written in the test, independently of the simulator's Pinocchio
model: the hand's M_q and h_q from ``pin.crba`` / ``pin.nonLinearEffects`` on the hand alone, the
object's M_Or and h_Or from :class:`~hybrid_grasp.rigid_object.RigidObject`, J and G_O from the
contact layer, and the constraint acceleration term
J q'' + J' q' = G_O^T v_O' + omega x (omega x r).
"""

from __future__ import annotations

import io
import math
import sys

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import null_space
from scipy.optimize import linprog

from hybrid_grasp import Grasp, HandModel, RigidObject
from hybrid_grasp.exceptions import (
    ConfigurationError,
    GraspDimensionChange,
    RunInterrupted,
    ShapeError,
    SimulationError,
)
from hybrid_grasp.problems import ALLEGRO_Q0, grasp_at_link_points, load_problem
from hybrid_grasp.simulation import (
    DIMENSION_CHANGE,
    ConstantTorque,
    Controller,
    SimState,
    Simulator,
    ZeroTorque,
    recorder,
)
from hybrid_grasp.simulation.bilateral_dynamics import range_basis
from tests.spatial_grasps import constrained_dynamics, hand_inertia_terms

#: Five contacts on five different finger links: four fingertips and the middle finger's
#: proximal phalanx (link, point in the link frame [m]). (The registry has no five-contact
#: Allegro grasp; this one is built from its posture ALLEGRO_Q0 and grasp_at_link_points.)
ALLEGRO_CONTACTS = (("link_3.0_tip", (0.0, 0.0, 0.0)), ("link_7.0_tip", (0.0, 0.0, 0.0)),
                    ("link_11.0_tip", (0.0, 0.0, 0.0)), ("link_15.0_tip", (0.0, 0.0, 0.0)),
                    ("link_9.0", (0.0, 0.0, 0.02)))


# ---------------------------------------------------------------------- grasps
def allegro_five_contacts() -> Grasp:
    """A box held by five contacts of the Allegro hand at ALLEGRO_Q0, normals toward the
    contacts' centroid (mu = 0.5); Sigma_O rotated and offset from G."""
    hand = HandModel.from_urdf("allegro_right_hand")
    points = [hand.link_pose(ALLEGRO_Q0, link).act(np.array(p)) for link, p in ALLEGRO_CONTACTS]
    centre = np.mean(points, axis=0)
    obj = RigidObject.create(0.2, center_of_gravity=centre, size=[0.05, 0.06, 0.04],
                             rotation=pin.rpy.rpyToMatrix(0.3, -0.2, 0.5),
                             frame_origin=centre + np.array([0.01, -0.02, 0.015]))
    return grasp_at_link_points(hand, ALLEGRO_Q0, ALLEGRO_CONTACTS, mass=0.2, mu=0.5, obj=obj)


@pytest.fixture(scope="module")
def allegro() -> Grasp:
    return allegro_five_contacts()


@pytest.fixture(scope="module")
def paper_sim() -> Simulator:
    return Simulator(load_problem("paper"))


# ---------------------------------------------------------------------- reference dynamics
def reference_dynamics(grasp: Grasp, q, v, pose: pin.SE3, v_O, tau):
    """Independent KKT solve (tests/spatial_grasps.py): (q'' (M,), v_O' (D,), f (Ld,)) of

        M_q q'' + h_q + J^T f = tau,   M_Or v_O' + h_Or = G_O f,
        J q'' + J' q' = G_O^T v_O' + omega x (omega x r_i).
    """
    motion = constrained_dynamics(grasp, q, v, pose, v_O, tau)
    return motion.qdd, motion.vdot_O, motion.f


def random_consistent_state(sim: Simulator, state: SimState, rng, scale: float = 1.0) -> SimState:
    """The configuration of ``state`` with a random velocity in ker A_O."""
    grasp = sim.grasp
    kin = grasp.state(state.hand_q, state.object_pose)
    basis = null_space(kin.A_O)
    x = basis @ (scale * rng.normal(size=basis.shape[1]))
    v = grasp.velocity(state.object_pose, x[: grasp.M], x[grasp.M:])
    return sim.state(state.t, state.q, v)


def assert_close(actual, expected, rel: float, label: str):
    """|actual - expected|_inf <= rel * max(1, |expected|_inf)."""
    actual, expected = np.asarray(actual), np.asarray(expected)
    scale = max(1.0, float(np.abs(expected).max()))
    err = float(np.abs(actual - expected).max())
    assert err <= rel * scale, f"{label}: error {err:.3e} > {rel:.0e} x {scale:.3g}"


# ---------------------------------------------------------------------- accuracy
@pytest.mark.parametrize("case", ["planar", "spatial"])
def test_accelerations_and_forces_match_an_independent_kkt_solve(case, allegro):
    """The accelerations and the constraint forces (sign and frame of lambda_c) to 1e-10."""
    grasp = load_problem("paper") if case == "planar" else allegro
    sim = Simulator(grasp)
    rng = np.random.default_rng(7)
    # Move away from the declaration configuration first (random motion for 20 ms).
    state = random_consistent_state(sim, sim.initial_state(), rng)
    for _ in range(200):
        state = sim.step(state, np.zeros(grasp.M))
    for _ in range(3):
        state = random_consistent_state(sim, state, rng, scale=2.0)
        tau = rng.normal(size=grasp.M) * 0.1
        a, f = sim.accelerations_and_forces(state, tau)
        qdd, vdot_O, f_ref = reference_dynamics(grasp, state.hand_q, state.hand_v,
                                                state.object_pose, state.object_twist, tau)
        assert f.shape == (grasp.Ld,)
        assert_close(a[: grasp.M], qdd, 1e-10, "joint accelerations")
        assert_close(sim.object_acceleration(state, a), vdot_O, 1e-10, "object acceleration")
        assert_close(f, f_ref, 1e-10, "contact forces (by the fingers on the object, world)")


@pytest.mark.parametrize("shape, rank", [((24, 22), 20), ((9, 7), 5), ((18, 12), 11),
                                         ((6, 8), 6), ((5, 5), 0)])
def test_the_range_basis_spans_what_an_svd_spans(shape, rank):
    """range_basis (pivoted QR) against the SVD: the same projector onto Im A, to eps kappa
    (2e-11, the accuracy either can have), on matrices of known rank whose smallest kept singular
    value is 1e-5 of the largest (kappa = 1e5)."""
    rng = np.random.default_rng(rank)
    U = np.linalg.qr(rng.normal(size=(shape[0], shape[0])))[0][:, :rank]
    V = np.linalg.qr(rng.normal(size=(shape[1], shape[1])))[0][:, :rank]
    A = U @ np.diag(np.geomspace(1.0, 1e-5, rank)) @ V.T
    basis = range_basis(A)
    assert basis.shape == (shape[0], rank)
    kappa = 1e5
    np.testing.assert_allclose(basis @ basis.T, U @ U.T, rtol=0,
                               atol=np.finfo(float).eps * kappa)


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_a_hyperstatic_grasps_forces_are_the_least_norm_ones(backend):
    """Allegro with 8 contacts (24 rows, rank 20): the motion and the least-norm forces of an
    independent least-squares KKT solve, to 1e-9, at states along a passive run; the proximal
    iterations' drift along ker A^T (tens of N after 20 iterations) is gone."""
    grasp = load_problem("allegro-8")
    sim = Simulator(grasp, backend=backend)
    state = sim.initial_state(object_twist=np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.5]))
    rng = np.random.default_rng(3)
    for _ in range(3):
        for _ in range(100):
            state = sim.step(state, np.zeros(grasp.M))
        tau = rng.normal(size=grasp.M) * 0.1
        a, f = sim.accelerations_and_forces(state, tau)
        motion = constrained_dynamics(grasp, state.hand_q, state.hand_v, state.object_pose,
                                      state.object_twist, tau, least_norm=True)
        assert_close(a[: grasp.M], motion.qdd, 1e-9, "joint accelerations")
        assert_close(f, motion.f, 1e-9, "least-norm contact forces")


def test_free_motion_conserves_energy_and_the_constraint():
    """Paper hand, gravity off, tau = 0, started along its free motion: 1 s of RK4, dt = 1e-4."""
    sim = Simulator(load_problem("paper", gravity=False), dt=1e-4, integrator="rk4")
    state0 = sim.initial_state(object_twist=[0.0, 0.0, 1.0])
    np.testing.assert_allclose(state0.object_twist, [0.0, 0.0, 1.0], atol=1e-12)
    res = sim.run(ZeroTorque(period=1e-3), 1.0, state0)
    assert res.t[-1] == pytest.approx(1.0, abs=1e-12)
    assert res.n_records == 1001
    assert res.energy_drift() <= 1e-9
    assert res.max_position_violation() <= 1e-9
    assert res.max_velocity_violation() <= 1e-9
    assert abs(res.object_pose[-1, 2]) > 0.1  # it did move


def test_static_equilibrium_holds_with_the_static_torques(paper_sim):
    """tau = h_q(q, 0) + J^T f with G_O f = -w_gravity (least norm): at rest for 0.1 s."""
    grasp = paper_sim.grasp
    pose = grasp.object.pose
    kin = grasp.state(grasp.q0, pose)
    h_O = grasp.object.h_Or(pose, np.zeros(3), grasp.hand.gravity, "planar")  # = -w_gravity
    f_static = np.linalg.pinv(kin.G_O) @ h_O
    tau = hand_inertia_terms(grasp, grasp.q0, np.zeros(grasp.M))[1] + kin.J.T @ f_static
    res = paper_sim.run(ConstantTorque(tau), 0.1)
    drift = max(np.abs(res.q - res.q[0]).max(), np.abs(res.v).max() * 0.1)
    assert drift <= 1e-9
    assert_close(res.forces.reshape(res.n_records, -1), np.tile(f_static, (res.n_records, 1)),
                 1e-9, "static contact forces")
    a, f = paper_sim.accelerations_and_forces(paper_sim.initial_state(), tau)
    assert np.abs(a).max() <= 1e-10
    assert_close(f, f_static, 1e-12, "static forces from accelerations_and_forces")


def test_allegro_box_runs_with_the_constraint_held(allegro):
    """Spatial: five contacts on five finger links, gravity on, tau = 0, 0.1 s."""
    sim = Simulator(allegro)
    rng = np.random.default_rng(3)
    state0 = random_consistent_state(sim, sim.initial_state(), rng)
    res = sim.run(ZeroTorque(), 0.1, state0)
    assert res.forces.shape == (101, 5, 3)
    assert res.tangential_forces.shape == (101, 5, 2)
    assert res.object_pose.shape == (101, 7)
    assert res.max_position_violation() <= 1e-9
    assert res.max_velocity_violation() <= 1e-9
    assert res.energy_drift() <= 1e-9  # gravity is conservative too


@pytest.mark.parametrize(("integrator", "order"), [("rk4", 4.0), ("euler", 1.0)])
def test_convergence_order_on_the_manifold(allegro, integrator, order):
    """Errors at T = 20 ms against a converged run scale as dt^order. The object's joint is SE(3)
    with Sigma_O away from G, where a naive Lie-group RK4 update would only be second order."""
    reference_sim = Simulator(allegro, dt=2.5e-5)
    rng = np.random.default_rng(11)
    start = random_consistent_state(reference_sim, reference_sim.initial_state(), rng, scale=3.0)

    def advance(sim, steps):
        state = start
        for _ in range(steps):
            state = sim.step(state, np.zeros(allegro.M))
        return state

    reference = advance(reference_sim, 800)
    errors = []
    for dt in (1e-3, 5e-4):
        state = advance(Simulator(allegro, dt=dt, integrator=integrator), int(round(0.02 / dt)))
        errors.append(np.linalg.norm(pin.difference(reference_sim.model, reference.q, state.q)))
    observed = math.log2(errors[0] / errors[1])
    assert observed == pytest.approx(order, abs=0.5), f"errors {errors}"


def test_semi_implicit_euler_keeps_the_constraint():
    sim = Simulator(load_problem("paper", gravity=False), integrator="euler")
    res = sim.run(ZeroTorque(), 0.2, sim.initial_state(object_twist=[0.0, 0.0, 1.0]))
    assert res.integrator == "euler"
    assert res.max_position_violation() <= 1e-9
    assert res.max_velocity_violation() <= 1e-9


# ---------------------------------------------------------------------- states
def test_state_layout_round_trips(paper_sim, allegro):
    for sim in (paper_sim, Simulator(allegro)):
        state = sim.initial_state()
        pose = state.object_pose
        assert pose.isApprox(sim.grasp.object.pose, 1e-12)
        assert state.hand_q.shape == (sim.grasp.hand.nq,)
        assert state.hand_v.shape == (sim.grasp.M,)
        twist = np.arange(1.0, sim.D + 1.0)
        v = sim.grasp.velocity(pose, np.zeros(sim.grasp.M), twist)
        np.testing.assert_allclose(sim.grasp.split(state.q, v)[3], twist, atol=1e-14)
        with pytest.raises(ValueError):
            state.q[0] = 1.0  # read-only


def test_initial_state_solves_the_missing_velocity(paper_sim):
    state = paper_sim.initial_state(object_twist=[0.0, 0.0, 0.5])
    position, velocity = paper_sim.constraint_violation(state)
    assert position <= 1e-15 and velocity <= 1e-12
    np.testing.assert_allclose(state.object_twist, [0.0, 0.0, 0.5], atol=1e-12)
    hand_only = paper_sim.initial_state(hand_v=state.hand_v)
    np.testing.assert_allclose(hand_only.object_twist, [0.0, 0.0, 0.5], atol=1e-12)
    with pytest.warns(UserWarning, match="not a motion the grasp allows"):
        moved = paper_sim.initial_state(object_twist=[1.0, 0.0, 0.0])  # Sigma_O cannot translate
    assert paper_sim.constraint_violation(moved)[1] <= 1e-12
    with pytest.raises(ConfigurationError):
        paper_sim.initial_state(object_twist=[0.0, 1.0])


def test_invalid_settings_are_rejected(paper_sim):
    with pytest.raises(ConfigurationError, match="integrator"):
        Simulator(paper_sim.grasp, integrator="rk45")
    with pytest.raises(ConfigurationError, match="dt"):
        Simulator(paper_sim.grasp, dt=0.0)
    with pytest.raises(SimulationError, match="not a multiple of dt"):
        paper_sim.run(ZeroTorque(period=2.5e-4 + 1e-9), 0.01)
    with pytest.raises(ConfigurationError, match="period"):
        ZeroTorque(period=-1.0)
    with pytest.raises(ShapeError):
        paper_sim.run(ConstantTorque(np.zeros(3)), 0.01)
    with pytest.raises(ShapeError):
        paper_sim.step(paper_sim.initial_state(), np.zeros(5))


# ---------------------------------------------------------------------- controllers
class Recording:
    """A controller that logs its calls and replays a torque sequence."""

    def __init__(self, torques, period: float = 1e-3, nan_at: int | None = None):
        self.torques = np.asarray(torques, float)
        self.period = period
        self.nan_at = nan_at
        self.calls: list[tuple[float, SimState, np.ndarray]] = []
        self.reset_state = None

    def reset(self, state):
        self.reset_state = state

    def __call__(self, t, state, f_measured):
        k = len(self.calls)
        self.calls.append((t, state, np.array(f_measured)))
        tau = self.torques[k % len(self.torques)].copy()
        if self.nan_at is not None and k == self.nan_at:
            tau[0] = np.nan
        return tau

    def report(self):
        return {"call": np.array([len(self.calls)], float), "tau2": self.torques[0] * 2.0}


def test_controller_protocol():
    assert isinstance(ZeroTorque(), Controller)
    assert isinstance(ConstantTorque([1.0]), Controller)
    assert isinstance(Recording(np.zeros((1, 4))), Controller)


def test_controller_is_sampled_at_its_period_with_zero_order_hold(paper_sim):
    rng = np.random.default_rng(5)
    torques = 0.02 * rng.normal(size=(7, 4))
    ctrl = Recording(torques, period=2e-3)
    state0 = paper_sim.initial_state(object_twist=[0.0, 0.0, 0.3])
    res = paper_sim.run(ctrl, 0.011, state0)  # rounded up to 6 periods
    times = np.array([c[0] for c in ctrl.calls])
    # sampled at every control instant, the end of the run included
    np.testing.assert_allclose(times, 2e-3 * np.arange(7), atol=1e-15)
    assert ctrl.reset_state is not None and ctrl.reset_state.t == 0.0
    np.testing.assert_allclose(res.t, 2e-3 * np.arange(7), atol=1e-15)
    assert res.steps == 120
    # The torque returned at t_k is recorded in row k and applied from t_k, held for 20 steps;
    # the last row's torque is computed at the end of the run and not applied.
    np.testing.assert_array_equal(res.tau, torques[:7])
    # Replaying the same torque sequence step by step gives the same trajectory.
    state = state0
    for k in range(6):
        np.testing.assert_allclose(ctrl.calls[k][1].q, state.q, atol=1e-12)
        np.testing.assert_allclose(ctrl.calls[k][1].v, state.v, atol=1e-10)
        for _ in range(20):
            state = paper_sim.step(state, torques[k])
    np.testing.assert_allclose(res.q[-1], state.q, atol=1e-12)
    # The controller's report is stacked per key.
    assert res.controller["call"].shape == (7, 1)
    np.testing.assert_array_equal(res.controller["call"][:, 0], [1, 2, 3, 4, 5, 6, 7])
    assert res.controller["tau2"].shape == (7, 4)


def test_f_measured_is_the_force_under_the_previous_torque(paper_sim):
    rng = np.random.default_rng(6)
    torques = 0.05 * rng.normal(size=(6, 4))
    ctrl = Recording(torques)
    paper_sim.run(ctrl, 0.005, paper_sim.initial_state(object_twist=[0.0, 0.0, -0.2]))
    assert len(ctrl.calls) == 6
    previous = np.zeros(4)
    for k, (_, state, f_measured) in enumerate(ctrl.calls):
        _, f_expected = paper_sim.accelerations_and_forces(state, previous)
        np.testing.assert_allclose(f_measured, f_expected, rtol=0, atol=1e-12)
        previous = torques[k]


def test_a_controller_may_use_the_simulator(paper_sim):
    """Records do not depend on what a controller computes with the simulator in between."""
    tau = 0.01 * np.arange(1.0, 5.0)
    other = paper_sim.initial_state(object_twist=[0.0, 0.0, 2.0])

    class Curious(ConstantTorque):
        def __call__(self, t, state, f_measured):
            paper_sim.accelerations_and_forces(other, -tau)  # another state, another torque
            return super().__call__(t, state, f_measured)

    state0 = paper_sim.initial_state(object_twist=[0.0, 0.0, 0.4])
    plain = paper_sim.run(ConstantTorque(tau), 0.01, state0)
    curious = paper_sim.run(Curious(tau), 0.01, state0)
    np.testing.assert_array_equal(curious.forces, plain.forces)
    np.testing.assert_array_equal(curious.q, plain.q)


def test_nan_torque_raises_naming_the_step_and_time(paper_sim):
    ctrl = Recording(np.zeros((1, 4)), nan_at=3)
    with pytest.raises(SimulationError, match=r"step 30 \(t = 0\.003000 s\)") as info:
        paper_sim.run(ctrl, 0.01)
    assert info.value.step == 30
    assert info.value.time == pytest.approx(3e-3)


def test_runaway_state_raises(paper_sim):
    with pytest.raises(SimulationError, match="runaway") as info:
        paper_sim.run(ConstantTorque(np.full(4, 1e9)), 0.01)
    assert info.value.step is not None and info.value.time is not None


# ---------------------------------------------------------------------- events
def _static_torques(grasp: Grasp, inside: bool) -> tuple[np.ndarray, np.ndarray]:
    """Static torques for the paper grasp with gravity: least-norm forces (some outside their
    cones) or the maximum-margin ones (all inside, found by an LP on the exact 2-D cones)."""
    pose = grasp.object.pose
    kin = grasp.state(grasp.q0, pose)
    h_O = grasp.object.h_Or(pose, np.zeros(3), grasp.hand.gravity, "planar")
    f0 = np.linalg.pinv(kin.G_O) @ h_O
    if inside:
        N = null_space(kin.G_O)  # (6, 3) internal forces
        rows, rhs = [], []
        for i in range(grasp.L):
            n, t = kin.normals[i, :2], kin.tangents[i, 0, :2]
            for sign in (1.0, -1.0):
                c = np.zeros(6)
                c[2 * i : 2 * i + 2] = grasp.mu[i] * n + sign * t  # c . f >= s
                rows.append(np.append(-(c @ N), 1.0))
                rhs.append(c @ f0)
        sol = linprog(np.append(np.zeros(3), -1.0), A_ub=np.array(rows), b_ub=np.array(rhs),
                      bounds=[(-5.0, 5.0)] * 3 + [(None, 1.0)])
        assert sol.status == 0
        f0 = f0 + N @ sol.x[:3]
    tau = hand_inertia_terms(grasp, grasp.q0, np.zeros(grasp.M))[1] + kin.J.T @ f0
    return tau, f0


class Blend:
    """Static torques blended between two static solutions by a schedule s(t) in [0, 1]."""

    def __init__(self, tau_a, tau_b, schedule, period=1e-3):
        self.tau_a, self.tau_b, self.schedule, self.period = tau_a, tau_b, schedule, period

    def reset(self, state):
        pass

    def __call__(self, t, state, f_measured):
        s = self.schedule(t)
        return (1.0 - s) * self.tau_a + s * self.tau_b

    def report(self):
        return {}


def test_slip_events_once_per_episode_and_stop_on_slip(paper_sim):
    grasp = paper_sim.grasp
    tau_in, _ = _static_torques(grasp, inside=True)
    tau_out, _ = _static_torques(grasp, inside=False)

    def there_and_back(t):  # inside -> outside (10 ms) -> inside (20 ms) -> outside (30 ms)
        return 1.0 - abs((t / 0.01) % 2.0 - 1.0)

    ctrl = Blend(tau_in, tau_out, lambda t: min(1.0, t / 0.01))
    full = paper_sim.run(ctrl, 0.02)
    assert full.friction_margins[0].min() > 0.0  # starts inside every cone
    slips = full.slip_events
    assert slips, "the blend must leave a cone"
    first = slips[0]
    assert 0.0 < first.t < 0.0105
    assert first.value < 0.0 and first.kind == "slip"
    assert first.contact_name == grasp.names[first.contact]
    assert len({e.contact for e in slips}) == len(slips)  # once per contact and episode
    # Forces change only at control instants here: each contact's event is at the first record
    # where its margin (from the contact layer's normals and tangents) is negative.
    for i in range(grasp.L):
        negative = np.flatnonzero(full.friction_margins[:, i] < 0.0)
        events = [e for e in slips if e.contact == i]
        assert len(events) == (1 if negative.size else 0)
        if negative.size:
            assert events[0].t == pytest.approx(full.t[negative[0]], abs=1e-12)
            assert events[0].value == pytest.approx(full.friction_margins[negative[0], i],
                                                    abs=1e-9)
    assert np.any((full.friction_margins < 0.0) & (full.normal_forces > 0.0)), \
        "some contact must leave its cone tangentially, pushing"

    stopped = paper_sim.run(Blend(tau_in, tau_out, lambda t: min(1.0, t / 0.01)), 0.02,
                            stop_on_slip=True)
    assert stopped.stopped_early
    assert stopped.t[-1] == pytest.approx(first.t, abs=1e-12)
    assert stopped.events[0].t == pytest.approx(first.t, abs=1e-12)

    periodic = paper_sim.run(Blend(tau_in, tau_out, there_and_back), 0.04)
    per_contact = [sum(e.contact == i for e in periodic.slip_events) for i in range(grasp.L)]
    assert max(per_contact) == 2  # left, came back, left again


@pytest.mark.parametrize("case", ["planar", "spatial"])
def test_the_per_step_friction_check_is_sound(case, allegro):
    """The fast test (an inscribed polyhedral cone; planar: the exact cone) never passes a force
    outside its cone, and the exact margins agree with those recorded from the contact layer."""
    sim = Simulator(load_problem("paper") if case == "planar" else allegro)
    rng = np.random.default_rng(2)
    state = random_consistent_state(sim, sim.initial_state(), rng)
    for _ in range(3):
        state = sim.step(state, np.zeros(sim.M))
    sim.accelerations_and_forces(state, np.zeros(sim.M))  # constraint frames at this state
    for _ in range(2000):
        lam = rng.normal(size=sim.contacts.nc) * rng.uniform(0.1, 10.0)
        if case == "planar":
            lam[2::3] = 0.0
        margins = sim.contacts.friction_margins(lam)
        inner_passes = not sim.contacts.may_slip(lam)
        if inner_passes:
            assert margins.min() >= -1e-12
        if case == "planar":
            assert inner_passes == (margins.min() >= 0.0)
    # Exact margins from lambda vs. the contact layer's normals and tangents (world axes).
    kin = sim.grasp.state(state.hand_q, state.object_pose)
    f = sim.contacts.forces(lam)
    d = sim.d
    fn = np.einsum("ij,ij->i", f, kin.normals[:, :d])
    ft = np.linalg.norm(np.einsum("ikj,ij->ik", kin.tangents[:, :, :d], f), axis=1)
    np.testing.assert_allclose(margins, sim.grasp.mu * fn - ft, atol=1e-10)


def test_singular_constraint_is_reported_as_an_event(paper_sim, monkeypatch):
    """The rank of A_O is decided after the run, for the recorded rows: fake a rank loss at the
    rows of t = 2, 3 and 4 ms (one episode)."""
    real = recorder._rank

    def fake(A):
        rank = real(A)
        if np.ndim(rank) == 1:  # the rows of the run (not the grasp's initial rank)
            rank = rank.copy()
            rank[2:5] -= 1
        return rank

    monkeypatch.setattr(recorder, "_rank", fake)
    res = paper_sim.run(ZeroTorque(), 0.01)
    singular = [e for e in res.events if e.kind == "singular_constraint"]
    assert len(singular) == 1
    assert singular[0].t == pytest.approx(2e-3)
    assert singular[0].value == 5.0


# ---------------------------------------------------------------------- progress bar
class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar_only_on_a_terminal(paper_sim, monkeypatch):
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    paper_sim.run(ZeroTorque(), 0.03, progress=True)
    text = terminal.getvalue()
    assert "\r" in text and "100%" in text and text.endswith("\n")  # a tqdm bar

    quiet = _Terminal()
    monkeypatch.setattr(sys, "stderr", quiet)
    paper_sim.run(ZeroTorque(), 0.03)  # short run: no bar
    paper_sim.run(ZeroTorque(), 0.03, progress=False)
    assert quiet.getvalue() == ""

    pipe = io.StringIO()  # not a terminal
    monkeypatch.setattr(sys, "stderr", pipe)
    paper_sim.run(ZeroTorque(), 0.03, progress=True)
    assert pipe.getvalue() == ""


def test_an_early_stop_at_a_control_instant_adds_no_duplicate_row():
    """With the period equal to dt every step is a control instant: the stop row is that record."""
    grasp = load_problem("paper")
    sim = Simulator(grasp)
    result = sim.run(ZeroTorque(period=sim.dt), 0.01, stop_on_slip=True)  # slips at once
    assert result.stopped_early
    assert np.all(np.diff(result.t) > 0)


class _SingularAt(ZeroTorque):
    """Zero torque until ``t_singular``, then the controller meets a dimension change."""

    def __init__(self, t_singular: float, period: float):
        super().__init__(period=period)
        self.t_singular = t_singular

    def __call__(self, t, state, f_measured):
        if t >= self.t_singular - 1e-12:
            raise GraspDimensionChange((1, 3), (0, 4))
        return super().__call__(t, state, f_measured)


def test_a_dimension_change_stops_the_run_with_an_event(paper_sim):
    result = paper_sim.run(_SingularAt(3e-3, period=1e-3), 0.01)
    assert result.stopped_early
    (event,) = [e for e in result.events if e.kind != "slip"]  # (zero torque slips, too)
    assert (event.kind, event.step, event.value) == (DIMENSION_CHANGE, 30, 0.0)
    assert result.events[-1] is event
    assert event.t == pytest.approx(3e-3, abs=1e-15)
    assert event.message == ("at t = 0.0030 s: the grasp changed its dimensions (a~ 1 -> 0, "
                             "b 3 -> 4): a singular configuration; the controller cannot "
                             "continue its bases")
    # rows at 0, 1, 2 ms from the controller, and the state where the run stopped (no controller)
    np.testing.assert_allclose(result.t, [0.0, 1e-3, 2e-3, 3e-3], atol=1e-15)
    assert np.all(np.isfinite(result.q))


def test_ctrl_c_during_a_run_says_how_far_it_got(paper_sim):
    class Interrupting(ZeroTorque):
        def __call__(self, t, state, f_measured):
            if t >= 2e-3 - 1e-12:
                raise KeyboardInterrupt
            return super().__call__(t, state, f_measured)

    with pytest.raises(RunInterrupted) as info:
        paper_sim.run(Interrupting(period=1e-3), 0.01)
    assert isinstance(info.value, KeyboardInterrupt)
    assert (info.value.t, info.value.duration) == (pytest.approx(2e-3, abs=1e-15), 0.01)
    assert str(info.value) == "interrupted at simulated t = 0.0020 s of 0.01 s"
