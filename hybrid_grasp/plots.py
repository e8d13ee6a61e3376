"""Pictures of a run: panels like the paper's Fig. 3 (matplotlib, PNG).

The friction margins, constraint violation and energy are drawn by
:meth:`hybrid_grasp.results.SimulationResult.plot`. Files are written atomically.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from .contacts import Grasp  # noqa: E402
from .results import atomic_write  # noqa: E402


def hand_skeleton(grasp: Grasp, q: np.ndarray) -> list[np.ndarray]:
    """Segments (2, 3) [m] from each joint to its children and to the link frames below it."""
    model = grasp.hand.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    segments = []
    for j in range(1, model.njoints):
        parent = model.parents[j]
        segments.append(np.array([data.oMi[parent].translation, data.oMi[j].translation]))
    for frame in model.frames:
        if frame.type == pin.FrameType.BODY and frame.parentJoint > 0:
            start = data.oMi[frame.parentJoint].translation
            end = data.oMf[model.getFrameId(frame.name)].translation
            if np.linalg.norm(end - start) > 1e-9:
                segments.append(np.array([start, end]))
    return segments


def object_outline(grasp: Grasp, pose: pin.SE3) -> np.ndarray | None:
    """Closed outline (5, 3) [m] of a box object's x-y section at ``pose``, or None if not a box."""
    size = grasp.object.size
    if size is None:
        return None
    w, h = size[0] / 2.0, size[1] / 2.0
    corners = np.array([[-w, -h, 0], [w, -h, 0], [w, h, 0], [-w, h, 0], [-w, -h, 0]])
    local = corners + grasp.object.com
    return local @ pose.rotation.T + pose.translation


def figure3(path: str | Path, *, times: np.ndarray, active: np.ndarray, active_d: np.ndarray,
            f_tilde: np.ndarray, f_tilde_d: np.ndarray, active_label: str,
            snapshots: Sequence[tuple[list[np.ndarray], np.ndarray | None]] = (),
            title: str = "", planar: bool = True,
            f_tilde_before: np.ndarray | None = None) -> Path:
    """Panels like Fig. 3: (a) outlines of hand and object, (b) the active coordinate(s) and their
    desired values, (c)... one panel per internal-force component f~_i with f~_d,i.

    Args:
        times: (N,) [s]; active, active_d: (N, k) active coordinates (e.g. phi [deg]);
        f_tilde, f_tilde_d: (N, b); snapshots: (hand segments, object outline) at a few instants,
        drawn in the x-y plane (a projection when ``planar`` is False); f_tilde_before: (b,) the
        reading at t_0 before any command, drawn as a marker.
    """
    b = f_tilde.shape[1]
    n_panels = 2 + b
    cols = 3 if n_panels > 4 else 2
    rows = int(np.ceil(n_panels / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), squeeze=False)
    axes = axes.ravel()
    ax = axes[0]
    colours = plt.cm.viridis(np.linspace(0.0, 0.9, max(len(snapshots), 1)))
    for (segments, outline), colour in zip(snapshots, colours, strict=False):
        for seg in segments:
            ax.plot(seg[:, 0], seg[:, 1], "-o", color=colour, lw=2, ms=3)
        if outline is not None:
            ax.plot(outline[:, 0], outline[:, 1], "-", color=colour, lw=1.2)
    ax.set_aspect("equal")
    ax.set_title("(a) motion of the object" + ("" if planar else " (x-y projection)"))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax = axes[1]
    for k in range(active.shape[1]):
        suffix = f" {k + 1}" if active.shape[1] > 1 else ""
        ax.plot(times, active_d[:, k], "--", color=f"C{2 * k + 1}", label=f"desired{suffix}")
        ax.plot(times, active[:, k], "-", color=f"C{2 * k}", label=f"actual{suffix}")
    ax.set_title(f"(b) {active_label}")
    ax.set_xlabel("t [s]")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    for i in range(b):
        ax = axes[2 + i]
        ax.plot(times, f_tilde_d[:, i], "--", color="C1", label="desired f~_d")
        ax.plot(times, f_tilde[:, i], "-", color="C0", label="actual f~")
        if f_tilde_before is not None:
            ax.plot(times[0], f_tilde_before[i], "o", color="C3", ms=4, label="before control")
        ax.set_title(f"({chr(ord('c') + i)}) f~_{i + 1}")
        ax.set_ylabel("[N m]")
        ax.set_xlabel("t [s]")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    for ax in axes[n_panels:]:
        ax.axis("off")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, path)


def _save(fig, path: str | Path) -> Path:
    target = atomic_write(path, lambda fh: fig.savefig(fh, dpi=110, format="png"), binary=True)
    plt.close(fig)
    return target
