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

import pytest

mujoco = pytest.importorskip(
    "mujoco", reason="MuJoCo is the optional peer: pip install -e '.[bench]' to compare with it"
)

from scenes import setup  # noqa: E402
from timing import median_of, pedantic  # noqa: E402

from hybrid_grasp.simulation.mujoco_peer import MujocoPeer  # noqa: E402  (needs mujoco)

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
    peer.refresh()
    assert peer.separation() < 1e-4
