"""The main job: run a scenario's controlled simulation and write what a reader needs to check it.

``run_scenario`` ties the layers together: scenario -> grasp -> closure analysis -> controller (law
(36), online or offline internal-force design) -> simulator (the paper's bilateral contacts, or
unilateral Coulomb contacts, then also the bilateral run as the reference of
:func:`~hybrid_grasp.holding.holding_verdict`) -> files:

* ``trajectory.csv``: one row per control period (see :func:`trajectory_columns`);
* ``summary.json``: dimensions, residuals and the acceptance figures (see :func:`summarise`);
* ``figure3.png``: panels like the paper's Fig. 3; ``friction.png``: friction margins, constraint
  violation and energy; ``result.npz``: the whole recorded run; optionally ``scene.html``.

The decoupling (43)-(44) is checked at every control instant by :class:`DecouplingMonitor`: the
controller's torque is applied to the exact constrained dynamics at the sampling instant, and the
resulting zeta~'' and f~ are compared with the commanded u_p and u_I.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.linalg import expm

from . import validation
from .closure import ClosureDecomposition, decompose
from .controller import HybridClosureController
from .files import staged_folder, write_csv, write_json
from .holding import holding_verdict
from .internal_forces import InternalForceOptimizer
from .plots import figure3, friction_figure, hand_skeleton, object_outline
from .scenario import Scenario, check_timing
from .simulation import SLIP, SimState, SimulationResult, Simulator
from .spatial import planar_angle
from .trajectory import DesiredMotion

#: The acceptance bars of the built-in scenario (docs: the main job), against which ``hybrid-grasp
#: run`` prints its verdicts: decoupling residuals and constraint violation (properties of the
#: exact simulation, any scenario) and phi against the analytic error dynamics (the paper's).
BARS = {
    "decoupling_residual": 1e-8,
    "max_constraint_violation_m": 1e-9,
    "max_phi_error_vs_analytic_deg": 0.05,
    "max_phi_error_vs_analytic_after_0.1s_deg": 0.005,
}


class DecouplingMonitor:
    """Wraps the controller; at each sampling instant measures the closed loop's true response.

    After the controller computes tau at state x_k,
    the simulator's constrained dynamics at x_k under
    tau give v_O' and f; the monitor reports zeta~'' = E~_P2 v_O' and f~ = Lambda^T J^T f (the
    internal force acting from t_k on, consistent with the contact forces recorded in the same row)
    next to the commanded u_p and u_I (eqs. (43)-(44)), and the orthogonality residual of eq. (27).
    The sensor reading the controller used, taken before the new torque, is ``f_tilde_measured``.
    """

    def __init__(self, controller: HybridClosureController, simulator: Simulator):
        self.controller = controller
        self.simulator = simulator
        self.period = controller.period
        self._extra: dict[str, np.ndarray] = {}

    def reset(self, state: SimState) -> None:
        self.controller.reset(state)
        self._extra = {}

    def __call__(self, t: float, state: SimState, f_measured: np.ndarray) -> np.ndarray:
        tau = self.controller(t, state, f_measured)
        step = self.controller.last
        a, f = self.simulator.accelerations_and_forces(state, tau)
        v_dot = self.simulator.object_acceleration(state, a)
        s = step.state
        self._extra = {
            "zeta_ddot": s.E_P2 @ v_dot,
            "f_tilde": s.Lambda.T @ (s.J.T @ f),
            "force_prediction_error": np.array([np.max(np.abs(f - step.f_predicted))]),
            "orthogonality_residual": np.array([s.orthogonality_residual]),
        }
        return tau

    def report(self) -> dict[str, np.ndarray]:
        return {**self.controller.report(), **self._extra}


@dataclass(frozen=True)
class RunOutput:
    """What :func:`run_scenario` produced: the summary (as in summary.json), the result, the
    files."""

    summary: dict
    result: SimulationResult
    out_dir: Path
    files: dict[str, Path]


def build_controller(scenario: Scenario, grasp, *, lambda_choice: str | None = None,
                     period: float | None = None) -> HybridClosureController:
    """The scenario's controller (its settings, optionally overridden)."""
    overrides = {name: value for name, value in (("lambda_choice", lambda_choice),
                                                 ("period", period)) if value is not None}
    motion = DesiredMotion(grasp.object_pose0, scenario.motion, grasp.mode)
    return HybridClosureController(
        grasp, motion, scenario.controller,
        optimizer=InternalForceOptimizer(scenario.internal_forces), **overrides)


def analytic_error(e0: np.ndarray, de0: np.ndarray, K_P: np.ndarray, K_V: np.ndarray,
                   times: np.ndarray) -> np.ndarray:
    """Solution (len(times), k) of e'' + K_V e' + K_P e = 0 from e(0) = e0, e'(0) = de0.

    Exact propagation with the matrix exponential of the companion matrix over each interval
    (scipy's ``expm``, once per distinct interval length), so it is valid for any gains.
    """
    k = e0.size
    if k == 0:
        return np.zeros((times.size, 0))
    A = np.block([[np.zeros((k, k)), np.eye(k)], [-K_P, -K_V]])
    x = np.concatenate([e0, de0])
    out = np.empty((times.size, k))
    out[0] = e0
    propagators: dict[float, np.ndarray] = {}  # per interval length
    for i in range(1, times.size):
        h = float(times[i] - times[i - 1])
        step = propagators.get(h)
        if step is None:
            step = propagators[h] = expm(A * h)
        x = step @ x
        out[i] = x[:k]
    return out


def _settling_time(error: np.ndarray, t: np.ndarray, fraction: float) -> float:
    """First time after which |error| stays below fraction * |error[0]| (None if never: inf is
    not JSON)."""
    bound = fraction * abs(error[0])
    if bound == 0.0:
        return 0.0
    above = np.nonzero(np.abs(error) >= bound)[0]
    if above.size == 0:
        return 0.0
    last = above[-1]
    return float(t[last + 1]) if last + 1 < t.size else None


def _relative_residual(commanded: np.ndarray, response: np.ndarray) -> float:
    scale = max(float(np.max(np.linalg.norm(commanded, axis=1))), 1e-12)
    return float(np.max(np.linalg.norm(commanded - response, axis=1)) / scale)


def _after(reduce, values: np.ndarray, t: np.ndarray, start: float) -> float | None:
    """reduce(values at t >= start) as a float, or None when the run ends before ``start``."""
    late = t >= start - 1e-12
    return float(reduce(values[late])) if late.any() else None


def _first_time(flags: np.ndarray | None, t: np.ndarray) -> float | None:
    """The first time a (T, 1) flag column is set, or None."""
    if flags is None:
        return None
    hits = np.flatnonzero(np.nan_to_num(flags[:, 0]) > 0.5)
    return float(t[hits[0]]) if hits.size else None


def _active_unit(E2: np.ndarray, mode: str) -> str:
    """The unit of the active coordinates zeta~ = E~_P2 (pose coordinates): rad when the SAFC
    holds only rotations, m when only translations, both when it mixes them ("none" when there
    is no active coordinate)."""
    translation = slice(0, 2) if mode == "planar" else slice(0, 3)
    rotation = slice(2, 3) if mode == "planar" else slice(3, 6)
    moves = [bool(np.abs(E2[:, part]).max(initial=0.0) > 1e-9) for part in (rotation, translation)]
    return {(True, False): "rad", (False, True): "m", (False, False): "none (a~ = 0)"}.get(
        tuple(moves), "rad or m (mixed)")


def _is_pure_rotation(E2: np.ndarray, mode: str) -> bool:
    return mode == "planar" and E2.shape[0] == 1 and abs(abs(E2[0, 2]) - 1.0) < 1e-9


def trajectory_columns(scenario: Scenario,
                       result: SimulationResult) -> list[tuple[str, np.ndarray]]:
    """Columns of trajectory.csv: t, zeta_i, zeta_d_i, (phi_deg, phi_d_deg), f_tilde_i (acting from
    t on), f_tilde_d_i, f_tilde_measured_i (the sensor reading at t, before the new torque), per
    contact its normal force, tangential force and friction margin [N], and the constraint violation
    [m]."""
    c = result.controller
    cols: list[tuple[str, np.ndarray]] = [("t", result.t)]
    for key in ("zeta", "zeta_d"):
        cols += [(f"{key}_{i + 1}", c[key][:, i]) for i in range(c[key].shape[1])]
    if result.mode == "planar":
        motion = DesiredMotion(scenario.object.pose, scenario.motion, "planar")
        start = math.degrees(result.object_pose[0, 2])
        phi_d = np.array([math.degrees(planar_angle(motion.at(float(t)).pose)) for t in result.t])
        cols += [("phi_deg", np.degrees(result.object_pose[:, 2])),
                 ("phi_d_deg", np.degrees(np.unwrap(np.radians(phi_d - start))) + start)]
    for key in ("f_tilde", "f_tilde_d", "f_tilde_measured"):
        cols += [(f"{key}_{i + 1}", c[key][:, i]) for i in range(c[key].shape[1])]
    for i, name in enumerate(result.contact_names):
        cols.append((f"{name}_normal_N", result.normal_forces[:, i]))
        tangential = result.tangential_forces[:, i]
        if tangential.shape[1] == 1:
            cols.append((f"{name}_tangential_N", tangential[:, 0]))
        else:
            cols.append((f"{name}_tangential_N", np.linalg.norm(tangential, axis=1)))
        cols.append((f"{name}_margin_N", result.friction_margins[:, i]))
    cols.append(("constraint_violation_m", result.position_violation))
    return cols


def summarise(scenario: Scenario, result: SimulationResult, controller: HybridClosureController,
              decomposition: ClosureDecomposition, wall_time: float) -> dict:
    """The figures of summary.json (each key is described in docs/main-job.md)."""
    duration = float(result.t[-1] - result.t[0])
    margins = result.friction_margins
    # Rows where the controller was sampled (a run stopped early ends with a row without it).
    sampled = np.isfinite(result.controller["force_prediction_error"][:, 0])
    c = {key: values[sampled] for key, values in result.controller.items()}
    t = result.t[sampled]
    e = c["zeta_d"] - c["zeta"]
    de0 = c["zeta_dot_d"][0] - c["zeta_dot"][0]
    analytic = analytic_error(e[0], de0, controller.K_P, controller.K_V, t)
    active_err = np.max(np.abs(e - analytic), axis=1, initial=0.0)
    f_err = c["f_tilde_d"] - c["f_tilde"]
    f_err[0] = c["f_tilde_d"][0] - c["f_tilde_measured"][0]  # the error before any command
    summary = {
        "scenario": scenario.name,
        "lambda": controller.lambda_choice,
        "design_mode": controller.design_mode,
        "dims": decomposition.dims,
        "orthogonality_residual": float(np.max(c["orthogonality_residual"])),
        "max_constraint_violation_m": float(np.max(result.position_violation)),
        "max_velocity_violation_m_s": float(np.max(result.velocity_violation)),
        "min_friction_margin_N": float(np.min(margins)),
        "min_friction_margin_after_0.2s_N": _after(np.min, margins, result.t, 0.2),
        "decoupling_residual_motion": _relative_residual(c["u_p"], c["zeta_ddot"]),
        "decoupling_residual_force": _relative_residual(c["u_I"], c["f_tilde"]),
        "max_force_prediction_error_N": float(np.max(c["force_prediction_error"])),
        "max_active_error_vs_analytic": float(np.max(active_err)),
        "max_active_error_vs_analytic_after_0.1s": _after(np.max, active_err, t, 0.1),
        "f_tilde_initial_error": f_err[0].tolist(),
        "f_tilde_settling_1pct_s": [_settling_time(f_err[:, i], t, 0.01)
                                    for i in range(f_err.shape[1])],
        "desired_motion_outside_safc": controller.motion_outside_safc,
        "desired_motion_outside_safc_in_run": float(np.max(c["motion_outside_safc"])),
        "condition_numbers": decomposition.condition_numbers,
        "active_coordinates_unit": _active_unit(decomposition.E_P2_tilde, result.mode),
        "stopped_early": result.stopped_early,
        "friction_violated": bool(np.min(margins) < 0.0) or any(
            ev.kind == SLIP for ev in result.events),
        "internal_force_fallback_steps": int(np.nansum(c["design_fallback"]))
        if "design_fallback" in c else 0,
        "internal_force_fallback_first_t_s": _first_time(c.get("design_fallback"), t),
        "slip_events": [ev.to_dict() for ev in result.events if ev.kind == SLIP],
        "other_events": [ev.to_dict() for ev in result.events if ev.kind != SLIP],
        "duration_s": duration,
        "dt_s": result.dt,
        "control_period_s": result.period,
        "integrator": result.integrator,
        "contact_model": result.contact_model,
        "wall_time_s": wall_time,
        "real_time_factor": duration / wall_time if wall_time > 0 else None,
    }
    if _is_pure_rotation(decomposition.E_P2_tilde, result.mode):
        sign = float(np.sign(decomposition.E_P2_tilde[0, 2]))
        phi_err = np.degrees(sign * (e[:, 0] - analytic[:, 0]))
        summary["max_phi_error_vs_analytic_deg"] = float(np.max(np.abs(phi_err)))
        summary["max_phi_error_vs_analytic_after_0.1s_deg"] = _after(np.max, np.abs(phi_err),
                                                                     t, 0.1)
        summary["phi_end_deg"] = float(np.degrees(result.object_pose[-1, 2]))
    return summary


def default_out_dir(scenario: Scenario) -> Path:
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{stamp}-{scenario.name}"
    out, n = base, 1
    while out.exists():
        n += 1
        out = base.with_name(f"{base.name}-{n}")
    return out


def run_scenario(scenario: Scenario, out_dir: str | Path | None = None, *,
                 duration: float | None = None, lambda_choice: str | None = None,
                 control_period: float | None = None, dt: float | None = None,
                 contacts: str | None = None, html: bool = False, progress: bool | None = None,
                 write: bool = True) -> RunOutput:
    """Simulate a scenario under the hybrid closure controller and write its files.

    Args:
        scenario: a loaded scenario.
        out_dir: folder for the files (default ``runs/YYYYMMDD-HHMMSS-<name>`` in the current
            folder); it must not exist or be empty, is checked before the simulation starts, and
            appears only when every file is written (:func:`~hybrid_grasp.files.staged_folder`).
        duration: overrides ``simulation.duration`` [s].
        lambda_choice: overrides ``controller.lambda``.
        control_period: overrides ``controller.period`` [s] (checked by the same rules as the
            scenario file's).
        dt: overrides ``simulation.dt`` [s] (the same).
        contacts: overrides ``simulation.contacts`` (``"bilateral"`` or ``"frictional"``; a
            frictional run is preceded by the bilateral run of the same scenario, its
            reference).
        html: also export the meshcat scene (``scene.html``).
        progress: progress bar (None: automatic).
        write: write the files (False: only compute the summary).
    """
    out = Path(out_dir) if out_dir is not None else default_out_dir(scenario)
    sim_settings = scenario.simulation
    overrides = {name: value for name, value in (("duration", duration), ("contacts", contacts),
                                                 ("dt", dt)) if value is not None}
    sim_settings = dataclasses.replace(sim_settings, **overrides)
    # the overrides checked before anything long (without building a controller: an offline
    # design would be made for nothing)
    check_timing(validation.replace_fields(scenario.controller, {
        name: value for name, value in (("lambda_choice", lambda_choice),
                                        ("period", control_period)) if value is not None}),
        sim_settings)
    initial = scenario.grasp().initial_state()
    decomposition = decompose(initial.J, initial.G_O)
    files: dict[str, Path] = {}
    # the folder is checked and staged before the simulation, and appears only when complete
    with staged_folder(out) if write else contextlib.nullcontext() as staging:
        started = time.perf_counter()
        reference = None
        if sim_settings.contacts != "bilateral":
            reference, _, _ = simulate(scenario, dataclasses.replace(
                sim_settings, contacts="bilateral"), lambda_choice, control_period, progress)
        result, controller, grasp = simulate(scenario, sim_settings, lambda_choice,
                                              control_period, progress)
        wall = time.perf_counter() - started
        summary = summarise(scenario, result, controller, decomposition, wall)
        if reference is not None:
            motion = DesiredMotion(grasp.object_pose0, scenario.motion, grasp.mode)
            summary["friction"] = holding_verdict(
                result, reference, [motion.at(float(t)).pose for t in result.t])
        if write:
            files = write_outputs(scenario, grasp, result, summary, staging, html=html,
                                  decomposition=decomposition, reference=reference)
    return RunOutput(summary, result, out, {key: out / p.name for key, p in files.items()})


def simulate(scenario: Scenario, settings, lambda_choice: str | None = None,
             control_period: float | None = None, progress: bool | None = None
             ) -> tuple[SimulationResult, HybridClosureController, object]:
    """One controlled run of a scenario with the given simulation settings (a
    :class:`~hybrid_grasp.simulation.settings.SimulationSettings`, its contact model alone: no
    bilateral reference) and the controller's overrides: (result, controller, grasp), each run
    with its own grasp and controller, the controller wrapped in the decoupling monitor."""
    grasp = scenario.grasp()
    controller = build_controller(scenario, grasp, lambda_choice=lambda_choice,
                                  period=control_period)
    simulator = Simulator(grasp, dt=settings.dt_of(settings.contacts),
                          integrator=settings.integrator,
                          contacts=settings.contacts, frictional=settings.frictional)
    result = simulator.run(DecouplingMonitor(controller, simulator), settings.duration,
                           stop_on_slip=settings.stop_on_slip, progress=progress)
    return result, controller, grasp


def write_outputs(scenario: Scenario, grasp, result: SimulationResult, summary: dict, out: Path,
                  *, html: bool, decomposition, reference: SimulationResult | None = None
                  ) -> dict[str, Path]:
    """Write trajectory.csv, summary.json, figure3.png, friction.png, result.npz
    (and scene.html); a frictional run's figures also show its bilateral ``reference``."""
    files = {}
    cols = trajectory_columns(scenario, result)
    files["trajectory"] = write_csv(out / "trajectory.csv", cols)
    files["summary"] = write_json(out / "summary.json", summary)  # strict: no NaN or Infinity
    files["result"] = result.to_npz(out / "result.npz")
    c = result.controller
    hand_nq = grasp.hand.nq
    picks = np.unique(np.linspace(0, result.t.size - 1, 5).round().astype(int))
    snapshots = [(float(result.t[k]), hand_skeleton(grasp, result.q[k, :hand_nq]),
                  object_outline(grasp, result.pose_at(k))) for k in picks]
    planar = result.mode == "planar"
    phi = planar and _is_pure_rotation(decomposition.E_P2_tilde, "planar")
    if phi:
        named = dict(cols)
        active, active_d, label = (named["phi_deg"][:, None], named["phi_d_deg"][:, None],
                                   "phi [deg]")
    else:
        unit = summary["active_coordinates_unit"]
        active, active_d, label = c["zeta"], c["zeta_d"], f"active coordinates zeta~ [{unit}]"
    if result.contact_model != "bilateral":  # slides and separations, not margins, fail it
        failing = np.any(result.contact_records["contact_state"] != 0, axis=1)
    else:
        failing = np.min(result.friction_margins, axis=1) < 0.0
    overlay = None
    if reference is not None:
        overlay = (reference.t, np.degrees(reference.object_pose[:, 2:3]) if phi
                   else reference.controller["zeta"])
    files["figure3"] = figure3(
        out / "figure3.png", times=result.t, active=active, active_d=active_d,
        f_tilde=c["f_tilde"], f_tilde_d=c["f_tilde_d"], active_label=label, snapshots=snapshots,
        title=f"{scenario.name}: Lambda = {summary['lambda']}"
        + ("" if result.contact_model == "bilateral" else f", {result.contact_model} contacts"),
        planar=planar, f_tilde_before=c["f_tilde_measured"][0], friction_violated=failing,
        bilateral=overlay, violation="friction violated" if reference is None
        else "contacts slide or separate",
    )
    files["friction"] = friction_figure(result, out / "friction.png",
                                        title=f"{scenario.name}, Lambda = {summary['lambda']}")
    if html:
        from .visualization import export_scene_html

        files["scene"] = export_scene_html(
            grasp, result.q[0, :hand_nq], result.pose_at(0), out / "scene.html",
            decomposition=decomposition, animation=result,
        )
    return files
