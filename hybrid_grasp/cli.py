"""The ``hybrid-grasp`` command line: ``analyze``, ``run`` and ``scenarios``."""

from __future__ import annotations

import argparse
import json
import sys
import warnings

import numpy as np

from .closure import decompose
from .exceptions import HybridGraspError
from .scenario import DEFAULT_SCENARIO, builtin_scenarios, load_scenario


def _matrix_text(name: str, A: np.ndarray) -> str:
    rows = "\n".join("  [" + ", ".join(f"{x: .6f}" for x in row) + "]" for row in A)
    return f"{name} ({A.shape[0]} x {A.shape[1]}):\n{rows}"


def analysis_report(source: str | None) -> dict:
    """The ``analyze --json`` object for a scenario: J, G_O, contacts, sizes and the
    decomposition."""
    scenario = load_scenario(source)
    grasp = scenario.grasp()
    kin = grasp.initial_state()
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
    kin = grasp.initial_state()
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


def cmd_run(args: argparse.Namespace) -> int:
    from .experiment import run_scenario

    scenario = load_scenario(args.scenario)
    print(f"running {scenario.name} ({scenario.source}): {scenario.description}", flush=True)
    out = run_scenario(scenario, args.out, duration=args.duration, lambda_choice=args.lambda_choice,
                       control_period=args.period, html=args.html,
                       progress=False if args.no_progress else None)
    s = out.summary
    d = s["dims"]
    lines = [
        f"dims: M={d['M']} Ld={d['Ld']} D={d['D']} a={d['a']} a~={d['a_tilde']} p={d['p']} "
        f"b={d['b']} b'={d['b_ext']} (Lambda = {s['lambda']}, {s['design_mode']} design)",
        f"orthogonality residual {s['orthogonality_residual']:.2e}; decoupling residuals "
        f"motion {s['decoupling_residual_motion']:.2e}, force {s['decoupling_residual_force']:.2e}",
        f"max constraint violation {s['max_constraint_violation_m']:.2e} m; min friction margin "
        f"{s['min_friction_margin_N']:+.4f} N (after 0.2 s: "
        f"{_fmt_optional(s['min_friction_margin_after_0.2s_N'])} N); "
        f"slip events: {len(s['slip_events'])}"
        + (" -- FRICTION VIOLATED (the no-sliding assumption fails)" if s["friction_violated"]
           else ""),
    ]
    if s["stopped_early"]:
        lines.append("stopped early at the first slip (simulation.stop_on_slip = true)")
    if s["internal_force_fallback_steps"]:
        lines.append(f"no feasible internal force at {s['internal_force_fallback_steps']} control "
                     "steps: the maximum-margin one was used")
    if s["desired_motion_outside_safc"] > 1e-6:
        lines.append(f"the desired motion leaves the SAFC (up to "
                     f"{s['desired_motion_outside_safc']:.2e} of its twist): only its SAFC part "
                     "is tracked")
    lines.append(
        f"active coordinates vs analytic error dynamics: max "
        f"{s['max_active_error_vs_analytic']:.2e}, after 0.1 s "
        f"{_fmt_optional(s['max_active_error_vs_analytic_after_0.1s'], '.2e')} [rad or m]")
    if "max_phi_error_vs_analytic_deg" in s:
        lines.append(
            f"phi vs analytic error dynamics: max {s['max_phi_error_vs_analytic_deg']:.4f} deg, "
            f"after 0.1 s {_fmt_optional(s['max_phi_error_vs_analytic_after_0.1s_deg'])} deg; "
            f"phi(end) = {s['phi_end_deg']:.4f} deg"
        )
    settling = ", ".join("never" if x is None else f"{x * 1e3:.1f}"
                         for x in s["f_tilde_settling_1pct_s"]) or "n/a (b = 0)"
    lines.append(f"internal-force errors below 1 % of their value before control after "
                 f"{settling} ms")
    lines.append(f"simulated {s['duration_s']:.3f} s in {s['wall_time_s']:.2f} s wall "
                 f"(real-time factor {s['real_time_factor']:.2f})")
    print("\n".join("  " + line for line in lines))
    print(f"files in {out.out_dir}/: " + ", ".join(p.name for p in out.files.values()))
    return 0


def _fmt_optional(value, spec: str = ".4f") -> str:
    return "n/a" if value is None else format(value, spec)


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
    run = sub.add_parser("run", help="simulate a scenario under the hybrid closure controller")
    run.add_argument("scenario", nargs="?", default=None,
                     help=f"built-in name or TOML path (default {DEFAULT_SCENARIO})")
    run.add_argument("--out", default=None, help="output folder (default runs/<date>-<name>)")
    run.add_argument("--duration", type=float, default=None,
                     help="override simulation.duration [s]")
    run.add_argument("--lambda", dest="lambda_choice", choices=("ext", "paper"), default=None,
                     help="override controller.lambda")
    run.add_argument("--period", type=float, default=None, help="override controller.period [s]")
    run.add_argument("--html", action="store_true", help="also write the meshcat scene.html")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.set_defaults(func=cmd_run)
    scenarios = sub.add_parser("scenarios", help="list the built-in scenarios")
    scenarios.set_defaults(func=cmd_scenarios)
    return parser


class _WarningPrinter:
    """Warnings as one line for people, 'hybrid-grasp: warning: ...', the first of each kind only
    (a control loop would repeat them every step; the summary counts them)."""

    def __init__(self):
        self.shown: set[type] = set()

    def __call__(self, message, category, filename, lineno, file=None, line=None) -> None:
        if category in self.shown:
            return
        self.shown.add(category)
        print(f"hybrid-grasp: warning: {message} ({category.__name__}; further ones not shown)",
              file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = _WarningPrinter()
        try:
            return args.func(args)
        except HybridGraspError as exc:
            print(f"hybrid-grasp: error: {exc}", file=sys.stderr)
            return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
