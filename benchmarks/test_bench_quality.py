"""Benchmarks of the quality measures and of one batch row, on sampled grasps.

Problem: how long does one grasp of a dataset take, and where does the time go? Strategy: on
rows of ``hybrid-grasp sample``'s seed 0 (row 0: the Allegro hand closed on a box, 6 contacts;
row 3: a perturbed paper grasp), time

* ``batch-row``: ``analyse_row`` with the ``fast`` and the ``epsilon`` measure sets (reading the
  row, building its grasp and rest design, the measures), what a batch worker does per row;
* ``mu-star``: one ``mu_star`` search (statics) on the row's rest design;
* ``wrench-space``: the L1 wrench space (``wrench_space``: the edge wrenches' hull, G_O's
  singular values).

A batch on the 2-core machine reaches 500 grasps/s when a fast row takes 4 ms, and 50 grasps/s
with epsilon when such a row takes 40 ms (``report.py`` prints both targets).
"""

from __future__ import annotations

import warnings

import pytest
from timing import pedantic

from hybrid_grasp.batch import BatchSettings, analyse_row
from hybrid_grasp.internal_forces import InternalForceOptimizer
from hybrid_grasp.quality import QualitySettings, mu_star, rest_design, wrench_space
from hybrid_grasp.sampling import sample_row
from hybrid_grasp.scenario import parse_scenario_grasp

#: The sampled rows: name -> row of seed 0.
ROWS = {"allegro-box": 0, "paper": 3}


def _row(name: str) -> dict:
    return {"id": name, "scenario": sample_row(ROWS[name])}


def _design(name: str):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scenario, grasp = parse_scenario_grasp(_row(name)["scenario"], hands={})
        design = rest_design(grasp, grasp.q0, grasp.object_pose0, "ext",
                             InternalForceOptimizer(scenario.internal_forces, fallback=True,
                                                    qp_solver="clarabel"))  # (as a batch row)
    return grasp, design


@pytest.mark.benchmark(group="batch-row")
@pytest.mark.parametrize("measures", ["fast", "epsilon"])
@pytest.mark.parametrize("name", list(ROWS))
def test_batch_row(benchmark, name, measures):
    """One dataset row as a batch worker analyses it (its hand cached, as in a chunk)."""
    row, settings, hands = _row(name), BatchSettings(measures=measures), {}
    result = pedantic(benchmark, lambda: analyse_row(0, row, "bench", settings, hands),
                      rounds=40, warmup_rounds=3, contacts=len(row["scenario"]["contacts"]))
    assert result["status"] == "ok"


@pytest.mark.benchmark(group="mu-star")
@pytest.mark.parametrize("name", list(ROWS))
def test_mu_star(benchmark, name):
    grasp, design = _design(name)
    settings = QualitySettings(directions=0)
    found = pedantic(benchmark, lambda: mu_star(design.grasp_state, None, design.w_O, settings),
                     rounds=40, warmup_rounds=3, contacts=grasp.L)
    assert 0.0 <= found < settings.mu_max


@pytest.mark.benchmark(group="wrench-space")
@pytest.mark.parametrize("name", list(ROWS))
def test_wrench_space(benchmark, name):
    grasp, design = _design(name)
    settings = QualitySettings()
    space = pedantic(benchmark, lambda: wrench_space(grasp, design.grasp_state,
                                                     grasp.object_pose0, design.dec.rtol,
                                                     settings),
                     rounds=40, warmup_rounds=3,
                     edges=design.grasp_state.normals.shape[0] * settings.facets)
    assert space.epsilon_l1 > 0.0
