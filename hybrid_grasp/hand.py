"""The hand: a fixed-base URDF loaded into Pinocchio, in planar or spatial mode.

This is the one module that builds Pinocchio models from URDF files. The file is checked first
(:mod:`hybrid_grasp.urdf_checks`: structure, a fixed base, finite and bounded numbers); after
loading, the bodies Pinocchio built are checked for the physics it accepts silently (mass,
inertia, joint axes). Both raise a :class:`~hybrid_grasp.exceptions.ModelError` naming the link
or joint at fault.

Modes:
    ``"planar"``: motion in the world x-y plane; D = 3 (v_x, v_y, omega_z), d = 2 (f_x, f_y). Every
        joint must move in that plane (revolute about z, prismatic in x-y).
    ``"spatial"``: D = 6 (v_x, v_y, v_z, omega_x, omega_y, omega_z), d = 3.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from . import validation
from .descriptions import resolve_hand
from .exceptions import LinkNotFound, ModelError
from .inertia import check_inertia
from .spatial import Mode, twist_dimension
from .urdf_checks import check_urdf

#: Default gravity [m/s^2] in world axes: in-plane for planar hands, -z for spatial ones.
DEFAULT_GRAVITY = {"planar": (0.0, -9.81, 0.0), "spatial": (0.0, 0.0, -9.81)}

_PLANE_TOL = 1e-10


class HandModel:
    """A fixed-base hand as a Pinocchio model, with its mode (planar or spatial) and gravity.

    Attributes:
        model: the Pinocchio model (do not modify; contact frames are added to copies).
        mode: ``"planar"`` or ``"spatial"``.
        gravity: (3,) gravity acceleration in world axes [m/s^2].
        urdf_path: the file it was loaded from, if any.
        D: dimension of an object twist or wrench, 3 (planar) or 6 (spatial).
        d: dimension of a contact force, 2 (planar) or 3 (spatial).
        nq: size of the configuration vector q.
        nv: number of joint velocities, the paper's M.
    """

    def __init__(
        self,
        model: pin.Model,
        mode: Mode = "spatial",
        *,
        gravity: np.ndarray | None = None,
        urdf_path: Path | None = None,
    ):
        if mode not in DEFAULT_GRAVITY:
            raise ModelError(f"mode must be 'planar' or 'spatial', got {mode!r}")
        self.model = model.copy()
        self.mode: Mode = mode
        self.urdf_path = urdf_path
        g = validation.vector(DEFAULT_GRAVITY[mode] if gravity is None else gravity, "gravity", 3,
                              bound=validation.MAX_GRAVITY, what="a finite 3-vector [m/s^2]")
        if mode == "planar" and g[2] != 0.0:
            raise ModelError(f"planar hands need gravity in the x-y plane, got {g.tolist()}")
        self.gravity = g
        self.model.gravity.linear = g
        self.D = twist_dimension(mode)
        self.d = 2 if mode == "planar" else 3
        self.nq, self.nv = self.model.nq, self.model.nv
        self._link_frames: dict[str, int] = {}  # link -> its first BODY frame, as getFrameId
        for k, frame in enumerate(self.model.frames):
            if frame.type == pin.FrameType.BODY:
                self._link_frames.setdefault(frame.name, k)
        self._check_inertias()
        if mode == "planar":
            self._check_planar()

    @classmethod
    def from_urdf(
        cls, source: str | Path, mode: Mode = "spatial", *, gravity: np.ndarray | None = None
    ) -> HandModel:
        """Load a fixed-base hand from a URDF path, a project hand name or
        an example-robot-data name.

        Examples: ``HandModel.from_urdf("two_finger_planar", "planar")``,
        ``HandModel.from_urdf("allegro_right_hand")``, ``HandModel.from_urdf("my_hand.urdf")``.
        """
        path = resolve_hand(source)
        check_urdf(path)
        try:
            model = pin.buildModelFromUrdf(str(path))
        except Exception as exc:
            raise ModelError(f"Pinocchio cannot build a model from {path}: {exc}") from exc
        return cls(model, mode, gravity=gravity, urdf_path=path)

    # ------------------------------------------------------------------ structure
    @property
    def joint_names(self) -> list[str]:
        """Names of the moving joints, in the order of q."""
        return list(self.model.names[1:])

    @property
    def link_names(self) -> list[str]:
        """Names of the URDF links (Pinocchio BODY frames), including those merged by fixed
        joints."""
        return [f.name for f in self.model.frames if f.type == pin.FrameType.BODY]

    def link_frame_id(self, link: str) -> int:
        """Pinocchio frame index of a link; raises LinkNotFound listing the links that exist."""
        if link not in self._link_frames:
            raise LinkNotFound(link, self.link_names)
        return self._link_frames[link]

    def is_base_link(self, link: str) -> bool:
        """Whether a link is rigidly attached to the world (the palm):
        its contacts have zero J rows."""
        return self.model.frames[self.link_frame_id(link)].parentJoint == 0

    def neutral(self) -> np.ndarray:
        """The neutral configuration (nq,)."""
        return pin.neutral(self.model)

    def configuration(self, joint_values) -> np.ndarray:
        """Validate a configuration vector q (nq,) and return a float copy."""
        return validation.vector(joint_values, "q", self.nq,
                                 what=f"a finite vector of {self.nq} joint values")

    def link_pose(self, q, link: str) -> pin.SE3:
        """World placement of a link's frame at configuration q (nq,) (forward kinematics on a
        new data: for setting up grasps, not for loops; a grasp's state reads its frames)."""
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, self.configuration(q))
        return data.oMf[self.link_frame_id(link)].copy()

    # ------------------------------------------------------------------ checks
    def _check_inertias(self) -> None:
        """Check each moving body as Pinocchio built it (links merged across fixed joints)."""
        for j in range(1, self.model.njoints):
            links = [f.name for f in self.model.frames
                     if f.type == pin.FrameType.BODY and f.parentJoint == j]
            label = "+".join(links) if links else self.model.names[j]
            inertia = self.model.inertias[j]
            check_inertia(f"{label} (body of joint {self.model.names[j]})", inertia.mass,
                          inertia.inertia)

    def _check_planar(self) -> None:
        """Every joint column of the world Jacobian must have zero v_z, omega_x, omega_y."""
        data = self.model.createData()
        rng = np.random.default_rng(0)
        q_random = pin.integrate(self.model, self.neutral(), rng.normal(size=self.nv))
        for q in (self.neutral(), q_random):
            pin.computeJointJacobians(self.model, data, q)
            J_world = np.asarray(data.J).reshape(6, self.nv)  # eigenpy returns (6,) when nv = 1
            out_of_plane = np.abs(J_world[[2, 3, 4], :]).max(axis=0)
            for j in range(1, self.model.njoints):
                columns = slice(self.model.idx_vs[j], self.model.idx_vs[j] + self.model.nvs[j])
                if np.any(out_of_plane[columns] > _PLANE_TOL):
                    name = self.model.names[j]
                    raise ModelError(
                        f"joint {name!r} moves out of the x-y plane; planar mode needs revolute "
                        "joints about z and prismatic joints in the plane",
                        element=name,
                    )
