"""The ``hybrid-grasp`` command line: ``analyze``, ``run`` and ``scenarios``."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from .closure import decompose
from .exceptions import HybridGraspError
from .scenario import DEFAULT_SCENARIO, builtin_scenarios, load_scenario


def _matrix_text(name: str, A: np.ndarray) -> str:
    rows = "\n".join("  [" + ", ".join(f"{x: .6f}" for x in row) + "]" for row in A)
    return f"{name} ({A.shape[0]} x {A.shape[1]}):\n{rows}"


def analysis_report(source: str | None) -> dict:
    """The ``analyze --json`` object for a scenario: J, G_O, contacts, sizes and the decomposition."""
    scenario = load_scenario(source)
    grasp = scenario.grasp()
    kin = grasp.kinematics(scenario.q0)
    dec = decompose(kin.J, kin.G_O)
    report = {
        "scenario": scenario.name,
        "D": grasp.D,
        "d": grasp.d,
        "M": grasp.M,
        "L": grasp.L,
        "J": kin.J.tolist(),
        "G_O": kin.G_O.tolist(),
        "contacts": grasp.contact_table(),
    }
    report.update(dec.to_dict())
    return report


def cmd_analyze(args: argparse.Namespace) -> int:
    if args.json:
        print(json.dumps(analysis_report(args.scenario), indent=2))
        return 0
    scenario = load_scenario(args.scenario)
    grasp = scenario.grasp()
    kin = grasp.kinematics(scenario.q0)
    print(f"Scenario {scenario.name}: {scenario.description}")
    print(f"hand {scenario.hand.urdf_path.name if scenario.hand.urdf_path else '?'} "
          f"({grasp.mode}, D = {grasp.D}, d = {grasp.d}, M = {grasp.M}), {grasp.L} contacts:")
    for row in grasp.contact_table():
        print(f"  {row['name']:>6} on {row['link']:<20} point {np.round(row['point'], 6).tolist()} "
              f"normal {np.round(row['normal'], 6).tolist()} mu {row['mu']}")
    print(_matrix_text("J", kin.J))
    print(_matrix_text("G_O", kin.G_O))
    print(decompose(kin.J, kin.G_O).summary())
    return 0


def cmd_scenarios(args: argparse.Namespace) -> int:
    for name, path in builtin_scenarios().items():
        scenario = load_scenario(path)
        marker = " (default)" if name == DEFAULT_SCENARIO else ""
        print(f"{name}{marker}: {scenario.description}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hybrid-grasp",
        description="Analyse, control and simulate grasps under hybrid active/passive closure.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    analyze = sub.add_parser("analyze", help="print J, G_O and the closure decomposition")
    analyze.add_argument("scenario", nargs="?", default=None,
                         help=f"built-in name or TOML path (default {DEFAULT_SCENARIO})")
    analyze.add_argument("--json", action="store_true", help="print one JSON object")
    analyze.set_defaults(func=cmd_analyze)
    scenarios = sub.add_parser("scenarios", help="list the built-in scenarios")
    scenarios.set_defaults(func=cmd_scenarios)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except HybridGraspError as exc:
        print(f"hybrid-grasp: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
