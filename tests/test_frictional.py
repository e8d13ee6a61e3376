"""The frictional contact model (hybrid_grasp.simulation.frictional) against closed-form mechanics:
a block sliding on a floor, a block on an incline, a block squeezed between two fingers under
gravity; energy never gained; the records and events of a run."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from hybrid_grasp import Grasp, HandModel, RigidObject
from hybrid_grasp.contacts import Contact
from hybrid_grasp.exceptions import ConfigurationError, InfeasibleInternalForces
from hybrid_grasp.shapes import Box
from hybrid_grasp.simulation import (
    GRASP_LOST,
    SEPARATION,
    SLIP,
    ConstantTorque,
    FrictionalSettings,
    Simulator,
    ZeroTorque,
)
from hybrid_grasp.simulation.contact_states import (
    SEPARATED,
    SLIDE,
    STICK,
    ContactStates,
    StateRules,
)
from tests.urdfs import joint, link, robot

G = 9.81
#: The floor: a 4 x 4 m slab on the hand's base link, its top face at z = 0; a dummy prismatic
#: joint (the hand needs one) carries a link far above it.
FLOOR_URDF = robot("floor",
                   link("floor", '<box size="4 4 0.1"/>', origin='<origin xyz="0 0 -0.05"/>',
                        inertial=False),
                   link("arm"), joint("slide", "prismatic", "floor", "arm", "1 0 0",
                                      origin="0 0 1"))
#: Two fingers with spherical tips (radius 10 mm) on prismatic joints along x, touching the faces
#: of a 50 mm cube at the origin at x = -/+ 25 mm; gravity along -z. (Point contacts: a flat
#: fingertip on a face is a hyperstatic patch, see docs/contact-models.md.)
FINGERS_URDF = robot("pinch", link("base", inertial=False),
                     link("left", '<sphere radius="0.01"/>'),
                     link("right", '<sphere radius="0.01"/>'),
                     joint("left_slide", "prismatic", "base", "left", "1 0 0",
                           origin="-0.035 0 0", limit=0.1),
                     joint("right_slide", "prismatic", "base", "right", "-1 0 0",
                           origin="0.035 0 0", limit=0.1))
BLOCK = 0.1  # [m] the sliding block's side
MASS = 1.0  # [kg]


def _block_on_floor(tmp_path, mu: float, gravity=(0.0, 0.0, -G)) -> Grasp:
    """A 100 mm cube of 1 kg resting on the floor, its four bottom corners the designed
    contacts."""
    path = tmp_path / "floor.urdf"
    path.write_text(FLOOR_URDF)
    hand = HandModel.from_urdf(path, "spatial", gravity=np.array(gravity))
    half = BLOCK / 2
    obj = RigidObject.create(MASS, center_of_gravity=[0, 0, half],
                             shape=Box((BLOCK, BLOCK, BLOCK)))
    corners = [[sx * half, sy * half, 0.0] for sx in (-1, 1) for sy in (-1, 1)]
    return Grasp(hand, obj, [Contact("floor", c, [0, 0, 1], mu, "world", f"c{i}")
                             for i, c in enumerate(corners)], np.zeros(1))


def _run(grasp: Grasp, v0: np.ndarray, duration: float, dt: float, controller=None,
         solver: str = "admm"):
    """A run from (q0, v0) under zero torque (or ``controller``); sliding and falling are what
    is tested here, not a lost grasp (limits of 1 m and 1 s)."""
    sim = Simulator(grasp, dt=dt, contacts="frictional",
                    frictional=FrictionalSettings(lost_slip=1.0, lost_separation=1.0,
                                                  solver=solver))
    state = sim.state(0.0, grasp.initial_configuration(), v0)
    controller = controller or ZeroTorque(period=dt)
    return sim.run(controller, duration, state0=state, progress=False)


@pytest.mark.parametrize("solver", ["admm", "pgs"])
def test_a_sliding_block_decelerates_at_mu_g_and_stops_where_it_should(tmp_path, solver):
    """v0 = 1 m/s, mu = 0.3: the speed drops by mu g dt per step (to 1e-9) while it slides and the
    block stops after v0^2 / (2 mu g) = 0.1699 m (semi-implicit stepping: less v0 dt / 2; within
    1 % either way), staying on the floor (no sinking, no hop: |z - z0| <= 1e-9 m); with
    Pinocchio's ADMM and PGS solvers alike."""
    mu, v0, dt = 0.3, 1.0, 5e-4
    grasp = _block_on_floor(tmp_path, mu)
    v = np.zeros(grasp.nv)
    v[1] = v0  # the object's body-frame x velocity (the hand has one joint)
    result = _run(grasp, v, 0.5, dt, solver=solver)
    x = result.object_pose[:, 0]
    speed = result.object_twist[:, 0]
    stop = v0**2 / (2 * mu * G)
    assert x[-1] == pytest.approx(stop - v0 * dt / 2, rel=1e-6)
    assert x[-1] == pytest.approx(stop, rel=0.01)
    sliding = speed > 2 * mu * G * dt
    np.testing.assert_allclose(np.diff(speed)[sliding[1:]], -mu * G * dt, rtol=0, atol=1e-9)
    assert np.abs(result.object_pose[:, 2] - BLOCK / 2).max() <= 1e-9
    assert np.all(np.diff(result.kinetic_energy) <= 1e-12)  # a passive slide never gains energy
    states = result.contact_records["contact_state"]
    assert np.all(states[1:][sliding[1:]] == SLIDE) and np.all(states[-1] == STICK)
    slip = result.contact_records["slip_m"][-1]
    np.testing.assert_allclose(slip, x[-1], rtol=1e-9)  # every corner slid as far as the block
    assert [e.kind for e in result.events] == [SLIP] * 4


@pytest.mark.parametrize("ratio", [0.95, 1.05])
def test_a_block_on_an_incline_sticks_iff_tan_angle_is_below_mu(tmp_path, ratio):
    """Gravity tilted by an angle with tan(angle) = ratio * mu: below mu the block stays (moves
    less than 1e-9 m in 0.2 s); above it slides down at g (sin - mu cos), x = a t^2 / 2 (to
    1 %)."""
    mu = 0.4
    angle = np.arctan(ratio * mu)
    gravity = (-G * np.sin(angle), 0.0, -G * np.cos(angle))
    grasp = _block_on_floor(tmp_path, mu, gravity)
    duration = 0.2
    result = _run(grasp, np.zeros(grasp.nv), duration, 1e-3)
    moved = -result.object_pose[-1, 0]
    if ratio < 1.0:
        assert abs(moved) <= 1e-9
        assert np.all(result.contact_records["contact_state"] == STICK)
    else:
        a = G * (np.sin(angle) - mu * np.cos(angle))
        assert moved == pytest.approx(a * duration**2 / 2, rel=0.01)


def _pinch(tmp_path, mu: float) -> Grasp:
    path = tmp_path / "pinch.urdf"
    path.write_text(FINGERS_URDF)
    hand = HandModel.from_urdf(path, "spatial", gravity=np.array([0.0, 0.0, -G]))
    obj = RigidObject.create(0.2, center_of_gravity=[0, 0, 0], shape=Box((0.05, 0.05, 0.05)))
    contacts = [Contact("left", [-0.025, 0, 0], [1, 0, 0], mu, "world", "left"),
                Contact("right", [0.025, 0, 0], [-1, 0, 0], mu, "world", "right")]
    return Grasp(hand, obj, contacts, np.zeros(2))


@pytest.mark.parametrize("ratio", [0.98, 1.02])
def test_a_squeezed_block_is_held_iff_the_squeeze_exceeds_m_g_over_2_mu(tmp_path, ratio):
    """Two fingers push a 0.2 kg cube with F each: held (its drop after 0.2 s below 1e-6 m) iff
    F > m g / (2 mu), decided within 2 % of the threshold; below it the cube falls at
    g - 2 mu F / m (to 1 %)."""
    mu, m = 0.5, 0.2
    force = ratio * m * G / (2 * mu)
    grasp = _pinch(tmp_path, mu)
    duration = 0.2
    result = _run(grasp, np.zeros(grasp.nv), duration, 1e-3,
                  ConstantTorque([force, force], period=1e-3))
    drop = -result.object_pose[-1, 2]
    if ratio > 1.0:
        assert drop <= 1e-6
        # the measured normal forces are the squeeze, the friction carries the weight
        np.testing.assert_allclose(result.normal_forces[-1], force, rtol=1e-6)
        np.testing.assert_allclose(result.forces[-1, :, 2].sum(), m * G, rtol=1e-6)
    else:
        a = G - 2 * mu * force / m
        assert drop == pytest.approx(a * duration**2 / 2, rel=0.01)
        assert np.all(result.contact_records["contact_state"][-1] == SLIDE)


def test_fingers_pulled_away_separate(tmp_path):
    """Torques that pull both fingers off the cube: both designed contacts separate (events, the
    state code, the separation time) and the cube falls freely."""
    grasp = _pinch(tmp_path, 0.5)
    result = _run(grasp, np.zeros(grasp.nv), 0.05, 1e-3, ConstantTorque([-1.0, -1.0],
                                                                        period=1e-3))
    assert [e.kind for e in result.events] == [SEPARATION, SEPARATION]
    assert np.all(result.contact_records["contact_state"][-1] == SEPARATED)
    np.testing.assert_allclose(result.contact_records["separated_s"][-1], 0.05, atol=1.5e-3)
    assert -result.object_pose[-1, 2] == pytest.approx(G * 0.05**2 / 2, rel=0.05)


def test_frictional_settings_are_validated():
    with pytest.raises(ConfigurationError, match="solver"):
        FrictionalSettings(solver="lcp")
    with pytest.raises(ConfigurationError, match="baumgarte"):
        FrictionalSettings(baumgarte=2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        FrictionalSettings(solver="pgs", tolerance=1e-10)


def test_contact_states_count_episodes_and_declare_a_lost_grasp():
    """A contact flickering between stick and slide makes one slip event per episode (a new one
    only after EPISODE_GAP of sticking); slip beyond lost_slip (naming the contact), or every
    contact separated for longer than lost_separation, is a grasp_lost event."""
    rules = StateRules(slip_speed=1e-6, lost_slip=1e-3, lost_separation=0.02)
    states = ContactStates(["a", "b"], [0.5, 0.5], rules)
    dt, kinds = 1e-3, []
    yes, no = np.array([True, True]), np.array([False, False])
    for k in range(30):  # a slides every other step at 1e-5 m/s, b sticks
        speeds = np.array([1e-5 if k % 2 else 0.0, 0.0])
        states.update(yes, speeds, np.array([k % 2 == 1, False]), dt, 1e-7, 2)
        kinds += [(e.kind, e.contact_name) for e in states.events(k * dt, k)[0]]
    assert kinds == [(SLIP, "a")]
    np.testing.assert_allclose(states.slip, [15 * 1e-8, 0.0], rtol=1e-12)
    for k in range(30, 45):  # then b separates: an event, not a lost grasp (a holds on)
        states.update(np.array([True, False]), np.zeros(2), no, dt, 0.0, 1)
        kinds += [(e.kind, e.contact_name) for e in states.events(k * dt, k)[0]]
    assert kinds[1:] == [(SEPARATION, "b")]
    for k in range(45, 80):  # then a too: no contact for longer than lost_separation, lost
        states.update(no, np.zeros(2), no, dt, 0.0, 0)
        kinds += [(e.kind, e.contact_name) for e in states.events(k * dt, k)[0]]
    assert kinds[2] == (SEPARATION, "a")
    assert kinds[3] == (GRASP_LOST, None)
    np.testing.assert_allclose(states.report()["separated_s"], [0.035, 0.05], rtol=1e-9)
    fast = ContactStates(["a"], [0.5], rules)
    fast.update(np.array([True]), np.array([2.0]), np.array([True]), dt, 0.0, 1)
    events, moving = fast.events(0.0, 0)
    assert moving and events[-1].kind == GRASP_LOST and "slid 2 mm" in events[-1].message


def test_a_second_run_starts_from_clean_records(tmp_path):
    """Records and measured forces belong to one run: running the same simulator twice gives the
    same result, slip from zero and no force before the first step."""
    grasp = _block_on_floor(tmp_path, 0.3)
    sim = Simulator(grasp, dt=5e-4, contacts="frictional",
                    frictional=FrictionalSettings(lost_slip=1.0, lost_separation=1.0))
    v = np.zeros(grasp.nv)
    v[1] = 1.0
    state = sim.state(0.0, grasp.initial_configuration(), v)
    first, second = (sim.run(ZeroTorque(period=5e-4), 0.05, state0=state, progress=False)
                     for _ in range(2))
    np.testing.assert_array_equal(second.contact_records["slip_m"],
                                  first.contact_records["slip_m"])
    np.testing.assert_array_equal(second.forces[0], 0.0)
    assert [e.kind for e in second.events] == [e.kind for e in first.events] == [SLIP] * 4
    assert second.contact_records["solver_unconverged"][-1, 0] == 0.0


class _DesignFails:
    """A controller whose internal-force design fails from 5 ms on (zero torque before)."""

    period = 1e-3

    def reset(self, state):
        self.M = state.grasp.M

    def __call__(self, t, state, f_measured):
        if t >= 0.005:
            raise InfeasibleInternalForces([0], t, [-0.1, 0.2, 0.3, 0.4])
        return np.zeros(self.M)

    def report(self):
        return {}


def test_a_controller_without_a_design_ends_a_frictional_run_cleanly(tmp_path):
    """With unilateral contacts, a controller that finds no internal force for its model of the
    grasp ends the run with a grasp_lost event that says so; with the paper's bilateral contacts
    (its model is the plant) the error is raised."""
    grasp = _block_on_floor(tmp_path, 0.3)
    sim = Simulator(grasp, dt=1e-3, contacts="frictional")
    result = sim.run(_DesignFails(), 0.02, state0=sim.state(0.0, grasp.initial_configuration(),
                                                            np.zeros(grasp.nv)), progress=False)
    assert result.stopped_early and result.t[-1] == pytest.approx(0.005)
    assert result.events[-1].kind == GRASP_LOST
    assert "found no internal force" in result.events[-1].message
    with pytest.raises(InfeasibleInternalForces):
        Simulator(grasp, dt=1e-3).run(_DesignFails(), 0.02, progress=False)
