"""Summarise a pytest-benchmark JSON file: medians, tails and the targets of the benchmark issue.

Run after the suite::

    pytest benchmarks --benchmark-only --benchmark-json=bench.json
    python benchmarks/compare_mujoco.py            # optional: accuracy against MuJoCo
    python benchmarks/report.py bench.json [--mujoco .benchmarks/mujoco_comparison.json]

Prints one markdown table of every benchmark (median, p90, p99 [us], rounds) and one of the
targets (median on the machine that ran the suite), each marked met or missed. Nothing here
asserts: timings are reported, never tested.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

#: (description, benchmark group, test name, limit [s]) of the timing targets.
TIME_TARGETS = (
    ("full control step, paper hand", "control-step", "test_control_step[compiled-paper]",
     100e-6),
    ("full control step, Allegro 8 contacts", "control-step",
     "test_control_step[compiled-allegro-8]", 500e-6),
    ("decompose, Allegro 8 contacts", "decompose", "test_decompose[python-allegro-8]", 60e-6),
    ("decompose, Allegro 8 contacts, compiled", "decompose",
     "test_decompose[compiled-allegro-8]", 60e-6),
    ("decompose, Allegro 8 contacts, the core's call", "decompose",
     "test_decompose[core-allegro-8]", 60e-6),
    ("paper's 1 s run end to end", "paper-run", "test_paper_run", 1.0),
    ("contacts from geometry, Allegro on a box", "geometry",
     "test_contacts_from_geometry[allegro-box]", 300e-6),
    ("contacts from geometry, Allegro on a cylinder", "geometry",
     "test_contacts_from_geometry[allegro-cylinder]", 300e-6),
    ("closing the Allegro hand on a box", "closing", "test_closing_the_hand[allegro-box]", 2.0),
    ("closing the Allegro hand on a cylinder", "closing",
     "test_closing_the_hand[allegro-cylinder]", 2.0),
    # a batch of 500 grasps/s (fast) and 50 grasps/s (with epsilon) on 2 cores
    ("one batch row, fast measures, Allegro on a box", "batch-row",
     "test_batch_row[allegro-box-fast]", 4e-3),
    ("one batch row, with the L1 epsilon, Allegro on a box", "batch-row",
     "test_batch_row[allegro-box-epsilon]", 40e-3),
)
#: (description, test name, limit in units of one constraintDynamics call) of the speed issue's
#: machine-independent targets.
UNIT_TARGETS = (
    ("control step, paper hand", "test_control_step[compiled-paper]", 15),
    ("control step, Allegro 4 contacts", "test_control_step[compiled-allegro-4]", 40),
    ("decompose, Allegro 8 contacts, the core's call", "test_decompose[core-allegro-8]", 10),
    ("the paper's 1 s run end to end", "test_paper_run", 80_000),
)
#: The benchmark whose median is the unit of the machine-independent figures.
UNIT = "test_unit_constraint_dynamics"
#: Largest ratio (ours / MuJoCo, median RK4 step) and smallest violation ratio (MuJoCo / ours).
STEP_RATIO_TARGET = 1.5
VIOLATION_RATIO_TARGET = 100.0


def _us(seconds: float | None) -> str:
    return "" if seconds is None else f"{seconds * 1e6:,.1f}"


def benchmark_table(benchmarks: list[dict]) -> str:
    lines = ["| group | benchmark | median [us] | p90 [us] | p99 [us] | rounds |",
             "|---|---|---:|---:|---:|---:|"]
    for b in sorted(benchmarks, key=lambda b: (b["group"] or "", b["name"])):
        info = b.get("extra_info", {})
        lines.append(
            f"| {b['group']} | {b['name']} | {_us(b['stats']['median'])} | "
            f"{_us(info.get('p90_s'))} | {_us(info.get('p99_s'))} | {b['stats']['rounds']} |"
        )
    return "\n".join(lines)


def target_table(benchmarks: list[dict], mujoco: dict | None) -> str:
    by_name = {b["name"]: b for b in benchmarks}
    unit = by_name[UNIT]["stats"]["median"] if UNIT in by_name else None
    lines = [f"| target | measured | in constraintDynamics units ({_fmt_time(unit or 0.0)}) | "
             "limit | status |", "|---|---:|---:|---:|---|"]
    for description, _group, name, limit in TIME_TARGETS:
        b = by_name.get(name)
        if b is None:
            lines.append(f"| {description} | not run | | {_fmt_time(limit)} | n/a |")
            continue
        median = b["stats"]["median"]
        status = "met" if median <= limit else "missed"
        units = f"{median / unit:,.0f}" if unit else ""
        lines.append(f"| {description} | {_fmt_time(median)} | {units} | {_fmt_time(limit)} | "
                     f"{status} |")
    for description, name, limit in UNIT_TARGETS:
        b = by_name.get(name)
        if b is None or unit is None:
            lines.append(f"| {description} | not run | | {limit:,} units | n/a |")
            continue
        units = b["stats"]["median"] / unit
        status = "met" if units <= limit else "missed"
        lines.append(f"| {description} | {_fmt_time(b['stats']['median'])} | {units:,.1f} | "
                     f"{limit:,} units | {status} |")
    for b in benchmarks:
        ratio = b.get("extra_info", {}).get("ratio_ours_over_mujoco")
        if ratio is not None and b["name"].startswith("test_peer_step_mujoco"):
            status = "met" if ratio <= STEP_RATIO_TARGET else "missed"
            floor = b["extra_info"].get("floor_ratio_over_mujoco")
            shown = "" if floor is None else f" (4 constraintDynamics calls alone: {floor:.2f})"
            lines.append(f"| RK4 step ours / MuJoCo, {b['param']} | {ratio:.2f}{shown} | | "
                         f"{STEP_RATIO_TARGET} | {status} |")
    if mujoco is not None:
        for key, model in mujoco["models"].items():
            ours = model["simulators"]["hybrid_grasp"]
            ratio = ours["violation_ratio_mujoco_over_ours"]
            status = "met" if ratio >= VIOLATION_RATIO_TARGET else "missed"
            lines.append(f"| violation MuJoCo / ours, {key} | {ratio:.1e} | | "
                         f">= {VIOLATION_RATIO_TARGET:g} | {status} |")
    return "\n".join(lines)


def _fmt_time(seconds: float) -> str:
    return f"{seconds:.3f} s" if seconds >= 0.1 else f"{seconds * 1e6:,.1f} us"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bench_json", type=Path, help="file written by --benchmark-json")
    parser.add_argument("--mujoco", type=Path, default=None,
                        help="mujoco_comparison.json written by compare_mujoco.py")
    args = parser.parse_args(argv)
    data = json.loads(args.bench_json.read_text())
    mujoco = json.loads(args.mujoco.read_text()) if args.mujoco else None
    machine = data.get("machine_info", {})
    print(f"machine: {machine.get('cpu', {}).get('brand_raw', machine.get('processor', '?'))}, "
          f"python {machine.get('python_version', '?')}, {data.get('datetime', '')}\n")
    print(benchmark_table(data["benchmarks"]))
    print()
    print(target_table(data["benchmarks"], mujoco))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
