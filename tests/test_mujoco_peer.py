"""The MuJoCo peer (hybrid_grasp.simulation.mujoco_peer): state transfer, the frictional twin
against closed-form mechanics, and its verdict on the paper's grasp next to the library's."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest

from hybrid_grasp.experiment import build_controller
from hybrid_grasp.holding import holding_verdict
from hybrid_grasp.simulation import ConstantTorque, FrictionalSettings, Simulator
from hybrid_grasp.simulation.mujoco_peer import FRICTIONAL_PEER, MujocoPeer
from tests.test_frictional import G, _block_on_floor, _pinch
from tests.test_holding import _scenario

pytest.importorskip("mujoco")


@pytest.mark.parametrize("name", ["paper", "spatial"])
def test_states_go_to_mujoco_and_back_unchanged(tmp_path, name):
    """(q, v) -> qpos / qvel -> (q, v) is the identity (to 1e-12) on a planar and a spatial
    grasp with a moving, rotated object."""
    if name == "paper":
        grasp = _scenario().grasp()
    else:
        grasp = _block_on_floor(tmp_path, 0.5)
    peer = MujocoPeer(grasp, FRICTIONAL_PEER)
    rng = np.random.default_rng(3)
    hand_q, pose = grasp.split(grasp.initial_configuration())
    turn = pin.utils.rotate("z", 0.3) if name == "paper" else pin.exp3(rng.normal(size=3))
    moved = pin.SE3(turn, np.zeros(3)) * pose
    q = grasp.configuration(hand_q + 0.01, moved)
    v = rng.normal(size=grasp.nv)
    peer.set_qv(q, v)
    q_back, v_back = peer.qv()
    np.testing.assert_allclose(grasp.split(q_back)[1].homogeneous, moved.homogeneous,
                               atol=1e-12)
    np.testing.assert_allclose(q_back[: grasp.hand.nq], q[: grasp.hand.nq], atol=0)
    np.testing.assert_allclose(v_back, v, atol=1e-12)


def test_mujoco_holds_a_resting_block_with_its_weight(tmp_path):
    """The block at rest on the floor: MuJoCo's contact forces, read as the library reads them
    (on the object, world axes), carry its weight (to 1e-3 relative: soft contacts)."""
    grasp = _block_on_floor(tmp_path, 0.5)
    sim = Simulator(grasp, dt=1e-4, contacts="mujoco")
    result = sim.run(ConstantTorque([0.0], period=1e-3), 0.05, progress=False)
    np.testing.assert_allclose(result.forces[-1].sum(axis=0), [0.0, 0.0, 1.0 * G], rtol=1e-3,
                               atol=1e-6)


@pytest.mark.parametrize("ratio", [0.98, 1.02])
def test_mujoco_squeezes_the_block_like_the_closed_form(tmp_path, ratio):
    """The pinch of tests/test_frictional.py in MuJoCo: held iff F > m g / (2 mu), within 2 %."""
    mu, m = 0.5, 0.2
    force = ratio * m * G / (2 * mu)
    grasp = _pinch(tmp_path, mu)
    sim = Simulator(grasp, dt=1e-4, contacts="mujoco",
                    frictional=FrictionalSettings(lost_slip=1.0, lost_separation=1.0))
    result = sim.run(ConstantTorque([force, force], period=1e-3), 0.2, progress=False)
    drop = -result.object_pose[-1, 2]
    if ratio > 1.0:
        assert drop <= 1e-5
    else:
        assert drop == pytest.approx((G - 2 * mu * force / m) * 0.2**2 / 2, rel=0.02)


@pytest.mark.parametrize(("lambda_choice", "mass", "mu", "held"), [
    (None, None, None, True), ("paper", None, None, False)])
def test_mujoco_and_the_library_agree_on_the_papers_grasp(lambda_choice, mass, mu, held):
    """The same controller drives the library's frictional model and MuJoCo's; both say held
    with Lambda_ext and not held with the paper's Lambda."""
    scenario = _scenario(mass=mass, mu=mu)
    results = {}
    for model in ("bilateral", "frictional", "mujoco"):
        grasp = scenario.grasp()
        controller = build_controller(scenario, grasp, lambda_choice=lambda_choice)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            results[model] = Simulator(grasp, contacts=model).run(controller, 0.1,
                                                                 progress=False)
    verdicts = [holding_verdict(results[m], results["bilateral"])["held"]
                for m in ("frictional", "mujoco")]
    assert verdicts == [held, held]
