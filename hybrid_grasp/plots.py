"""Pictures of a run (matplotlib, object-oriented API, PNG files written atomically).

* :func:`figure3` - panels like the paper's Fig. 3: (a) outlines of hand and object at a few
  instants, (b) the active coordinate(s) against their desired values, (c)... one panel per
  internal-force component f~_i against f~_d,i;
* :func:`friction_figure` - friction margins per contact, constraint violation and energy.

Figures are built on :class:`matplotlib.figure.Figure` with an Agg canvas: nothing here touches
pyplot's global state or switches the backend of a user's session.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from scipy.spatial import ConvexHull

from .files import atomic_write
from .grasp import Grasp
from .shapes import Box, Capsule, ConvexMesh
from .simulation.results import SimulationResult


def hand_skeleton(grasp: Grasp, q: np.ndarray) -> list[np.ndarray]:
    """Segments (2, 3) [m] from each hand joint to its children and to the link frames below it,
    at hand configuration q (nq_hand,)."""
    model, data = grasp.model, grasp.data
    pin.framesForwardKinematics(model, data, grasp.configuration(q, grasp.object_pose0))
    segments = []
    for j in range(1, model.njoints):
        if j == grasp.object_joint:
            continue
        parent = model.parents[j]
        segments.append(np.array([data.oMi[parent].translation, data.oMi[j].translation]))
    for frame in model.frames:
        if frame.type == pin.FrameType.BODY and 0 < frame.parentJoint != grasp.object_joint:
            start = data.oMi[frame.parentJoint].translation
            end = data.oMf[model.getFrameId(frame.name)].translation
            if np.linalg.norm(end - start) > 1e-9:
                segments.append(np.array([start, end]))
    return segments


def object_outline(grasp: Grasp, pose: pin.SE3) -> np.ndarray | None:
    """Closed outline (n, 3) [m] of the object's shape at ``pose``, drawn in the x-y plane: a
    box's x-y section, the circle of a sphere (or of a cylinder or capsule standing along z), a
    mesh hull's silhouette; the silhouette of a cylinder or capsule's side otherwise; ``None``
    for an object without a shape."""
    shape = grasp.object.shape
    if shape is None:
        return None
    if isinstance(shape, Box):
        w, h = shape.size[0] / 2.0, shape.size[1] / 2.0
        local = np.array([[-w, -h, 0], [w, -h, 0], [w, h, 0], [-w, h, 0], [-w, -h, 0]])
    elif isinstance(shape, ConvexMesh):
        local = shape.vertices
    else:  # sphere, cylinder, capsule: their surface sampled, seen from above
        radius = shape.radius
        half = getattr(shape, "length", 0.0) / 2.0
        angles = np.linspace(0.0, 2.0 * np.pi, 65)
        ring = np.column_stack([radius * np.cos(angles), radius * np.sin(angles),
                                np.zeros_like(angles)])
        local = np.vstack([ring + [0.0, 0.0, z] for z in (-half, half)])
        if isinstance(shape, Capsule):
            local = np.vstack([local, [[0, 0, half + radius], [0, 0, -half - radius]]])
    world = (local + grasp.object.com) @ pose.rotation.T + pose.translation
    if isinstance(shape, Box):
        return world
    hull = ConvexHull(world[:, :2])
    return world[np.append(hull.vertices, hull.vertices[0])]


def new_figure(width: float, height: float) -> Figure:
    """A matplotlib Figure of width x height inches on its own Agg canvas (no pyplot)."""
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_png(fig: Figure, path: str | os.PathLike, dpi: int = 110) -> Path:
    """Write a figure as PNG, atomically."""
    return atomic_write(path, lambda fh: fig.savefig(fh, dpi=dpi, format="png"), binary=True)


def figure3(path: str | Path, *, times: np.ndarray, active: np.ndarray, active_d: np.ndarray,
            f_tilde: np.ndarray, f_tilde_d: np.ndarray, active_label: str,
            snapshots: Sequence[tuple[float, list[np.ndarray], np.ndarray | None]] = (),
            title: str = "", planar: bool = True,
            f_tilde_before: np.ndarray | None = None,
            friction_violated: np.ndarray | None = None,
            bilateral: tuple[np.ndarray, np.ndarray] | None = None,
            violation: str = "friction violated") -> Path:
    """Panels like Fig. 3: (a) outlines of hand and object, (b) the active coordinate(s) and their
    desired values, (c)... one panel per internal-force component f~_i with f~_d,i.

    Args:
        path: the PNG file to write.
        times: (N,) [s].
        active: (N, k) active coordinates (e.g. phi [deg]).
        active_d: (N, k) their desired values.
        f_tilde: (N, b) internal-force components.
        f_tilde_d: (N, b) their desired values.
        active_label: the title of panel (b).
        snapshots: (t [s], hand segments, object outline) at a few instants, drawn in the x-y
            plane (a projection when ``planar`` is False), one colour per instant (legend).
        title: the figure's title.
        planar: whether the grasp is planar.
        f_tilde_before: (b,) the reading at t_0 before any command, drawn as a marker.
        friction_violated: (N,) whether some contact force is outside its friction cone at each
            time: those intervals are shaded red in every time panel and the title says so (the
            bilateral simulation holds the object regardless; the curves are then not what a real
            hand would do). For a frictional run: where a contact slides or is separated.
        bilateral: (times (N',), active (N', k)) of the same scenario's bilateral run, drawn
            dotted in panel (b) over a frictional run's curves.
        violation: what the shaded intervals are (legend and title).

    The desired curves are drawn dashed on top of the actual ones: where tracking is exact the
    dashes lie on the solid line.
    """
    b = f_tilde.shape[1]
    n_panels = 2 + b
    cols = 3 if n_panels > 4 else 2
    rows = int(np.ceil(n_panels / cols))
    fig = new_figure(4.2 * cols, 3.4 * rows)
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    ax = axes[0]
    colours = colormaps["viridis"](np.linspace(0.0, 0.9, max(len(snapshots), 1)))
    for (t, segments, outline), colour in zip(snapshots, colours, strict=False):
        for j, seg in enumerate(segments):
            ax.plot(seg[:, 0], seg[:, 1], "-o", color=colour, lw=2, ms=3,
                    label=f"t = {t:.2f} s" if j == 0 else None)
        if outline is not None:
            ax.plot(outline[:, 0], outline[:, 1], "-", color=colour, lw=1.2)
    if snapshots:
        ax.legend(fontsize=7, title="hand and object at", title_fontsize=7)
    ax.set_aspect("equal")
    ax.set_title("(a) motion of the object" + ("" if planar else " (x-y projection)"))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax = axes[1]
    for k in range(active.shape[1]):
        suffix = f" {k + 1}" if active.shape[1] > 1 else ""
        ax.plot(times, active[:, k], "-", color=f"C{2 * k}", lw=2.5, alpha=0.6,
                label=f"actual{suffix}")
        ax.plot(times, active_d[:, k], "--", color=f"C{2 * k + 1}", lw=1.2,
                label=f"desired{suffix} (dashed, on top)")
        if bilateral is not None:
            ax.plot(bilateral[0], bilateral[1][:, k], ":", color="k", lw=1.2,
                    label=f"bilateral contacts{suffix} (dotted)")
    ax.set_title(f"(b) {active_label}")
    ax.set_xlabel("t [s]")
    ax.grid(alpha=0.3)
    time_axes = [ax]
    for i in range(b):
        ax = axes[2 + i]
        ax.plot(times, f_tilde[:, i], "-", color="C0", lw=2.5, alpha=0.6, label="actual f~")
        ax.plot(times, f_tilde_d[:, i], "--", color="C1", lw=1.2,
                label="desired f~_d (dashed, on top)")
        if f_tilde_before is not None:
            ax.plot(times[0], f_tilde_before[i], "o", color="C3", ms=4, label="before control")
        ax.set_title(f"({chr(ord('c') + i)}) f~_{i + 1}")
        ax.set_ylabel("[N m]")
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
        time_axes.append(ax)
    violated = friction_violated is not None and bool(np.any(friction_violated))
    for ax in time_axes:
        if violated:
            _shade(ax, times, np.asarray(friction_violated, bool), violation)
        if ax.get_legend_handles_labels()[0]:  # (no active coordinate: a power grasp)
            ax.legend(fontsize=7)
    for ax in axes[n_panels:]:
        ax.axis("off")
    if violated:
        title = (f"{title}: " if title else "") + f"{violation.upper()} in the shaded intervals"
    if title:
        fig.suptitle(title, color="C3" if violated else "black")
    return save_png(fig, path)


def _shade(ax, times: np.ndarray, mask: np.ndarray, label: str) -> None:
    """Shade the intervals of ``times`` where ``mask`` holds (one legend entry)."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    for j, (start, stop) in enumerate(zip(edges[::2], edges[1::2], strict=True)):
        ax.axvspan(times[start], times[min(stop, times.size - 1)], color="C3", alpha=0.15, lw=0,
                   label=label if j == 0 else None)


def friction_figure(result: SimulationResult, path: str | os.PathLike, title: str = "") -> Path:
    """A PNG of the run's contacts: friction margins, then the constraint violation (bilateral
    contacts) or each contact's accumulated slip and its stick / slide / separated state
    (frictional contacts), and the energy.

    ``title`` is prefixed to the figure's title (e.g. the scenario's name)."""
    frictional = result.contact_model != "bilateral"  # (the library's, or the MuJoCo peer's)
    fig = new_figure(8.0, 11.0 if frictional else 9.0)
    axes = fig.subplots(4 if frictional else 3, 1, sharex=True)
    ax_margin, ax_energy = axes[0], axes[-1]
    for i, name in enumerate(result.contact_names):
        ax_margin.plot(result.t, result.friction_margins[:, i],
                       label=f"{name} (mu = {result.mu[i]:g})")
    ax_margin.axhline(0.0, color="k", lw=0.8)
    for j, e in enumerate(result.slip_events):
        ax_margin.axvline(e.t, color="r", lw=0.8, ls=":",
                          label=("slip event (a contact starts to slide)" if frictional else
                                 "slip event (a force leaves its cone)") if j == 0 else None)
    ax_margin.set_ylabel("friction margin\nmu f_n - |f_t| [N]")
    if result.contact_names:
        ax_margin.legend(loc="best", fontsize="small")
    ax_margin.set_title("friction margins (below 0: outside the cone)", fontsize="medium")
    if frictional:
        _contact_state_panels(result, axes[1], axes[2])
    else:
        floor = 1e-18
        axes[1].semilogy(result.t, np.maximum(result.position_violation, floor),
                         label="position [m]")
        axes[1].semilogy(result.t, np.maximum(result.velocity_violation, floor),
                         label="velocity [m/s]")
        axes[1].set_ylabel("constraint violation")
        axes[1].legend(loc="best", fontsize="small")
    ax_energy.plot(result.t, result.energy - (result.energy[0] if result.n_records else 0.0))
    ax_energy.set_ylabel("E(t) - E(0) [J]")
    ax_energy.set_xlabel("t [s]")
    stepping = f"{result.contact_model} contacts" if frictional else result.integrator
    fig.suptitle((f"{title}: " if title else "")
                 + f"{result.mode} simulation, {stepping}, dt = {result.dt:g} s")
    return save_png(fig, path, dpi=100)


def _contact_state_panels(result: SimulationResult, ax_slip, ax_state) -> None:
    """A frictional run's accumulated slip [mm] per designed contact, and its states (one row
    per contact: stick, slide, separated)."""
    records = result.contact_records
    for i, name in enumerate(result.contact_names):
        ax_slip.plot(result.t, 1e3 * records["slip_m"][:, i], label=name)
    ax_slip.set_ylabel("accumulated slip [mm]")
    ax_slip.legend(loc="best", fontsize="small")
    ax_slip.set_title("slip over the object's surface", fontsize="medium")
    styles = {0: ("stick", "C2"), 1: ("slide", "C1"), 2: ("separated", "C3")}
    for label, colour in styles.values():  # (one legend entry each, drawn or not)
        ax_state.plot([], [], "|", color=colour, ms=8, label=label)
    for i, _ in enumerate(result.contact_names):
        state = records["contact_state"][:, i]
        for code, (_, colour) in styles.items():
            on = state == code
            ax_state.plot(result.t[on], np.full(on.sum(), i), "|", color=colour, ms=8)
    ax_state.set_yticks(range(len(result.contact_names)), result.contact_names)
    ax_state.set_ylim(-0.5, len(result.contact_names) - 0.5)
    ax_state.legend(loc="upper right", fontsize="small", ncol=3)
    ax_state.set_title("contact states", fontsize="medium")


#: The measures of a batch drawn by measure_distributions: (result key, label).
BATCH_MEASURES = (
    ("mu_star_statics", "mu* (statics)"),
    ("mu_star_commanded", "mu* (commanded forces)"),
    ("epsilon_l1", "Ferrari-Canny epsilon L1 [N]"),
    ("epsilon_exact", "epsilon, exact cones [N]"),
    ("grasp_isotropy", "isotropy of G_O"),
    ("condition_G_O", "condition number of G_O"),
)


def measure_distributions(results: Sequence[dict], path: str | os.PathLike,
                          title: str = "") -> Path:
    """A PNG of histograms of a batch's measures (one panel per measure present in the ``ok``
    rows: mu*, epsilons, isotropy, the condition number of G_O; infinite values, ``"inf"`` in
    JSON-ready rows, left out and counted in the panel's title)."""
    ok = [r for r in results if r.get("status") == "ok"]

    def values(key: str) -> list:
        if key == "condition_G_O":
            return [r["condition_numbers"].get("G_O") for r in ok]
        return [r.get(key) for r in ok if key in r]

    panels = [(key, label, values(key)) for key, label in BATCH_MEASURES if values(key)]
    cols = 3 if len(panels) > 4 else 2
    rows = max(1, int(np.ceil(len(panels) / cols)))
    fig = new_figure(4.0 * cols, 3.0 * rows)
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False).ravel())
    for ax, (_, label, data) in zip(axes, panels, strict=False):
        numbers = np.array([np.nan if x is None else float(x) for x in data])  # ("inf" too)
        finite = numbers[np.isfinite(numbers)]
        ax.hist(finite, bins=30, color="C0", alpha=0.8)
        missing = len(data) - finite.size
        ax.set_title(label + (f" ({missing} infinite)" if missing else ""), fontsize="medium")
        ax.set_ylabel("grasps")
        ax.grid(alpha=0.3)
    for ax in axes[len(panels):]:
        ax.axis("off")
    fig.suptitle((f"{title}: " if title else "") + f"{len(ok)} grasps analysed, "
                 f"{len(results) - len(ok)} with errors")
    return save_png(fig, path)
