"""Datasets to try batch analysis on: grasps sampled by closing a hand on random objects, and
perturbed variants of the paper's grasp.

* ``"box"``, ``"cylinder"``, ``"sphere"``: the Allegro hand of
  ``scenarios/closing/allegro-box.toml`` (open, thumb in opposition) closes on an object of that
  shape, its sides drawn uniformly (boxes 40-70 x 70-100 x 50-80 mm, cylinders 28-36 mm in
  radius and 70-100 mm long with the axis along the palm, spheres 30-40 mm in radius), placed
  against the palm with a random offset (up to +-4 mm) and a random turn about the palm's normal
  (up to +-10 deg), mass 0.1-0.4 kg, mu 0.3-0.8; the closed grasp
  (:func:`hybrid_grasp.closing.close_hand`) is the row. A closing that touches nothing is drawn
  again.
* ``"paper"``: the paper's grasp with the object's mass drawn in 0.2-0.9 kg and every mu in
  0.15-0.6.

Row k draws from ``numpy.random.default_rng((seed, k))``: the same seed gives the same dataset,
whatever the number of ``workers`` (processes) that sample it.
"""

from __future__ import annotations

import copy
import importlib.resources
import tomllib
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from . import validation
from .exceptions import ConfigurationError, HybridGraspError
from .progress import Progress
from .scenario import builtin_scenarios, closed_scenario, parse_closing_problem

#: The kinds of sampled grasps.
KINDS = ("box", "cylinder", "sphere", "paper")
_CLOSING = Path(str(importlib.resources.files("hybrid_grasp.scenarios") / "closing"
                    / "allegro-box.toml"))
#: Draws of one row before giving up on it.
MAX_TRIES = 20


def sample_grasps(count: int, *, seed: int = 0, kinds: Sequence[str] = KINDS,
                  workers: int = 1, progress: bool | None = None) -> list[dict]:
    """``count`` scenario dicts, the kinds in turn (see the module docstring), sampled on
    ``workers`` processes."""
    count = validation.integer(count, "count", minimum=1, maximum=10_000_000)
    workers = validation.integer(workers, "workers", minimum=1, maximum=4096)
    seed = validation.integer(seed, "seed", minimum=0)
    kinds = _checked_kinds(kinds)
    blocks = [range(k, min(k + BLOCK, count)) for k in range(0, count, BLOCK)]
    rows: list[dict] = []
    with Progress(count, "sampling grasps", unit="grasp", show=progress) as bar:
        if workers == 1:
            done = (_sample_block(block, seed, kinds) for block in blocks)
        else:
            from concurrent.futures import ProcessPoolExecutor

            pool = ProcessPoolExecutor(workers)
            done = pool.map(_sample_block, blocks, [seed] * len(blocks), [kinds] * len(blocks))
        for block in done:
            rows += block
            bar.update(len(rows))
        if workers > 1:
            pool.shutdown()
    return rows


def sample_row(index: int, *, seed: int = 0, kinds: Sequence[str] = KINDS) -> dict:
    """Row ``index`` of ``sample_grasps(count, seed=seed, kinds=kinds)`` (any count above it),
    sampled alone."""
    index = validation.integer(index, "index", minimum=0)
    seed = validation.integer(seed, "seed", minimum=0)
    return _sample_block(range(index, index + 1), seed, _checked_kinds(kinds))[0]


def _checked_kinds(kinds: Sequence[str]) -> tuple[str, ...]:
    kinds = tuple(kinds)
    if not kinds:
        raise ConfigurationError("kinds", kinds, f"one or more of {', '.join(KINDS)}")
    for kind in kinds:
        validation.choice(kind, "kinds", KINDS)
    return kinds


#: Rows per task of the sampling pool.
BLOCK = 25


def _sample_block(block: range, seed: int, kinds: tuple[str, ...]) -> list[dict]:
    closing = tomllib.loads(_CLOSING.read_text())
    paper = tomllib.loads(builtin_scenarios()["paper-sec8"].read_text())
    hands: dict = {}
    rows = []
    for k in block:
        rng = np.random.default_rng((seed, k))
        kind = kinds[k % len(kinds)]
        rows.append(_paper(paper, rng, k) if kind == "paper"
                    else _closed(closing, kind, rng, k, hands))
    return rows


def _paper(template: dict, rng: np.random.Generator, k: int) -> dict:
    data = copy.deepcopy(template)
    data["name"] = f"paper-{k}"
    data["object"]["mass"] = float(rng.uniform(0.2, 0.9))
    mu = float(rng.uniform(0.15, 0.6))
    for contact in data["contacts"]:
        contact["mu"] = mu
    return data


def _closed(template: dict, kind: str, rng: np.random.Generator, k: int, hands: dict) -> dict:
    for _ in range(MAX_TRIES):
        data = copy.deepcopy(template)
        data["name"] = f"allegro-{kind}-{k}"
        obj = data["object"]
        for key in ("size", "radius", "length", "rotation_deg", "axis"):
            obj.pop(key, None)
        obj["shape"] = kind
        obj["mass"] = float(rng.uniform(0.1, 0.4))
        offset = rng.uniform(-0.004, 0.004, size=3)
        if kind == "box":
            size = [float(rng.uniform(0.04, 0.07)), float(rng.uniform(0.07, 0.1)),
                    float(rng.uniform(0.05, 0.08))]
            obj["size"] = size
            centre = [0.023 + size[0] / 2, 0.0, -0.01]
        elif kind == "cylinder":
            radius = float(rng.uniform(0.028, 0.036))
            obj["radius"], obj["length"] = radius, float(rng.uniform(0.07, 0.1))
            obj["rotation_deg"] = [90.0, 0.0, 0.0]  # the axis along the palm (y)
            centre = [0.0115 + radius, 0.0, -0.01]
        else:
            radius = float(rng.uniform(0.03, 0.04))
            obj["radius"] = radius
            centre = [0.0115 + radius, 0.0, -0.01]
        obj["center_of_gravity"] = (np.array(centre) + offset).tolist()
        turn = float(rng.uniform(-10.0, 10.0))
        if kind != "sphere":
            obj["rotation_deg"] = ([90.0, 0.0, turn] if kind == "cylinder" else [0.0, 0.0, turn])
        data["geometry"]["mu"] = float(rng.uniform(0.3, 0.8))
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                problem = parse_closing_problem(data, str(_CLOSING), hands=hands)
                closed = problem.close()
        except HybridGraspError:
            continue
        if closed.contacts:
            return closed_scenario(problem, closed.q, closed.contacts)
    raise ConfigurationError("kinds", kind, f"a shape the hand closes on (no contact in "
                             f"{MAX_TRIES} draws)")
