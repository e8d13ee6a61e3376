"""The compiled core against the readable reference: the bilateral dynamics of every test grasp.

``hybrid_grasp.simulation.compiled`` (C++) and ``hybrid_grasp.simulation.bilateral_dynamics``
(Python) perform the same operations on the same Pinocchio model, so they agree to round-off:
every quantity is held to 1e-12 relative (to the largest entry of the reference's value, or of
the state's speed scale for velocities: a grasp that cannot move has velocities of round-off
size), on every grasp of the problem registry: planar, spatial, hyperstatic, redundant, locked
(30 joints, 40 contacts), and hands with spherical, continuous and prismatic joints. The states
are moving states on the constraint (the projection then corrects the integrator's truncation
error) and, where the constraint rows are independent, random states off it (a hyperstatic
grasp's constraint cannot be met from an arbitrary configuration: its damped KKT solve then
amplifies round-off by 1 / proximal_mu in both implementations alike).
"""

from __future__ import annotations

import tempfile

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from scipy.linalg import null_space

from hybrid_grasp.exceptions import ConfigurationError, SimulationError
from hybrid_grasp.problems import PROBLEMS, load_problem
from hybrid_grasp.simulation import Simulator, ZeroTorque
from hybrid_grasp.simulation.bilateral_dynamics import BilateralDynamics
from hybrid_grasp.simulation.compiled import CompiledBilateralDynamics
from tests.random_grasps import hybrid_grasp_of, random_grasps

# The moving states start from a twist about z, projected onto what each grasp allows.
pytestmark = pytest.mark.filterwarnings("ignore:initial object_twist:UserWarning")

RTOL = 1e-12
#: The speed of the moving states: the object's requested twist about z [rad/s], the scale of
#: their velocities.
TWIST = 0.5


def close(compiled: np.ndarray, reference: np.ndarray, rtol: float = RTOL,
          floor: float = 0.0) -> bool:
    """|compiled - reference|_inf <= rtol * max(|reference|_inf, floor)."""
    compiled, reference = np.asarray(compiled), np.asarray(reference)
    assert compiled.shape == reference.shape
    scale = max(float(np.abs(reference).max(initial=0.0)), floor, 1e-300)
    return float(np.abs(compiled - reference).max(initial=0.0)) <= rtol * scale


def _pair(grasp, integrator: str, proximal_mu: float | None = None):
    return (BilateralDynamics(grasp, proximal_mu, None, integrator),
            CompiledBilateralDynamics(grasp, proximal_mu, None, integrator))


def _independent(grasp) -> bool:
    """Whether the constraint rows are independent (not hyperstatic): then lambda is unique."""
    return bool(np.linalg.matrix_rank(grasp.initial_state().A_O) == grasp.L * grasp.d)


def _multiplier_rtol(dynamics: BilateralDynamics, q: np.ndarray) -> float:
    """RTOL, or eps x cond(K) where that is larger: K = A M^-1 A^T on Im A, the Delassus
    operator whose solve gives lambda; no two implementations of that solve agree more closely
    (cond(K) is about 5e5 on the Allegro grasps with 8 and 12 contacts, below 1e4 elsewhere)."""
    M = pin.crba(dynamics.model, dynamics.data, q)
    M = np.triu(M) + np.triu(M, 1).T
    A = pin.getConstraintsJacobian(dynamics.model, dynamics.data, dynamics.models,
                                   dynamics.datas)
    eigenvalues = np.linalg.eigvalsh(A @ np.linalg.solve(M, A.T))
    eigenvalues = eigenvalues[eigenvalues > 1e-9 * eigenvalues[-1]]
    return max(RTOL, np.finfo(float).eps * eigenvalues[-1] / eigenvalues[0])


def _states(grasp, seed: int):
    """(q, v, tau): a moving state on the constraint, and one off it where the constraint rows
    are independent (q0 moved by a random tangent step, a random v), with random torques."""
    rng = np.random.default_rng(seed)
    twist = np.zeros(grasp.D)
    twist[-1] = TWIST
    moving = Simulator(grasp, backend="python").initial_state(twist)
    states = [(moving.q, moving.v, rng.normal(size=grasp.nv))]
    if _independent(grasp):
        q = pin.integrate(grasp.model, grasp.initial_configuration(),
                          1e-3 * rng.normal(size=grasp.nv))
        states.append((q, 0.1 * rng.normal(size=grasp.nv), rng.normal(size=grasp.nv)))
    return states


@pytest.fixture(scope="module", params=list(PROBLEMS))
def grasp(request):
    return load_problem(request.param)


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_compiled_dynamics_equal_the_reference(grasp, integrator):
    """Accelerations, multipliers (least-norm ones on a hyperstatic grasp: unique too), frames,
    a step, a projection, hold and two steps."""
    reference, compiled = _pair(grasp, integrator)
    for q, v, tau in _states(grasp, 1):
        a = reference.accelerations(q, v, tau)
        assert close(compiled.accelerations(q, v, tau), a)
        assert close(compiled.lambda_c, reference.lambda_c)
        assert close(compiled.constraint_rotations(), reference.constraint_rotations())
        assert close(compiled.object_rotation(), reference.object_rotation())
        speed = max(float(np.abs(v).max()), TWIST)
        stepped = reference.step(q, v, tau, a, 1e-4)
        q_c, v_c = compiled.step(q, v, tau, a, 1e-4)
        assert close(q_c, stepped[0]) and close(v_c, stepped[1], floor=speed)
        q_c, v_c, a_c, lam_c = compiled.project(*stepped, tau)
        q_r, v_r, a_r, lam_r = reference.project(*stepped, tau)
        assert close(q_c, q_r) and close(v_c, v_r, floor=speed) and close(a_c, a_r)
        assert close(lam_c, lam_r)
        # hold, then two steps (the first reusing the held accelerations, the second the
        # first's); the multipliers compared at the same state
        for dynamics in (reference, compiled):
            dynamics.hold(q, v, tau)
        assert close(compiled.latest_lambda, reference.latest_lambda)
        state_c = state_r = (q, v)
        for _ in range(2):
            *state_c, within_c = compiled.advance(*state_c, tau, 1e-4)
            *state_r, within_r = reference.advance(*state_r, tau, 1e-4)
            assert within_c and within_r
            assert close(state_c[0], state_r[0]) and close(state_c[1], state_r[1], floor=speed)
            for dynamics in (reference, compiled):
                dynamics.accelerations(*state_r, tau)
            assert close(compiled.lambda_c, reference.lambda_c,
                         _multiplier_rtol(reference, state_r[0]))
        # a new torque from the latest state: its accelerations must not be reused
        tau_new = tau + 1.0
        state_c = compiled.advance(*state_c, tau_new, 1e-4)
        state_r = reference.advance(*state_r, tau_new, 1e-4)
        assert close(state_c[1], state_r[1], floor=speed)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(structure=random_grasps(kinds=("generic", "redundant", "hyperstatic", "pivot", "active")))
def test_compiled_dynamics_equal_the_reference_on_random_hands(structure):
    """Random hands the registry does not have (random axes, offsets, fingers and contacts,
    tests/random_grasps.py), planar and spatial: at q = 0 with a random velocity in ker A_O and
    random torques, the accelerations, the multipliers and one step with its projection."""
    with tempfile.TemporaryDirectory() as folder:
        grasp = hybrid_grasp_of(structure, folder)
    rng = np.random.default_rng(0)
    q = grasp.initial_configuration()
    kin = grasp.initial_state()
    x = null_space(kin.A_O) @ rng.normal(size=null_space(kin.A_O).shape[1])
    v = grasp.velocity(grasp.object_pose0, x[: grasp.M], x[grasp.M:])
    tau = rng.normal(size=grasp.nv)
    reference, compiled = _pair(grasp, "rk4")
    speed = max(float(np.abs(v).max()), 1.0)
    a = reference.accelerations(q, v, tau)
    assert close(compiled.accelerations(q, v, tau), a)
    assert close(compiled.lambda_c, reference.lambda_c, _multiplier_rtol(reference, q))
    q_r, v_r = reference.step(q, v, tau, a, 1e-4)
    q_c, v_c = compiled.step(q, v, tau, a, 1e-4)
    assert close(q_c, q_r) and close(v_c, v_r, floor=speed)
    projected_c = compiled.project(q_r, v_r, tau)
    projected_r = reference.project(q_r, v_r, tau)
    assert close(projected_c[0], projected_r[0])
    assert close(projected_c[1], projected_r[1], floor=speed)
    assert close(projected_c[2], projected_r[2])


def _run(grasp, backend: str, perturbation: float = 0.0):
    """100 steps (RK4, dt = 1e-4 s, zero torque) from a moving state (its v scaled by
    1 + perturbation)."""
    sim = Simulator(grasp, backend=backend)
    twist = np.zeros(grasp.D)
    twist[-1] = TWIST
    start = sim.initial_state(twist)
    return sim.run(ZeroTorque(period=1e-3), 0.01,
                   sim.state(0.0, start.q, start.v * (1.0 + perturbation)))


def _events(result):
    return [(e.kind, e.step, e.contact) for e in result.events]


def test_compiled_runs_equal_the_reference(grasp):
    """A run's records agree to 1e-12 relative (velocities relative to the requested speed at
    least), or to 10 times the reference's own sensitivity to round-off where that is larger
    (the reference differs from itself when its initial v is scaled by 1 + 1e-15). Events are
    compared where such a perturbation leaves the reference's events as they are (a contact
    whose margin sits at zero flickers in and out of slip)."""
    reference, compiled = _run(grasp, "python"), _run(grasp, "compiled")
    perturbed = _run(grasp, "python", 1e-15)
    for name, floor in (("q", 0.0), ("v", TWIST), ("forces", 0.0)):
        r, c, p = (getattr(x, name) for x in (reference, compiled, perturbed))
        scale = max(float(np.abs(r).max()), floor)
        sensitivity = float(np.abs(p - r).max())
        assert float(np.abs(c - r).max()) <= max(RTOL * scale, 10.0 * sensitivity), name
    if _events(perturbed) == _events(reference):
        assert _events(compiled) == _events(reference)


def test_the_compiled_core_rejects_what_the_reference_rejects():
    """Wrong sizes raise in both (ValueError: Pinocchio's size checks, the core's own for the
    step's a1); asking for the latest multipliers before any state was held is a
    SimulationError in both."""
    grasp = load_problem("paper")
    q, v, tau = _states(grasp, 2)[-1]
    for dynamics in _pair(grasp, "rk4"):
        with pytest.raises(ValueError):
            dynamics.accelerations(q[:-1], v, tau)
        with pytest.raises(ValueError):
            dynamics.step(q, v, tau, np.zeros(grasp.nv + 1), 1e-4)
        with pytest.raises(SimulationError, match="no state held"):
            _ = dynamics.latest_lambda
    with pytest.raises(ConfigurationError, match="backend"):
        Simulator(grasp, backend="fortran")


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_a_failed_kkt_factorisation_is_named_by_both(backend):
    """The mixed-joint chain's 6 contacts give 18 rows of rank 11: at proximal_mu = 1e-12 the
    KKT factorisation fails (NaN) after a few steps under random torques; the step that
    produced the NaN is named, with the cause and the way out. At the default (1e-9 on a
    hyperstatic grasp) it runs."""
    grasp = load_problem("mixed-joint")
    sim = Simulator(grasp, backend=backend, integrator="euler", proximal_mu=1e-12)
    state = sim.initial_state()
    tau = np.random.default_rng(1).normal(size=grasp.M)
    with pytest.raises(SimulationError, match=r"non-finite state .*hyperstatic \(rank A_O = "
                                              r"11 < Ld = 18\), and proximal_mu = 1e-12 .*"
                                              r"the default is 1e-9"):
        for _ in range(50):
            state = sim.step(state, tau)
    sim = Simulator(grasp, backend=backend, integrator="euler")
    state = sim.initial_state()
    for _ in range(50):
        state = sim.step(state, tau)
    assert sim.constraint_violation(state)[0] < 1e-12


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_a_runaway_step_is_named_by_both(backend):
    """A torque too large for the hand: the step leaves |v| > RUNAWAY_SPEED, unprojected, and
    the simulator names the step and the time."""
    grasp = load_problem("paper")
    sim = Simulator(grasp, backend=backend)
    with pytest.raises(SimulationError, match=r"step 1 \(t = 0.000100 s\): runaway state"):
        sim.step(sim.initial_state(), np.full(grasp.M, 1e12))
