"""Benchmarks of the library's layers on every scene, through the public API, after a warm-up.

Problem: how long does each layer of a control loop take, and how does it grow with the hand and
the contact set? Strategy: for each scene of :mod:`scenes` (the paper's planar hand, the Allegro
hand with 4, 8 and 12 contacts, a synthetic 30-joint / 40-contact hand), time

* ``unit``: one ``pinocchio.constraintDynamics`` call on the paper's closed chain (hand + planar
  object, three point constraints), the unit every other figure is reported in;
* ``contact-layer``: ``grasp.state(q, object_pose)`` (J, G_O, contact frames; eqs. (2)-(4));
* ``decompose``: ``decompose(J, G_O)`` (the subspaces of Sec. IV-VI), on the readable reference
  and on the compiled core (``backend="compiled"``), and the core's own call
  (``_core.decompose``: what a compiled control step pays, without the Python API's checks and
  the conversion into a ``ClosureDecomposition``);
* ``internal-force-qp``: ``optimizer.solve`` on a prepared force map (eq. (51));
* ``control-step``: ``controller.step`` (kinematics, assembly, decomposition, law (36), online QP;
  hyperstatic grasps use the controller's least-norm choice of contact forces);
* ``simulator-step-rk4`` / ``simulator-step-euler``: ``Simulator.step`` (dt = 1e-4 s, projection
  included), advancing the state from call to call, on the compiled core (the default);
* ``simulator-step-rk4-python``: the same RK4 step on the readable Python reference
  (``backend="python"``), the figure the compiled core is measured against;
* ``paper-run``: the paper's 1 s controlled run end to end (``run_scenario``, no files);
* ``geometry``: contacts from geometry on the closed Allegro grasps (``ContactDetector.find``);
* ``closing``: closing the Allegro hand on a box and a cylinder (``close_hand``).

Each benchmark is ``benchmark.pedantic`` with warm-up rounds; ``extra_info`` carries the sizes and
the p90 / p99 tails. Run: ``pytest benchmarks --benchmark-only --benchmark-json=bench.json``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from scenes import SCENES, setup, unit_constraint_dynamics
from timing import pedantic

from hybrid_grasp import _core, decompose, load_scenario
from hybrid_grasp.closure import BACKENDS, DEFAULT_RTOL
from hybrid_grasp.contact_detection import ContactDetector
from hybrid_grasp.controller import HybridClosureController
from hybrid_grasp.experiment import run_scenario
from hybrid_grasp.internal_forces import InternalForceOptimizer
from hybrid_grasp.scenario import load_closing_problem
from hybrid_grasp.simulation import INTEGRATORS, Simulator

KEYS = tuple(SCENES)

#: Rounds of the fast benchmarks (one call per round) and of the control step.
FAST = {"rounds": 400, "warmup_rounds": 50}
CONTROL = {"rounds": 200, "warmup_rounds": 20}
#: Rounds of calls slower than SLOW_CALL_S [s] (the synthetic scene's infeasible QP and fallback).
SLOW = {"rounds": 30, "warmup_rounds": 3}
SLOW_CALL_S = 0.02


@pytest.mark.benchmark(group="unit")
def test_unit_constraint_dynamics(benchmark):
    """One constraintDynamics call of the paper's closed chain: the unit of every ratio."""
    step = unit_constraint_dynamics()
    pedantic(benchmark, step, rounds=2000, warmup_rounds=200)


@pytest.mark.benchmark(group="contact-layer")
@pytest.mark.parametrize("key", KEYS)
def test_contact_layer(benchmark, key):
    s = setup(key)
    grasp, q, pose = s.grasp, s.q, s.object_pose
    kin = pedantic(benchmark, lambda: grasp.state(q, pose), **FAST, **s.sizes())
    assert kin.J.shape == (grasp.Ld, grasp.M)


#: The ways to decompose, each returning E~_P2 (a~, D): the reference, the compiled core through
#: the Python API, and the core's own call.
DECOMPOSE = {
    "python": lambda J, G_O: decompose(J, G_O).E_P2_tilde,
    "compiled": lambda J, G_O: decompose(J, G_O, backend="compiled").E_P2_tilde,
    "core": lambda J, G_O: _core.decompose(J, G_O, DEFAULT_RTOL, True)["E_P2_tilde"],
}


@pytest.mark.benchmark(group="decompose")
@pytest.mark.parametrize("key", KEYS)
@pytest.mark.parametrize("how", list(DECOMPOSE))
def test_decompose(benchmark, how, key):
    s = setup(key)
    kin = s.grasp.state(s.q, s.object_pose)
    J, G_O, call = kin.J, kin.G_O, DECOMPOSE[how]
    E_P2 = pedantic(benchmark, lambda: call(J, G_O), **FAST, **s.sizes())
    assert E_P2.shape == (s.sizes()["a_tilde"], s.grasp.D)


@pytest.mark.benchmark(group="internal-force-qp")
@pytest.mark.parametrize("key", KEYS)
def test_internal_force_qp(benchmark, key):
    s = setup(key)
    kin = s.grasp.state(s.q, s.object_pose)
    force_map = s.force_map()
    optimizer, mu = s.optimizer, s.grasp.mu
    started = time.perf_counter()
    solution = optimizer.solve(kin, mu, force_map)
    rounds = SLOW if time.perf_counter() - started > SLOW_CALL_S else FAST
    pedantic(benchmark, lambda: optimizer.solve(kin, mu, force_map), **rounds, **s.sizes(),
             qp_variables=int(force_map.F.shape[1]), fallback=bool(solution.fallback),
             criterion=solution.criterion)


@pytest.mark.benchmark(group="control-step")
@pytest.mark.parametrize("key", KEYS)
@pytest.mark.parametrize("backend", BACKENDS)
def test_control_step(benchmark, backend, key):
    """One control step of the scene's controller: in the compiled core (the default), or the
    readable reference (the same settings and optimiser settings)."""
    s = setup(key)
    if s.controller is None:
        pytest.skip(f"{key}: the controller cannot step this grasp ({s.controller_blocker})")
    controller = s.controller
    if backend == "python":
        controller = HybridClosureController(
            controller.grasp, controller.motion, controller.settings,
            optimizer=InternalForceOptimizer(controller.optimizer.settings), backend="python")
    assert controller.compiled == (backend == "compiled")
    controller.reset()
    q, v, pose, v_O = s.q, s.v, s.object_pose, s.v_O
    f_measured = s.measured_forces()
    step = pedantic(benchmark, lambda: controller.step(0.0, q, v, pose, v_O, f_measured),
                    **CONTROL, **s.sizes(), design_mode=controller.design_mode)
    assert np.all(np.isfinite(step.tau))


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("key", KEYS)
def test_simulator_step(benchmark, key, integrator):
    benchmark.group = f"simulator-step-{integrator}"
    s = setup(key)
    sim = s.simulators[integrator]
    tau = np.zeros(s.grasp.M)
    current = [s.state]

    def one_step():
        current[0] = sim.step(current[0], tau)

    pedantic(benchmark, one_step, **FAST, **s.sizes(), dt=sim.dt, integrator=integrator)
    separation, _ = sim.constraint_violation(current[0])
    benchmark.extra_info["separation_after_m"] = separation
    assert separation < 1e-9


@pytest.mark.benchmark(group="simulator-step-rk4-python")
@pytest.mark.parametrize("key", KEYS)
def test_simulator_step_python_reference(benchmark, key):
    s = setup(key)
    sim = Simulator(s.grasp, dt=s.simulators["rk4"].dt, backend="python")
    tau = np.zeros(s.grasp.M)
    current = [s.state]

    def one_step():
        current[0] = sim.step(current[0], tau)

    pedantic(benchmark, one_step, **FAST, **s.sizes(), dt=sim.dt, integrator="rk4")


@pytest.mark.benchmark(group="paper-run")
def test_paper_run(benchmark):
    scenario = load_scenario()

    def run():
        return run_scenario(scenario, write=False, progress=False)

    out = pedantic(benchmark, run, rounds=3, warmup_rounds=1,
                   simulated_s=scenario.simulation.duration, dt=scenario.simulation.dt,
                   control_period_s=scenario.controller.period)
    benchmark.extra_info["real_time_factor"] = out.summary["real_time_factor"]
    assert out.summary["max_constraint_violation_m"] < 1e-9


CLOSING = Path(__file__).parents[1] / "scenarios" / "closing"


@pytest.mark.benchmark(group="geometry")
@pytest.mark.parametrize("name", ["allegro-box", "allegro-cylinder"])
def test_contacts_from_geometry(benchmark, name):
    """ContactDetector.find on the closed Allegro grasp (every link shape against the object)."""
    problem = load_closing_problem(CLOSING / f"{name}.toml")
    detector = ContactDetector(problem.hand, problem.object, tolerance=problem.tolerance)
    closed = problem.close(detector)
    found = pedantic(benchmark, lambda: detector.find(closed.q, problem.object.pose),
                     rounds=200, warmup_rounds=20, contacts=len(closed.contacts),
                     shapes=detector.geometry_model.ngeoms - 1)  # (the last is the object)
    assert len(found) == len(closed.contacts)


@pytest.mark.benchmark(group="closing")
@pytest.mark.parametrize("name", ["allegro-box", "allegro-cylinder"])
def test_closing_the_hand(benchmark, name):
    problem = load_closing_problem(CLOSING / f"{name}.toml")

    closed = pedantic(benchmark, problem.close, rounds=3, warmup_rounds=1)
    benchmark.extra_info["steps"] = closed.steps
    assert len(closed.contacts) >= 6
