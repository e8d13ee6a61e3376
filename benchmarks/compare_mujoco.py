"""Compare the library's simulator with MuJoCo on the same models: step time and accuracy.

Problem: the library integrates the closed-chain grasp with bilateral constraints solved exactly
(Pinocchio's proximal constrained dynamics, Lie-group RK4, mass-metric projection after each
step); MuJoCo solves soft constraints. What does each cost per step, and how well does each keep
the contacts closed and the energy constant? Strategy: for each model (default: the paper's planar
hand, the Allegro grasps with 4 and 8 contacts) build the MuJoCo twin from the grasp
(:mod:`hybrid_grasp.simulation.mujoco_peer`), start both from the same consistent state (the
object turning at 1 rad/s, hand velocities from the contact constraint, tau = 0, gravity off),
then

* time single steps (RK4, dt = 1e-4 s) after a warm-up: median and p90;
* run 1 s of passive motion and sample every 1 ms: the largest contact separation [m], the
  largest relative energy drift |E(t) - E(0)| / E(0), and how far MuJoCo's hand ends from the
  library's (max |q_mujoco - q_ours| [rad] at the end).

MuJoCo runs twice: with the issue's settings (solref 0.0002 1, solimp 0.99 0.999 0.0001) and a
stiffer impedance (solimp 0.9999 0.9999 0.0001), same speed, to show where its drift comes from.
Prints a markdown table and writes it, with a JSON file, to ``--out`` (default ``.benchmarks/``).

Run: ``python benchmarks/compare_mujoco.py`` (needs ``pip install -e '.[bench]'``).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
from pathlib import Path

import numpy as np

try:
    import mujoco
except ImportError:  # pragma: no cover - the optional peer
    sys.exit("compare_mujoco.py needs MuJoCo: pip install -e '.[bench]'")

import pinocchio as pin
from scenes import SCENES, setup
from timing import percentiles, step_times

import hybrid_grasp
from hybrid_grasp.simulation import ZeroTorque
from hybrid_grasp.simulation.mujoco_peer import MujocoPeer, PeerSettings

DEFAULT_MODELS = ("paper", "allegro-4", "allegro-8")
#: MuJoCo configurations: the issue's constraint settings and a stiffer impedance.
PEER_VARIANTS = {
    "mujoco": PeerSettings(),
    "mujoco-stiff": PeerSettings(solimp=(0.9999, 0.9999, 0.0001)),
}
SAMPLE_PERIOD = 1e-3  # [s], the library's control period


def _microseconds(times_s: np.ndarray) -> dict[str, float]:
    """Median and tail percentiles of step times, in microseconds (keys ``median_us``, ...)."""
    return {k.removesuffix("_s") + "_us": v * 1e6 for k, v in percentiles(times_s).items()}


def _drift(energy: np.ndarray) -> float:
    return float(np.max(np.abs(energy - energy[0])) / energy[0])


def compare_model(key: str, *, duration: float, rounds: int, warmup: int) -> dict:
    """Timing and accuracy of the library and each MuJoCo variant on one scene."""
    s = setup(key, gravity=False)
    sim = s.simulators["rk4"]
    ours_times = step_times(s.passive_stepper(), rounds=rounds, warmup_rounds=warmup)
    result = sim.run(ZeroTorque(period=SAMPLE_PERIOD), duration, state0=s.state, progress=False)
    q_end = result.q[-1, : s.grasp.hand.nq]
    ours = {
        **_microseconds(ours_times),
        "mean_step_in_run_us": result.wall_time / result.steps * 1e6,
        "max_violation_m": float(np.max(result.position_violation)),
        "energy_drift": _drift(result.energy),
        "initial_energy_J": float(result.energy[0]),
    }
    rows = {"hybrid_grasp": ours}
    per_sample = int(round(SAMPLE_PERIOD / sim.dt))
    steps = result.steps
    for name, settings in PEER_VARIANTS.items():
        peer = MujocoPeer(s.grasp, settings)
        peer.set_state(s.state)
        times = step_times(peer.step, rounds=rounds, warmup_rounds=warmup)
        peer.set_state(s.state)
        energy, separation = [peer.energy()], [peer.separation()]
        for k in range(1, steps + 1):
            peer.step()
            if k % per_sample == 0:
                peer.refresh()
                energy.append(peer.energy())
                separation.append(peer.separation())
        row = _microseconds(times)
        row.update({
            "max_violation_m": float(np.max(separation)),
            "energy_drift": _drift(np.array(energy)),
            "initial_energy_J": float(energy[0]),
            "max_q_difference_at_end_rad": float(np.max(np.abs(peer.hand_q() - q_end))),
            "solref": list(settings.solref),
            "solimp": list(settings.solimp),
        })
        rows[name] = row
    reference = rows["mujoco"]
    ours["ratio_over_mujoco"] = ours["median_us"] / reference["median_us"]
    ours["violation_ratio_mujoco_over_ours"] = (
        reference["max_violation_m"] / max(ours["max_violation_m"], 1e-300))
    return {"label": SCENES[key].label, "sizes": s.sizes(), "duration_s": duration,
            "dt_s": sim.dt, "simulators": rows}


def markdown(report: dict) -> str:
    """The comparison as a markdown table."""
    lines = [
        "| model | simulator | median step [us] | p90 [us] | ours / MuJoCo | max violation [m] | "
        "energy drift (1 s) | max abs(q - q_ours) at 1 s [rad] |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for key, model in report["models"].items():
        for name, row in model["simulators"].items():
            ratio = f"{row['ratio_over_mujoco']:.2f}" if "ratio_over_mujoco" in row else ""
            dq = row.get("max_q_difference_at_end_rad")
            lines.append(
                f"| {key} | {name} | {row['median_us']:.1f} | {row['p90_us']:.1f} | {ratio} | "
                f"{row['max_violation_m']:.2e} | {row['energy_drift']:.2e} | "
                f"{'' if dq is None else f'{dq:.1e}'} |"
            )
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+", default=list(DEFAULT_MODELS), choices=list(SCENES))
    parser.add_argument("--duration", type=float, default=1.0, help="passive run [s]")
    parser.add_argument("--rounds", type=int, default=2000, help="timed steps per simulator")
    parser.add_argument("--warmup", type=int, default=200, help="untimed steps before timing")
    parser.add_argument("--out", type=Path, default=Path(".benchmarks"),
                        help="folder for mujoco_comparison.json and .md")
    args = parser.parse_args(argv)
    report = {
        "versions": {"hybrid_grasp": hybrid_grasp.__version__, "mujoco": mujoco.__version__,
                     "pinocchio": pin.__version__, "python": platform.python_version()},
        "machine": {"processor": platform.processor() or platform.machine(),
                    "system": platform.platform()},
        "units": {"*_us": "microseconds", "max_violation_m": "m", "energy_drift": "1",
                  "initial_energy_J": "J"},
        "models": {key: compare_model(key, duration=args.duration, rounds=args.rounds,
                                      warmup=args.warmup) for key in args.models},
    }
    table = markdown(report)
    print(table)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "mujoco_comparison.json").write_text(json.dumps(report, indent=2))
    (args.out / "mujoco_comparison.md").write_text(table + "\n")
    print(f"\nwritten: {args.out / 'mujoco_comparison.json'}, {args.out / 'mujoco_comparison.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
