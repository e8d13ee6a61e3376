"""Does MuJoCo say the same as the library about whether a grasp holds under friction?

Problem: the library's frictional contact model (Pinocchio's ADMM on the exact Coulomb problem,
contacts found by coal) decides whether a designed grasp holds; a second, independent simulator
should reach the same verdict. Strategy: perturbed variants of the paper's grasp (object mass,
friction coefficient, the choice of Lambda, the controller's gains, the initial error), each run
three times under the same controller for ``--duration`` seconds: with the paper's bilateral
contacts (the reference), with the library's frictional contacts and with MuJoCo's (the peer:
:mod:`hybrid_grasp.simulation.mujoco_peer`, its own contact detection between the same shapes,
elliptic cones); the held verdict of :func:`hybrid_grasp.holding.holding_verdict` of each
frictional run is compared. Prints one table row per variant and the agreement; ``--json``
writes them.

    python benchmarks/compare_friction.py [--duration 0.3] [--workers 2] [--json out.json]
"""

from __future__ import annotations

import argparse
import copy
import itertools
import json
import sys
import tomllib
import warnings
from concurrent.futures import ProcessPoolExecutor

try:
    import mujoco  # noqa: F401
except ImportError:  # pragma: no cover - the optional peer
    sys.exit("compare_friction.py needs MuJoCo: pip install -e '.[dev]'")

from hybrid_grasp.experiment import build_controller
from hybrid_grasp.holding import holding_verdict
from hybrid_grasp.scenario import builtin_scenarios, parse_scenario
from hybrid_grasp.simulation import Simulator

#: (mass [kg], mu) pairs, Lambda choices, gain scales and initial errors [deg] of the variants.
MASS_MU = ((0.408, 0.3), (0.408, 0.5), (0.408, 0.2), (0.6, 0.3), (0.8, 0.2), (0.8, 0.5))
LAMBDAS = ("ext", "paper")
GAINS = (1.0, 0.25)
INITIAL_ERRORS = (-1.0,)


def variants() -> list[dict]:
    """The variants, in a fixed order (24 by default), plus two initial errors of the paper's
    grasp."""
    out = [dict(mass=m, mu=mu, lambda_choice=lam, gains=g, start_deg=e)
           for (m, mu), lam, g, e in itertools.product(MASS_MU, LAMBDAS, GAINS, INITIAL_ERRORS)]
    out += [dict(mass=0.408, mu=0.3, lambda_choice="ext", gains=1.0, start_deg=e)
            for e in (-3.0, 1.0)]
    return out


def _scenario(mass: float, mu: float, gains: float, start_deg: float):
    data = copy.deepcopy(tomllib.loads(builtin_scenarios()["paper-sec8"].read_text()))
    data["object"]["mass"] = mass
    for contact in data["contacts"]:
        contact["mu"] = mu
    for key in ("K_P", "K_V", "K_I"):  # (K_P scaled by g^2, K_V by g: the same damping ratio)
        data["controller"][key] *= gains ** (2 if key == "K_P" else 1)
    data["motion"]["start"] = {"rotation_deg": start_deg}
    return parse_scenario(data, source="paper-sec8 variant")


def compare(variant: dict, duration: float) -> dict:
    """One variant's three runs and the two verdicts."""
    scenario = _scenario(variant["mass"], variant["mu"], variant["gains"], variant["start_deg"])
    results = {}
    for model in ("bilateral", "frictional", "mujoco"):
        grasp = scenario.grasp()
        controller = build_controller(scenario, grasp, lambda_choice=variant["lambda_choice"])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # infeasible designs fall back, as the CLI says
            results[model] = Simulator(grasp, contacts=model).run(controller, duration,
                                                                 progress=False)
    row = dict(variant)
    for model in ("frictional", "mujoco"):
        verdict = holding_verdict(results[model], results["bilateral"])
        row[model] = {"held": verdict["held"], "max_slip_m": max(verdict["slip_m"].values()),
                      "why_not": verdict["why_not"]}
    row["agree"] = row["frictional"]["held"] == row["mujoco"]["held"]
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=0.3, help="simulated time [s]")
    parser.add_argument("--workers", type=int, default=2, help="processes")
    parser.add_argument("--json", default=None, help="write the rows to this file")
    args = parser.parse_args(argv)
    todo = variants()
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(compare, todo, [args.duration] * len(todo)))
    print("| mass [kg] | mu | Lambda | gains | phi0 error [deg] | library | max slip [mm] "
          "| MuJoCo | max slip [mm] | agree |")
    print("|---:|---:|---|---:|---:|---|---:|---|---:|---|")
    for r in rows:
        ours, peer = r["frictional"], r["mujoco"]
        print(f"| {r['mass']:g} | {r['mu']:g} | {r['lambda_choice']} | {r['gains']:g} | "
              f"{r['start_deg']:g} | {'held' if ours['held'] else 'not held'} | "
              f"{ours['max_slip_m'] * 1e3:.3g} | {'held' if peer['held'] else 'not held'} | "
              f"{peer['max_slip_m'] * 1e3:.3g} | {'yes' if r['agree'] else 'NO'} |")
    agree = sum(r["agree"] for r in rows)
    print(f"\nagreement: {agree} / {len(rows)} ({100.0 * agree / len(rows):.0f} %)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
