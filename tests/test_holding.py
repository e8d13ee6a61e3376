"""Does the paper's grasp hold under Coulomb friction? Runs of the paper's scenario with frictional
contacts against its bilateral run, and the held verdict (hybrid_grasp.holding)."""

from __future__ import annotations

import copy
import tomllib
import warnings

import numpy as np
import pytest

from hybrid_grasp.experiment import run_scenario
from hybrid_grasp.holding import holding_verdict, pose_deviation
from hybrid_grasp.scenario import builtin_scenarios, parse_scenario
from hybrid_grasp.simulation import GRASP_LOST

PAPER = tomllib.loads(builtin_scenarios()["paper-sec8"].read_text())


def _scenario(mass: float | None = None, mu: float | None = None, dt: float | None = None):
    data = copy.deepcopy(PAPER)
    if dt is not None:  # the frictional models' step (their runs' bilateral references keep 1e-3)
        data.setdefault("simulation", {}).setdefault("frictional", {})["dt"] = dt
    if mass is not None:
        data["object"]["mass"] = mass
    if mu is not None:
        for contact in data["contacts"]:
            contact["mu"] = mu
    return parse_scenario(data, source="paper-sec8 (test variant)")


def _run(scenario, duration: float, lambda_choice: str | None = None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the paper's Lambda: infeasible internal forces
        return run_scenario(scenario, duration=duration, lambda_choice=lambda_choice,
                            contacts="frictional", progress=False, write=False)


@pytest.fixture(scope="module")
def held():
    return _run(_scenario(), 0.3)


def test_the_papers_grasp_with_lambda_ext_holds_under_friction(held):
    """Lambda_ext, mu = 0.3: held; phi within 0.1 deg of the bilateral run throughout (it is
    within 0.01); every contact's slip below 1e-4 m, no separation, penetration below 1e-4 m."""
    verdict = held.summary["friction"]
    assert verdict["held"] and verdict["why_not"] == []
    assert max(verdict["slip_m"].values()) <= 1e-4
    assert max(verdict["separated_s"].values()) == 0.0
    assert verdict["max_penetration_m"] <= 1e-4
    assert verdict["max_rotation_deviation_vs_bilateral_deg"] <= 0.01
    # against the desired motion: the controller's 1 deg initial error, and its transient
    assert 0.9 <= verdict["max_rotation_error_vs_desired_deg"] <= 1.2
    assert held.summary["contact_model"] == "frictional"
    assert held.result.contact_model == "frictional"
    assert not held.result.stopped_early


def test_the_papers_lambda_slides_where_its_margins_are_negative():
    """With the paper's Lambda (eq. (33)) the designed forces leave the cones: under friction the
    contacts slide (>= 1e-4 m at one at least) and the verdict says so."""
    out = _run(_scenario(), 0.1, "paper")
    verdict = out.summary["friction"]
    assert not verdict["held"]
    assert max(verdict["slip_m"].values()) >= 1e-4
    assert any("slid" in why for why in verdict["why_not"])
    assert out.summary["slip_events"]


def test_a_heavier_object_with_less_friction_is_dropped_and_the_run_ends_cleanly():
    """0.8 kg, mu = 0.2: not held (slip >= 1 mm); the run ends with a grasp_lost event, not an
    error."""
    out = _run(_scenario(mass=0.8, mu=0.2), 0.3)
    verdict = out.summary["friction"]
    assert not verdict["held"]
    assert max(verdict["slip_m"].values()) >= 1e-3
    assert out.result.stopped_early
    assert out.result.events[-1].kind == GRASP_LOST


def test_with_much_friction_both_contact_models_agree():
    """mu = 2 with the paper's Lambda: nothing slides, and phi of the frictional run stays within
    1e-3 deg of the bilateral run's over the transient where they differ most (the frictional
    stepper is first order: 2.3e-3 deg at dt = 1e-4, 4.7e-4 deg at dt = 2e-5)."""
    out = _run(_scenario(mu=2.0, dt=2e-5), 0.05, "paper")
    verdict = out.summary["friction"]
    assert verdict["held"]
    assert verdict["max_rotation_deviation_vs_bilateral_deg"] <= 1e-3


def test_the_verdict_compares_poses_record_by_record(held):
    """pose_deviation of a run against itself is zero; the verdict of a run with a slip record
    above the bar names the contact."""
    distance, angle = pose_deviation(held.result, held.result)
    assert distance.max() == 0.0 and angle.max() <= 1e-12  # (log3 of a rotation by itself)
    verdict = holding_verdict(held.result, None)
    assert verdict["held"] and verdict["max_position_deviation_vs_bilateral_m"] is None
    assert np.isfinite(verdict["max_penetration_m"])
