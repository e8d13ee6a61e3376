"""The ``hybrid-grasp`` command line: ``analyze``, ``quality``, ``run``, ``close``, ``sample``,
``batch`` and ``scenarios``."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from .closure import decompose
from .contact_detection import point_gaps
from .exceptions import ConfigurationError, HybridGraspError, RunInterrupted
from .files import check_new_folder, write_toml
from .scenario import (
    DEFAULT_SCENARIO,
    builtin_scenarios,
    closed_scenario,
    load_closing_problem,
    load_scenario,
    parse_scenario,
)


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
    gaps = point_gaps(grasp.object, grasp.object_pose0, kin.points, grasp.mode)
    for i, row in enumerate(report["contacts"]):
        row["gap_m"] = None if gaps is None else float(gaps[i])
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


def quality_report(source: str | None, lambda_choice: str | None = None) -> dict:
    """The ``quality --json`` object: every measure of :mod:`hybrid_grasp.quality` at the
    scenario's initial state, with the scenario's controller design."""
    from .internal_forces import InternalForceOptimizer
    from .quality import grasp_quality

    scenario = load_scenario(source)
    choice = lambda_choice or scenario.controller.lambda_choice
    quality = grasp_quality(scenario.grasp(), lambda_choice=choice,
                            optimizer=InternalForceOptimizer(scenario.internal_forces,
                                                             fallback=True, qp_solver="clarabel"))
    return {"scenario": scenario.name, "lambda": choice, **quality.to_dict()}


def cmd_quality(args: argparse.Namespace) -> int:
    report = quality_report(args.scenario, args.lambda_choice)
    if args.json:
        print(json.dumps(report, allow_nan=False))
        return 0

    def shown(x) -> str:  # (infinities arrive as "inf" / "-inf", quality.GraspQuality.to_dict)
        return x if isinstance(x, str) else "-" if x is None else f"{x:.4g}"

    print(f"{report['scenario']} (Lambda = {report['lambda']}), torques over "
          f"{report['length_m'] * 1e3:.1f} mm:")
    print(f"  Ferrari-Canny epsilon: L1 {report['epsilon_l1']:.4g}, L-inf "
          f"{report['epsilon_linf']:.4g}, exact cones {report['epsilon_exact']:.4g} [N]; "
          f"L1 volume {report['volume_l1']:.4g}")
    sigma = report["grasp_singular_values"]
    print(f"  G_O: smallest singular value {shown(sigma[-1] if sigma else 0.0)}, isotropy "
          f"{report['grasp_isotropy']:.4g}")
    print("  SAFC velocities per unit joint speed: "
          + (", ".join(shown(a) for a in report["velocity_ellipsoid_axes"]) or "none (a~ = 0)"))
    print("  passive capacity along -/+ each SPFC direction: "
          + ("; ".join(f"{shown(a)} / {shown(b)}" for a, b in report["passive_capacity"])
             or "none (p = 0)") + f"; worst {shown(report['passive_capacity_worst'])}")
    print("  active accelerations commandable along each SAFC direction: "
          + ("; ".join(f"[{shown(a)}, {shown(b)}]" for a, b in report["active_margin"])
             or "none (a~ = 0)"))
    print(f"  mu*: statics {shown(report['mu_star_statics'])}, commanded forces "
          f"{shown(report['mu_star_commanded'])}")
    diagonal = [row[i] for i, row in enumerate(report["stiffness"])]
    print("  stiffness (diagonal, N/m then N m/rad): " + ", ".join(f"{x:.4g}" for x in diagonal))
    return 0


def cmd_sample(args: argparse.Namespace) -> int:
    from .batch import write_dataset
    from .sampling import sample_grasps

    out = Path(args.out)
    if out.exists() and not args.force:
        raise ConfigurationError("--out", str(out), "a new file (give --force to replace it)")
    if out.suffix != ".jsonl":
        raise ConfigurationError("--out", str(out), "a .jsonl file")
    started = time.perf_counter()
    rows = sample_grasps(args.count, seed=args.seed, kinds=args.kinds.split(","),
                         workers=args.workers or os.cpu_count() or 1,
                         progress=False if args.no_progress else None)
    write_dataset(out, rows, ids=range(len(rows)))
    print(f"wrote {len(rows)} grasps to {out} in {time.perf_counter() - started:.1f} s; analyse "
          f"them with: hybrid-grasp batch {out} --out RESULTS")
    return 0


def cmd_batch(args: argparse.Namespace) -> int:
    from .batch import BatchSettings, run_batch

    settings = BatchSettings(measures=args.measures, chunk_size=args.chunk_size,
                             engine=args.engine, workers=args.workers, address=args.address,
                             lambda_choice=args.lambda_choice)
    report = run_batch(args.dataset, args.out, settings,
                       progress=False if args.no_progress else None,
                       pictures=not args.no_pictures)
    kept = report.chunks - report.computed
    print(f"{report.rows} grasps: {report.ok} ok, {report.errors} with errors; "
          f"{report.computed} chunks computed" + (f", {kept} kept from before" if kept else ""))
    if report.rows_per_second is not None:
        print(f"throughput {report.rows_per_second:.1f} grasps/s ({settings.engine} engine, "
              f"{settings.measures} measures)")
    print(f"results in {report.out_dir}/results.jsonl"
          + ("" if args.no_pictures else "; distributions.png, best.html and worst.html there"))
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from .experiment import run_scenario

    if args.out is not None:  # before anything long, and named as the user typed it
        check_new_folder(args.out, "--out")
    scenario = load_scenario(args.scenario)
    print(f"running {scenario.name} ({scenario.source}): {scenario.description}", flush=True)
    out = run_scenario(scenario, args.out, duration=args.duration, lambda_choice=args.lambda_choice,
                       control_period=args.period, dt=args.dt, contacts=args.contacts,
                       html=args.html, progress=False if args.no_progress else None)
    s = out.summary
    print("\n".join("  " + line for line in run_report(s)))
    print(f"files in {out.out_dir}/: " + ", ".join(p.name for p in out.files.values()))
    return 0


def cmd_check_dt(args: argparse.Namespace) -> int:
    from .timestep import check_timestep  # runs the main job: only when asked

    scenario = load_scenario(args.scenario)
    check = check_timestep(scenario, args.dt, args.reference, contacts=args.contacts,
                           duration=args.duration, progress=False if args.no_progress else None)
    if args.json:
        print(json.dumps(check.to_dict(), allow_nan=False))
        return 0
    print(f"{scenario.name}, {check.contacts} contacts: dt = {check.dt:g} s ({check.steps} steps, "
          f"{check.wall_time:.2f} s) against {check.reference_dt:g} s ({check.reference_steps} "
          f"steps, {check.reference_wall_time:.2f} s), at every control instant:")
    print(f"  object position {check.position_error:.3e} m, rotation "
          f"{check.to_dict()['rotation_error_deg']:.3e} deg")
    print(f"  contact forces {check.force_error:.3e} N, joint torques {check.torque_error:.3e}")
    print(f"  constraint violation at dt: {check.violation:.3e} m")
    return 0


def _verdict(value: float, bar: float, *, at_least: bool = False) -> str:
    met = value >= bar if at_least else value <= bar
    return f"({'>=' if at_least else '<='} {bar:g}: {'met' if met else 'NOT MET'})"


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def run_report(s: dict) -> list[str]:
    """The lines ``hybrid-grasp run`` prints for a run's summary, with verdicts against the bars
    of :data:`hybrid_grasp.experiment.BARS`."""
    from .experiment import BARS  # the main job's module (matplotlib): only when running

    d = s["dims"]
    unit = s["active_coordinates_unit"]
    lines = [
        f"dims: M={d['M']} Ld={d['Ld']} D={d['D']} a={d['a']} a~={d['a_tilde']} p={d['p']} "
        f"b={d['b']} b'={d['b_ext']} (Lambda = {s['lambda']}, {s['design_mode']} design)",
        "condition numbers: " + ", ".join(
            f"{name} {'-' if value is None else format(value, '.3g')}"
            for name, value in s["condition_numbers"].items()),
    ]
    residuals = (f"decoupling residuals motion {s['decoupling_residual_motion']:.2e}, force "
                 f"{s['decoupling_residual_force']:.2e}")
    if "friction" in s:  # the bars are the exact bilateral simulation's: reported, not judged
        lines += [f"orthogonality residual {s['orthogonality_residual']:.2e}; {residuals} (of "
                  "the controller's bilateral model at the states visited)",
                  f"contact drift from the design (finger point to object point): up to "
                  f"{s['max_constraint_violation_m']:.2e} m"]
    else:
        lines += [
            f"orthogonality residual {s['orthogonality_residual']:.2e}; {residuals} "
            + _verdict(max(s["decoupling_residual_motion"], s["decoupling_residual_force"]),
                       BARS["decoupling_residual"]),
            f"max constraint violation {s['max_constraint_violation_m']:.2e} m "
            + _verdict(s["max_constraint_violation_m"], BARS["max_constraint_violation_m"])]
    late = s["min_friction_margin_after_0.2s_N"]
    if "friction" in s:
        lines += _holding_report(s["friction"], s["slip_events"])
    else:
        lines.append(
            f"min friction margin {s['min_friction_margin_N']:+.4f} N"
            + (f", after 0.2 s {late:+.4f} N" if late is not None else
               " (the run is shorter than 0.2 s)")
            + f"; {_plural(len(s['slip_events']), 'slip event')}"
            + (" -- FRICTION VIOLATED (the no-sliding assumption fails)"
               if s["friction_violated"] else " (friction held)"))
        lines.append("these contacts are the paper's bilateral pins; to see whether the grasp "
                     "also holds under Coulomb friction, run again with --contacts frictional")
    for event in s["other_events"]:
        lines.append(f"{event['kind']}: {event['message']}")
    if s["stopped_early"]:
        lines.append(f"stopped early at t = {s['duration_s']:.4f} s")
    fallback = s["internal_force_fallback_steps"]
    if fallback:
        lines.append(f"no feasible internal force at {_plural(fallback, 'control step')} (first "
                     f"at t = {s['internal_force_fallback_first_t_s']:.4f} s): the maximum-margin "
                     "one was used")
    outside = max(s["desired_motion_outside_safc"], s["desired_motion_outside_safc_in_run"])
    if outside > 1e-6:
        lines.append(f"the desired motion leaves the SAFC (up to {outside:.2e} of its twist, "
                     f"relative): only its SAFC part is tracked")
    after = s["max_active_error_vs_analytic_after_0.1s"]
    lines.append(
        f"active coordinates vs analytic error dynamics: max "
        f"{s['max_active_error_vs_analytic']:.2e} {unit}"
        + (f", after 0.1 s {after:.2e} {unit}" if after is not None else ""))
    if "max_phi_error_vs_analytic_deg" in s:
        phi, phi_late = s["max_phi_error_vs_analytic_deg"], \
            s["max_phi_error_vs_analytic_after_0.1s_deg"]
        lines.append(
            f"phi vs analytic error dynamics: max {phi:.4f} deg "
            + _verdict(phi, BARS["max_phi_error_vs_analytic_deg"])
            + (f", after 0.1 s {phi_late:.4f} deg "
               + _verdict(phi_late, BARS["max_phi_error_vs_analytic_after_0.1s_deg"])
               if phi_late is not None else "")
            + f"; phi(end) = {s['phi_end_deg']:.4f} deg")
    settling = s["f_tilde_settling_1pct_s"]
    if settling:
        parts = [f"f~_{i + 1} " + ("not within the run" if x is None else f"{x * 1e3:.1f} ms")
                 for i, x in enumerate(settling)]
        lines.append("internal-force errors below 1 % of their value before control: "
                     + ", ".join(parts))
    else:
        lines.append("no internal-force components (b = 0)")
    lines.append(f"simulated {s['duration_s']:.3f} s in {s['wall_time_s']:.2f} s wall "
                 f"(real-time factor {s['real_time_factor']:.2f})")
    return lines


def _holding_report(verdict: dict, slip_events: list) -> list[str]:
    """The lines of a frictional run's verdict (:func:`hybrid_grasp.holding.holding_verdict`)."""
    slips = ", ".join(f"{name} {x * 1e3:.3g}" for name, x in verdict["slip_m"].items())
    separated = ", ".join(f"{name} {x * 1e3:.3g}" for name, x in verdict["separated_s"].items())
    lines = [f"frictional contacts: slip [mm] {slips}; separated [ms] {separated}; max "
             f"penetration {verdict['max_penetration_m']:.2e} m; "
             f"{_plural(len(slip_events), 'slip event')}"]
    if verdict["solver_unconverged_steps"]:
        lines.append(f"the contact solver stopped above its tolerance at "
                     f"{_plural(verdict['solver_unconverged_steps'], 'step')} "
                     "(simulation.frictional.max_iterations)")
    if verdict["max_position_deviation_vs_bilateral_m"] is not None:
        lines.append(f"object vs the bilateral run: up to "
                     f"{verdict['max_position_deviation_vs_bilateral_m'] * 1e3:.3g} mm and "
                     f"{verdict['max_rotation_deviation_vs_bilateral_deg']:.3g} deg")
    if verdict["held"]:
        lines.append("HELD: the grasp holds under Coulomb friction (docs: contact models)")
    else:
        lines.append("NOT HELD: " + "; ".join(verdict["why_not"]))
    return lines


def cmd_close(args: argparse.Namespace) -> int:
    out = Path(args.out)
    if out.exists() and not args.force:
        raise ConfigurationError("--out", str(out), "a new file (give --force to replace it)")
    problem = load_closing_problem(args.scenario)
    print(f"closing {problem.hand.urdf_path.name} on the object of {problem.source}", flush=True)
    started = time.perf_counter()
    closed = problem.close()
    wall = time.perf_counter() - started
    if not closed.contacts:
        raise ConfigurationError("closing", problem.source, "a closing that touches the object "
                                 "(no link reached it: move the object or open the hand less)")
    data = closed_scenario(problem, closed.q, closed.contacts)
    scenario = parse_scenario(data, source=str(out))  # what run will read must load
    write_toml(out, data)
    if args.html:
        from .visualization import export_scene_html

        grasp = scenario.grasp()
        page = export_scene_html(grasp, grasp.q0, grasp.object_pose0, out.with_suffix(".html"),
                                 hand_geometry="both")  # the contacts lie on the collision shapes
        print(f"  the closed grasp: {page}")
    links = sorted({c.link for c in closed.contacts})
    print(f"  {len(closed.contacts)} contacts on {len(links)} links ({', '.join(links)}) after "
          f"{closed.steps} steps in {wall:.2f} s")
    for name, why in closed.stopped.items():
        if why != "touched":
            print(f"  joint {name}: {why.replace('_', ' ')}")
    print(f"wrote {out}; run it with: hybrid-grasp run {out}")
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
    quality = sub.add_parser("quality", help="quality measures of a scenario's grasp")
    quality.add_argument("scenario", nargs="?", default=None,
                         help=f"built-in name or TOML path (default {DEFAULT_SCENARIO})")
    quality.add_argument("--lambda", dest="lambda_choice", choices=("ext", "paper"),
                         default=None, help="override controller.lambda for the design")
    quality.add_argument("--json", action="store_true", help="print one JSON object")
    quality.set_defaults(func=cmd_quality)
    run = sub.add_parser("run", help="simulate a scenario under the hybrid closure controller")
    run.add_argument("scenario", nargs="?", default=None,
                     help=f"built-in name or TOML path (default {DEFAULT_SCENARIO})")
    run.add_argument("--out", default=None,
                     help="output folder, new or empty (default runs/YYYYMMDD-HHMMSS-<name>); it "
                          "appears only when the run is complete")
    run.add_argument("--duration", type=float, default=None,
                     help="override simulation.duration [s]")
    run.add_argument("--lambda", dest="lambda_choice", choices=("ext", "paper"), default=None,
                     help="override controller.lambda")
    run.add_argument("--period", type=float, default=None, help="override controller.period [s]")
    run.add_argument("--dt", type=float, default=None,
                     help="override simulation.dt [s], the bilateral step (frictional runs use "
                          "simulation.frictional.dt where the scenario sets it); the control "
                          "period must be a multiple")
    run.add_argument("--contacts", choices=("bilateral", "frictional", "mujoco"), default=None,
                     help="override simulation.contacts: the paper's bilateral contacts, or "
                          "unilateral Coulomb contacts between the hand's and the object's "
                          "shapes (frictional: the library's; mujoco: the MuJoCo peer's), then "
                          "the bilateral run too, as the reference")
    run.add_argument("--html", action="store_true", help="also write the meshcat scene.html")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.set_defaults(func=cmd_run)
    check_dt = sub.add_parser("check-dt", help="a scenario's run at a time step against the "
                                               "same run at a finer one (choosing dt)")
    check_dt.add_argument("scenario", nargs="?", default=None,
                          help=f"built-in name or TOML path (default {DEFAULT_SCENARIO})")
    check_dt.add_argument("--dt", type=float, required=True, help="the candidate step [s]")
    check_dt.add_argument("--reference", type=float, default=None,
                          help="the finer step [s] (default dt / 10)")
    check_dt.add_argument("--contacts", choices=("bilateral", "frictional", "mujoco"),
                          default=None, help="override simulation.contacts")
    check_dt.add_argument("--duration", type=float, default=None,
                          help="override simulation.duration [s]")
    check_dt.add_argument("--json", action="store_true", help="print one JSON object")
    check_dt.add_argument("--no-progress", action="store_true", help="no progress bars")
    check_dt.set_defaults(func=cmd_check_dt)
    sample = sub.add_parser("sample", help="write a dataset of sampled grasps (JSON Lines)")
    sample.add_argument("--out", required=True, help="the dataset file (.jsonl)")
    sample.add_argument("--count", type=int, default=100, help="grasps (default 100)")
    sample.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    sample.add_argument("--kinds", default="box,cylinder,sphere,paper",
                        help="comma-separated kinds, taken in turn (default all)")
    sample.add_argument("--workers", type=int, default=None, help="processes (default: cores)")
    sample.add_argument("--force", action="store_true", help="replace --out if it exists")
    sample.add_argument("--no-progress", action="store_true", help="no progress bar")
    sample.set_defaults(func=cmd_sample)
    batch = sub.add_parser("batch", help="analyse every grasp of a dataset (resumable)")
    batch.add_argument("dataset", help="a .jsonl or .parquet file, one scenario per row")
    batch.add_argument("--out", required=True, help="the results folder (an interrupted "
                                                    "batch resumes there)")
    batch.add_argument("--measures", choices=("fast", "epsilon", "full"), default="fast",
                       help="fast: dims, conditioning, passive capacity, mu*; epsilon: also the "
                            "L1 wrench space (epsilon, volume) and G_O's singular values; "
                            "full: all")
    batch.add_argument("--engine", choices=("local", "ray"), default="local",
                       help="a process pool (default) or Ray")
    batch.add_argument("--address", default=None, help="the Ray cluster to join")
    batch.add_argument("--workers", type=int, default=None, help="processes (default: cores)")
    batch.add_argument("--chunk-size", type=int, default=200, help="rows per chunk file")
    batch.add_argument("--lambda", dest="lambda_choice", choices=("ext", "paper"),
                       default="ext", help="the internal-force basis of the designs")
    batch.add_argument("--no-progress", action="store_true", help="no progress bar")
    batch.add_argument("--no-pictures", action="store_true",
                       help="no distributions.png, best.html, worst.html")
    batch.set_defaults(func=cmd_batch)
    close = sub.add_parser("close", help="close the hand on the object; write the grasp as a "
                                         "scenario")
    close.add_argument("scenario", help="built-in name or TOML path: the hand open at hand.q0, "
                                        "[closing] and [geometry] tables")
    close.add_argument("--out", required=True, help="the closed scenario's TOML file")
    close.add_argument("--force", action="store_true", help="replace --out if it exists")
    close.add_argument("--html", action="store_true",
                       help="also write the closed grasp's meshcat scene next to --out (.html): "
                            "the hand's visual meshes and collision shapes, the contacts")
    close.set_defaults(func=cmd_close)
    scenarios = sub.add_parser("scenarios", help="list the built-in scenarios")
    scenarios.set_defaults(func=cmd_scenarios)
    return parser


class _WarningPrinter:
    """Warnings as one line for people, ``hybrid-grasp: warning: ...``: each distinct warning
    (category and text) once, when it first happens; :meth:`tally` then says how often each one
    repeated (a control loop would repeat them every step)."""

    def __init__(self):
        self.counts: dict[tuple[type, str], int] = {}

    def __call__(self, message, category, filename, lineno, file=None, line=None) -> None:
        key = (category, str(message))
        self.counts[key] = self.counts.get(key, 0) + 1
        if self.counts[key] == 1:
            print(f"hybrid-grasp: warning: {message} ({category.__name__})", file=sys.stderr)

    def tally(self) -> None:
        for (category, message), count in self.counts.items():
            if count > 1:
                print(f"hybrid-grasp: warning: {category.__name__} repeated {count} times in all: "
                      f"{_shorten(message)}", file=sys.stderr)


def _shorten(text: str, limit: int = 100) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _interrupted(exc: KeyboardInterrupt, args: argparse.Namespace) -> str:
    """The one line printed on Ctrl-C: what was interrupted, how far, what was written."""
    what = f"{args.command} interrupted"
    if isinstance(exc, RunInterrupted):
        what += f" at simulated t = {exc.t:.4f} s of {exc.duration:g} s"
    written = ("; nothing was written (a run folder appears only when complete)"
               if args.command == "run" else "")
    return f"hybrid-grasp: {what}{written}"


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    printer = _WarningPrinter()
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = printer
        try:
            return args.func(args)
        except HybridGraspError as exc:
            print(f"hybrid-grasp: error: {exc}", file=sys.stderr)
            return 2
        except KeyboardInterrupt as exc:
            print(_interrupted(exc, args), file=sys.stderr)
            return 130
        finally:
            printer.tally()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
