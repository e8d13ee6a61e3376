"""The library's simulator against MuJoCo on the same models, side by side (RK4, dt = 1e-4 s).

Problem: is one step of the library's simulator (proximal constrained dynamics, Lie-group RK4,
projection) competitive with MuJoCo's RK4 step on the same mechanism? Strategy: for the paper's
planar hand and the Allegro grasp with 8 contacts, build the MuJoCo twin from the grasp itself
(:mod:`hybrid_grasp.simulation.mujoco_peer`: same kinematics and inertias, contacts as
``connect`` equalities, collisions and gravity off), start both from the same consistent passive
state (the object turning at 1 rad/s, tau = 0), and time one step of each in the same pytest
run. The library's figure runs first; the MuJoCo benchmark stores the ratio (ours / MuJoCo,
medians) in both ``extra_info``. Accuracy (constraint violation, energy drift over 1 s) is
``compare_mujoco.py``'s job.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip(
    "mujoco", reason="MuJoCo is the optional peer: pip install -e '.[bench]' to compare with it"
)

from scenes import setup, unit_constraint_dynamics  # noqa: E402
from timing import median_of, pedantic  # noqa: E402

from hybrid_grasp import load_scenario  # noqa: E402
from hybrid_grasp.experiment import build_controller  # noqa: E402
from hybrid_grasp.scenario import (  # noqa: E402
    closed_scenario,
    load_closing_problem,
    parse_scenario,
)
from hybrid_grasp.simulation import Simulator  # noqa: E402
from hybrid_grasp.simulation.frictional import FrictionalContacts  # noqa: E402
from hybrid_grasp.simulation.mujoco_peer import (  # noqa: E402  (needs mujoco)
    FRICTIONAL_PEER,
    MujocoPeer,
)

CLOSING = Path(__file__).parents[1] / "scenarios" / "closing"

#: The scenes built in both simulators.
PEER_SCENES = ("paper", "allegro-8")
ROUNDS = {"rounds": 400, "warmup_rounds": 50}

#: Library figures of this run, by scene: median [s] and the benchmark's extra_info.
_OURS: dict[str, dict] = {}


@pytest.mark.parametrize("key", PEER_SCENES)
def test_peer_step_hybrid_grasp(benchmark, key):
    benchmark.group = f"peer-rk4-{key}"
    s = setup(key, gravity=False)
    pedantic(benchmark, s.passive_stepper(), **ROUNDS, **s.sizes(), engine="hybrid_grasp",
             dt=s.simulators["rk4"].dt)
    _OURS[key] = {"median_s": median_of(benchmark), "extra_info": benchmark.extra_info}


@pytest.mark.parametrize("key", PEER_SCENES)
def test_peer_step_floor(benchmark, key):
    """One constraintDynamics call on the scene (the core's accelerations at its state, gravity
    off): an RK4 step makes four, so four of these are the floor of the library's step."""
    benchmark.group = f"peer-rk4-{key}"
    pedantic(benchmark, unit_constraint_dynamics(key, gravity=False), **ROUNDS,
             calls_per_rk4_step=4)
    _OURS.setdefault(key, {})["call_s"] = median_of(benchmark)


@pytest.mark.parametrize("key", PEER_SCENES)
def test_peer_step_mujoco(benchmark, key):
    benchmark.group = f"peer-rk4-{key}"
    s = setup(key, gravity=False)
    peer = MujocoPeer(s.grasp)
    peer.set_state(s.state)
    model = peer.model
    integrator = mujoco.mjtIntegrator(model.opt.integrator).name
    pedantic(benchmark, peer.step, **ROUNDS, **s.sizes(), engine=f"mujoco {mujoco.__version__}",
             dt=float(model.opt.timestep), integrator=integrator,
             solref=list(peer.settings.solref), solimp=list(peer.settings.solimp))
    ours, theirs = _OURS.get(key, {}).get("median_s"), median_of(benchmark)
    if ours is not None and theirs:
        ratio = ours / theirs
        benchmark.extra_info["ratio_ours_over_mujoco"] = ratio
        _OURS[key]["extra_info"]["ratio_ours_over_mujoco"] = ratio
    call = _OURS.get(key, {}).get("call_s")
    if call is not None and theirs:  # four constraintDynamics calls against MuJoCo's step
        benchmark.extra_info["floor_ratio_over_mujoco"] = 4 * call / theirs
    peer.refresh()
    assert peer.separation() < 1e-4


#: The grasps stepped with frictional contacts: the paper's, and the Allegro hand closed on a box
#: (scenarios/closing/allegro-box.toml: 9 contacts found, box patches among them).
FRICTIONAL_SCENES = ("paper", "allegro-box")
FRICTIONAL_ROUNDS = {"rounds": 300, "warmup_rounds": 30}
_OURS_FRICTIONAL: dict[str, dict] = {}


def _frictional_scene(key: str):
    """(grasp, whole-model q, v, the controller's first torque (nv,)) of a frictional scene."""
    if key == "paper":
        scenario = load_scenario("paper-sec8")
    else:
        problem = load_closing_problem(CLOSING / f"{key}.toml")
        closed = problem.close()
        scenario = parse_scenario(closed_scenario(problem, closed.q, closed.contacts),
                                  source=f"{key} (closed)")
    grasp = scenario.grasp()
    controller = build_controller(scenario, grasp)
    sim = Simulator(grasp, contacts="frictional")
    state = sim.initial_state()
    controller.reset(state)
    tau = np.zeros(grasp.nv)
    tau[: grasp.M] = controller(0.0, state, np.zeros(grasp.Ld))
    return grasp, state.q.copy(), state.v.copy(), tau


@pytest.mark.parametrize("key", FRICTIONAL_SCENES)
def test_frictional_step_hybrid_grasp(benchmark, key):
    """One step of the library's frictional contact model (contacts from geometry, Delassus,
    ADMM, update) under the controller's first torque, dt = 1e-4 s."""
    benchmark.group = f"frictional-step-{key}"
    grasp, q, v, tau = _frictional_scene(key)
    plant = FrictionalContacts(grasp)
    state = [q, v]

    def step():
        state[0], state[1] = plant.step(state[0], state[1], tau, 1e-4)

    pedantic(benchmark, step, **FRICTIONAL_ROUNDS, engine="hybrid_grasp", contacts=grasp.L)
    _OURS_FRICTIONAL[key] = {"median_s": median_of(benchmark),
                             "extra_info": benchmark.extra_info}


@pytest.mark.parametrize("key", FRICTIONAL_SCENES)
def test_frictional_step_mujoco(benchmark, key):
    """One ``mj_step`` of the MuJoCo peer on the same shapes (its own collision detection,
    elliptic cones, implicitfast), same torque and dt."""
    benchmark.group = f"frictional-step-{key}"
    grasp, q, v, tau = _frictional_scene(key)
    peer = MujocoPeer(grasp, dataclasses.replace(FRICTIONAL_PEER, timestep=1e-4))
    peer.set_qv(q, v)
    pedantic(benchmark, lambda: peer.step(tau[: grasp.M]), **FRICTIONAL_ROUNDS,
             engine=f"mujoco {mujoco.__version__}", contacts=grasp.L)
    ours, theirs = _OURS_FRICTIONAL.get(key, {}).get("median_s"), median_of(benchmark)
    if ours is not None and theirs:
        ratio = ours / theirs
        benchmark.extra_info["ratio_ours_over_mujoco"] = ratio
        _OURS_FRICTIONAL[key]["extra_info"]["ratio_ours_over_mujoco"] = ratio
