"""Pictures in 3-D: a grasp drawn with meshcat, animations of a run, standalone HTML pages.

The last chapter of the story (model -> contacts -> closure -> internal forces -> control ->
simulation -> visualisation). This is the one module that talks to meshcat; nothing else imports it.

A :class:`GraspScene` starts a local meshcat server (a ``zmq`` subprocess on the loopback interface,
``meshcat.Visualizer()``), draws into it, and kills the server when closed (use it as a context
manager; a scene never closed is killed by meshcat's exit handler). No browser is needed:
:meth:`GraspScene.static_html` asks the server for a standalone page with meshcat's JavaScript
inlined, so the page also works offline.

What is drawn, in world axes [m], under the meshcat node ``/meshcat/grasp`` (which is shifted so
that the framed scene's centre sits at the viewer's origin, the point meshcat's camera orbits):

* the hand: the URDF's visual geometry (meshes, or the primitives of the project's planar hand),
  its collision geometry (the shapes that contacts from geometry touch, translucent blue), or
  both, through Pinocchio's ``pinocchio.visualize.MeshcatVisualizer`` (nodes ``hand/visuals``
  and ``hand/collisions``; ``hand_geometry``);
* the object: its box (``RigidObject.size``; a planar plate gets a small thickness) or, for an
  object given by its inertia, the uniform ellipsoid with that inertia; a triad at Sigma_O;
* contacts (node ``contacts``): a sphere at each contact point on the finger link, its friction cone
  (apex at the point, axis along the inward normal n, half-angle atan(mu), height ``cone_height``;
  a flat wedge in the plane for planar grasps) and the contact force f (eq. (2)'s f, applied by the
  finger on the object) as an arrow of length ``force_scale`` * |f| [m per N];
* closure directions at Sigma_O (node ``directions``), eqs. (21)-(26): for each SAFC row of E~_P2
  (a unit D-vector (v, omega)) an arrow along its linear part v and a ringed arrow along its
  rotation axis omega, and for each SPFC column of Xi (a unit wrench (f, m)) an arrow along its
  force part and a ringed arrow along its moment part; each arrow's length is
  ``direction_length`` times the norm of its part, so both parts of one unit vector share a scale.

Colours: contact points magenta, cones cyan and the object orange (both translucent, so the force
arrows that point into the object stay visible), forces blue, SAFC green, SPFC red.
"""

from __future__ import annotations

import contextlib
import io
import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import zmq
from scipy.spatial import ConvexHull

from .closure import ClosureDecomposition, decompose
from .descriptions import package_dirs_for
from .exceptions import ShapeError, VisualizationError
from .files import atomic_write
from .grasp import Grasp
from .shapes import Box, Capsule, ConvexMesh, Cylinder, Sphere
from .spatial import cross, planar_pose

with warnings.catch_warnings():  # meshcat's server module imports zmq.eventloop (deprecated)
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.animation as mc_animation
    import meshcat.geometry as mg
    from pinocchio.visualize import MeshcatVisualizer

#: Default arrow length per newton of contact force [m/N]: 1 N is drawn 2 cm long.
DEFAULT_FORCE_SCALE = 0.02
#: Default height of the friction cones [m].
DEFAULT_CONE_HEIGHT = 0.02
#: Default length of a unit SAFC / SPFC direction [m].
DEFAULT_DIRECTION_LENGTH = 0.04
#: Default radius of the contact-point spheres [m].
DEFAULT_POINT_RADIUS = 0.003
#: Which of the hand's URDF geometries a scene can draw.
HAND_GEOMETRIES = ("visual", "collision", "both")

COLORS = {
    "object": 0xF08C1E,
    "hand": (0.78, 0.78, 0.80, 0.6),
    "collision": (0.35, 0.55, 0.95, 0.45),
    "point": 0xD000D0,
    "cone": 0x20C8E8,
    "force": 0x1A2FA8,
    "safc": 0x1AA13A,
    "spfc": 0xD02020,
    "background": (1.0, 1.0, 1.0),
}

_SEGMENTS = 24
#: How long to wait for any answer of the meshcat server before giving up [ms].
_SERVER_TIMEOUT_MS = 60_000
_ROOT = "grasp"  # every drawn node lives under /meshcat/grasp
_Y_TO_Z = pin.utils.rotate("x", np.pi / 2)  # three.js cylinders lie along y; ours along z


# ---------------------------------------------------------------------- inputs
@dataclass(frozen=True)
class AnimationFrames:
    """A sampled motion to animate, validated and copied.

    Attributes:
        times: (N,) increasing instants [s].
        q: (N, nq) hand configurations (a whole-model configuration, hand joints first, is cut to
            the hand's nq by :meth:`GraspScene.animate`).
        object_poses: (N,) world placements of Sigma_O.
        forces: (N, L, d) contact forces by the fingers on the object, world axes [N], or ``None``.
    """

    times: np.ndarray
    q: np.ndarray
    object_poses: tuple[pin.SE3, ...]
    forces: np.ndarray | None = None

    @classmethod
    def from_arrays(cls, times, q, object_poses, forces=None) -> AnimationFrames:
        """Build from plain arrays.

        Args:
            times: (N,) [s].
            q: (N, nq) hand (or whole-model) configurations.
            object_poses: a sequence of N ``pin.SE3``, or an (N, 7) array (x, y, z [m], qx, qy, qz,
                qw: Pinocchio's XYZQUAT), or an (N, 3) planar array (x, y [m], theta [rad]).
            forces: (N, L, d) [N], optional.
        """
        times = np.array(times, dtype=float).reshape(-1)
        n = times.size
        if n == 0 or not np.all(np.isfinite(times)) or np.any(np.diff(times) < 0):
            raise ShapeError("times must be a non-empty, finite, non-decreasing (N,) array [s]")
        q = np.array(q, dtype=float, ndmin=2)
        if q.ndim != 2 or q.shape[0] != n or not np.all(np.isfinite(q)):
            raise ShapeError(f"q must be a finite ({n}, nq) array, got shape {q.shape}")
        poses = _poses(object_poses, n)
        if forces is not None:
            forces = np.array(forces, dtype=float)
            if (forces.ndim != 3 or forces.shape[0] != n or forces.shape[2] not in (2, 3)
                    or not np.all(np.isfinite(forces))):
                raise ShapeError(f"forces must be a finite ({n}, L, d) array [N], got shape "
                                 f"{forces.shape}")
            forces.setflags(write=False)
        times.setflags(write=False)
        q.setflags(write=False)
        return cls(times, q, poses, forces)

    @classmethod
    def from_result(cls, result) -> AnimationFrames:
        """From a :class:`hybrid_grasp.simulation.SimulationResult` (its ``t``, ``q``, poses of
        Sigma_O and ``forces``)."""
        poses = [result.pose_at(k) for k in range(result.n_records)]
        return cls.from_arrays(result.t, result.q, poses, result.forces)

    def __len__(self) -> int:
        return self.times.size


def _poses(object_poses, n: int) -> tuple[pin.SE3, ...]:
    if isinstance(object_poses, pin.SE3):
        object_poses = [object_poses]
    as_array = isinstance(object_poses, np.ndarray) or (
        isinstance(object_poses, Sequence) and len(object_poses) > 0
        and not isinstance(object_poses[0], pin.SE3))
    if as_array:
        a = np.array(object_poses, dtype=float, ndmin=2)
        if a.shape == (n, 7):
            return tuple(pin.XYZQUATToSE3(row) for row in a)
        if a.shape[0] == n and a.shape[1] in (3, 4):  # planar (x, y, theta[, unwrapped theta])
            return tuple(planar_pose(row[0], row[1], row[2]) for row in a)
        raise ShapeError(f"object poses must be {n} pin.SE3, an ({n}, 7) XYZQUAT array or an "
                         f"({n}, 3) planar (x, y, theta) array, got shape {a.shape}")
    poses = tuple(object_poses)
    if len(poses) != n or not all(isinstance(p, pin.SE3) for p in poses):
        raise ShapeError(f"expected {n} object poses (pin.SE3), got {len(poses)}")
    return tuple(p.copy() for p in poses)


def _stack_forces(forces, L: int, d: int) -> np.ndarray:
    f = np.array(forces, dtype=float)
    if f.size != L * d or not np.all(np.isfinite(f)):
        raise ShapeError(f"forces must be {L * d} finite values ((Ld,) or (L, d)) [N], got shape "
                         f"{f.shape}")
    out = np.zeros((L, 3))
    out[:, :d] = f.reshape(L, d)
    return out


# ---------------------------------------------------------------------- geometry helpers
def _rotation_to(direction: np.ndarray) -> np.ndarray:
    """A rotation (3, 3) whose z axis is ``direction`` (unit)."""
    z = direction / np.linalg.norm(direction)
    helper = np.eye(3)[int(np.argmin(np.abs(z)))]
    x = cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, cross(z, x), z])


def _homogeneous(rotation: np.ndarray, translation, scale=(1.0, 1.0, 1.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rotation @ np.diag(scale)
    T[:3, 3] = translation
    return T


def _cone_mesh(radius: float, height: float,
               segments: int = _SEGMENTS) -> mg.TriangularMeshGeometry:
    """An open cone: apex at the origin, axis +z, rim of ``radius`` at z = ``height`` [m]."""
    angles = 2 * np.pi * np.arange(segments) / segments
    rim = np.column_stack([radius * np.cos(angles), radius * np.sin(angles),
                           np.full(segments, height)])
    vertices = np.vstack([np.zeros(3), rim])
    faces = [[0, 1 + i, 1 + (i + 1) % segments] for i in range(segments)]
    return mg.TriangularMeshGeometry(vertices, np.array(faces))


def _wedge_mesh(half_width: float, height: float) -> mg.TriangularMeshGeometry:
    """A flat triangle in the local x-z plane: apex at the origin, opening along +z."""
    vertices = np.array([[0.0, 0.0, 0.0], [-half_width, 0.0, height], [half_width, 0.0, height]])
    return mg.TriangularMeshGeometry(vertices, np.array([[0, 1, 2]]))


def _ellipsoid_radii(mass: float, inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Principal axes (3, 3) and semi-axes (3,) [m] of the uniform ellipsoid with this inertia."""
    moments, axes = np.linalg.eigh(0.5 * (inertia + inertia.T))
    total = moments.sum()
    radii = np.sqrt(np.maximum(2.5 / mass * (total - 2.0 * moments), 1e-12))
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    return axes, radii


def _sample(frames: AnimationFrames, fps: float | None) -> np.ndarray:
    """Indices of the frames to draw: all of them, or the nearest sample every 1/fps seconds."""
    if fps is None or len(frames) == 1:
        return np.arange(len(frames))
    t = frames.times
    grid = np.arange(t[0], t[-1] + 0.5 / fps, 1.0 / fps)
    idx = np.clip(np.searchsorted(t, grid), 0, len(t) - 1)
    left = np.clip(idx - 1, 0, len(t) - 1)
    idx = np.where(np.abs(t[left] - grid) <= np.abs(t[idx] - grid), left, idx)
    return np.unique(np.append(idx, len(t) - 1))


# ---------------------------------------------------------------------- the scene
class GraspScene:
    """A grasp drawn in a local meshcat server (see the module docstring for what is drawn).

    Use as ``with GraspScene(grasp) as scene: scene.show(q, pose); html = scene.static_html()``;
    the server process is killed on exit (or by :meth:`close`). A new scene shows the grasp at q0
    and the object's initial pose, without forces.

    Args:
        grasp: the grasp (hand, object, contacts).
        force_scale: arrow length per newton of contact force [m/N].
        cone_height: height of the friction cones [m].
        direction_length: arrow length of a unit SAFC / SPFC direction [m].
        point_radius: radius of the contact spheres [m].
        camera_direction: (3,) from the scene's centre toward the camera, world axes; default: from
            above for planar grasps, from the front, the -y side and above for spatial ones.
        hand_color: RGBA in [0, 1] for every link of the hand (light grey, so that the markers
            stand out), or ``None`` for the URDF's colours.
        hand_geometry: the hand's ``"visual"`` geometry, its ``"collision"`` shapes (those the
            contacts from geometry lie on), or ``"both"``.
    """

    def __init__(self, grasp: Grasp, *, force_scale: float = DEFAULT_FORCE_SCALE,
                 cone_height: float = DEFAULT_CONE_HEIGHT,
                 direction_length: float = DEFAULT_DIRECTION_LENGTH,
                 point_radius: float = DEFAULT_POINT_RADIUS, camera_direction=None,
                 hand_color=COLORS["hand"], hand_geometry: str = "visual"):
        if hand_geometry not in HAND_GEOMETRIES:
            raise ShapeError(f"hand_geometry must be one of {', '.join(HAND_GEOMETRIES)}, got "
                             f"{hand_geometry!r}")
        for name, value in (("force_scale", force_scale), ("cone_height", cone_height),
                            ("direction_length", direction_length), ("point_radius", point_radius)):
            if not np.isfinite(value) or value <= 0:
                raise ShapeError(f"{name} must be a finite number > 0, got {value}")
        if grasp.hand.urdf_path is None:
            raise VisualizationError("the hand has no URDF file (HandModel.urdf_path) to draw")
        self.grasp = grasp
        self.force_scale = float(force_scale)
        self.cone_height = float(cone_height)
        self.direction_length = float(direction_length)
        self.point_radius = float(point_radius)
        self.hand_color = None if hand_color is None else [float(c) for c in hand_color]
        self.hand_geometry = hand_geometry
        planar = grasp.mode == "planar"
        default_dir = (0.25, -0.55, 1.0) if planar else (0.6, -1.0, 0.35)
        direction = np.array(default_dir if camera_direction is None else camera_direction, float)
        if direction.shape != (3,) or not np.all(np.isfinite(direction)) or not np.any(direction):
            raise ShapeError(f"camera_direction must be a finite non-zero 3-vector, got "
                             f"{camera_direction}")
        self.camera_direction = direction
        self._viewer = self._start_server()
        try:
            self._setup()
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ server
    @staticmethod
    def _start_server() -> meshcat.Visualizer:
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL
                viewer = meshcat.Visualizer()
        except Exception as exc:  # meshcat raises RuntimeError / zmq errors
            raise VisualizationError(f"cannot start a local meshcat server: {exc}") from exc
        socket = viewer.window.zmq_socket  # a dead server must not block us forever
        socket.setsockopt(zmq.RCVTIMEO, _SERVER_TIMEOUT_MS)
        socket.setsockopt(zmq.SNDTIMEO, _SERVER_TIMEOUT_MS)
        socket.setsockopt(zmq.LINGER, 0)
        return viewer

    @property
    def server_process(self):
        """The meshcat server's ``subprocess.Popen`` (``None`` once closed)."""
        return None if self._viewer is None else self._viewer.window.server_proc

    @property
    def url(self) -> str | None:
        """The local server's web address (loopback), while it runs."""
        return None if self._viewer is None else self._viewer.url()

    def close(self) -> None:
        """Kill the server process and close the connection (idempotent)."""
        viewer, self._viewer = self._viewer, None
        if viewer is None:
            return
        window = viewer.window
        with contextlib.suppress(Exception):
            window.zmq_socket.close(linger=0)
        proc = window.server_proc
        if proc is not None:
            with contextlib.suppress(ProcessLookupError):
                proc.kill()
            proc.wait()
            for stream in (proc.stdout, proc.stderr):
                if stream is not None:
                    stream.close()

    def __enter__(self) -> GraspScene:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _node(self, path: str) -> meshcat.Visualizer:
        """The node at ``path``, relative to the scene's root ``/meshcat/grasp`` (or absolute)."""
        if self._viewer is None:
            raise VisualizationError("the scene is closed")
        return self._viewer[_ROOT][path] if path else self._viewer[_ROOT]

    # ------------------------------------------------------------------ construction
    def _setup(self) -> None:
        grasp = self.grasp
        hand = grasp.hand
        urdf = str(hand.urdf_path)
        dirs = package_dirs_for(Path(urdf))
        model = hand.model
        # (Pinocchio's visualizer needs a visual model even where only collisions are shown)
        self._hand = MeshcatVisualizer(
            model, pin.buildGeomFromUrdf(model, urdf, pin.GeometryType.COLLISION,
                                         package_dirs=dirs),
            pin.buildGeomFromUrdf(model, urdf, pin.GeometryType.VISUAL, package_dirs=dirs))
        self._hand.initViewer(viewer=self._node(""))
        self._hand.loadViewerModel(rootNodeName="hand", visual_color=self.hand_color,
                                   collision_color=list(COLORS["collision"]))
        shown = self._geometry_types()
        self._hand.displayVisuals(pin.GeometryType.VISUAL in shown)
        self._hand.displayCollisions(pin.GeometryType.COLLISION in shown)
        self._node("/Grid").set_property("visible", False)
        self._node("/Axes").set_property("visible", False)
        self._node("/Background").set_property("top_color", list(COLORS["background"]))
        self._node("/Background").set_property("bottom_color", list(COLORS["background"]))
        self._draw_object()
        self._draw_contacts()
        self.show()  # the initial state, until the caller shows another one

    def _geometry_types(self) -> list[pin.GeometryType]:
        """The hand's geometry models drawn (``hand_geometry``)."""
        return {"visual": [pin.GeometryType.VISUAL], "collision": [pin.GeometryType.COLLISION],
                "both": [pin.GeometryType.VISUAL, pin.GeometryType.COLLISION]}[self.hand_geometry]

    def _placed_geometries(self, q: np.ndarray):
        """(geometry type, geometry object, world placement) of every drawn geometry of the hand
        at q (nq,)."""
        hand = self._hand
        pin.forwardKinematics(hand.model, hand.data, q)
        for kind in self._geometry_types():
            geometry_model, geometry_data = ((hand.visual_model, hand.visual_data)
                                             if kind == pin.GeometryType.VISUAL else
                                             (hand.collision_model, hand.collision_data))
            pin.updateGeometryPlacements(hand.model, hand.data, geometry_model, geometry_data)
            for gid, geom in enumerate(geometry_model.geometryObjects):
                yield kind, geom, geometry_data.oMg[gid]

    def _draw_object(self) -> None:
        obj = self.grasp.object
        material = mg.MeshLambertMaterial(color=COLORS["object"], opacity=0.5)
        node = self._node("object/body")
        shape = obj.shape
        self._object_local = obj.shape_frame
        if isinstance(shape, Box):
            size = np.array(shape.size, float)
            offset = np.zeros(3)
            if size[2] == 0.0:  # a planar plate: a slab just below the plane, markers stay visible
                size[2] = 0.1 * min(size[0], size[1])
                offset[2] = -0.5 * size[2] - self.point_radius
            node.set_object(mg.Box(size.tolist()), material)
            self._object_local = pin.SE3(np.eye(3), obj.com + offset)
        elif isinstance(shape, Sphere):
            node.set_object(mg.Sphere(shape.radius), material)
        elif isinstance(shape, Cylinder | Capsule):
            # meshcat's cylinders stand along y; the shapes' axis is z
            along_z = pin.SE3(pin.utils.rotate("x", np.pi / 2), np.zeros(3))
            node["shaft"].set_object(mg.Cylinder(shape.length, shape.radius), material)
            node["shaft"].set_transform(along_z.homogeneous)
            if isinstance(shape, Capsule):
                for end, sign in (("top", 1.0), ("bottom", -1.0)):
                    node[end].set_object(mg.Sphere(shape.radius), material)
                    node[end].set_transform(_homogeneous(np.eye(3),
                                                         [0.0, 0.0, sign * shape.length / 2]))
        elif isinstance(shape, ConvexMesh):
            hull = ConvexHull(shape.vertices)
            node.set_object(mg.TriangularMeshGeometry(shape.vertices, hull.simplices), material)
        else:
            axes, radii = _ellipsoid_radii(obj.mass, obj.inertia)
            node.set_object(mg.Ellipsoid(radii.tolist()), material)
            self._object_local = pin.SE3(axes, obj.com)
        self._object_extent = (0.5 * float(np.linalg.norm(shape.extent)) if shape is not None
                               else float(_ellipsoid_radii(obj.mass, obj.inertia)[1].max()))
        self._node("object/frame").set_object(mg.triad(0.5 * self.direction_length))

    def _draw_contacts(self) -> None:
        grasp = self.grasp
        planar = grasp.mode == "planar"
        sphere = mg.Sphere(self.point_radius)
        for i, name in enumerate(grasp.names):
            base = f"contacts/{i}_{name}"
            point_material = mg.MeshLambertMaterial(color=COLORS["point"])
            self._node(f"{base}/point").set_object(sphere, point_material)
            radius = self.cone_height * float(grasp.mu[i])
            shape = _wedge_mesh if planar else _cone_mesh
            cone = shape(radius, self.cone_height)
            self._node(f"{base}/cone").set_object(
                cone, mg.MeshLambertMaterial(color=COLORS["cone"], opacity=0.45, transparent=True))
            self._make_arrow(f"{base}/force", COLORS["force"], 0.35 * self.point_radius)

    def _make_arrow(self, path: str, color: int, radius: float, *, ring: bool = False) -> None:
        """An arrow along its node's +z: unit shaft (scaled to the length) and a head at its tip."""
        material = mg.MeshLambertMaterial(color=color)
        self._node(f"{path}/shaft").set_object(mg.Cylinder(1.0, radius), material)
        head = mg.Cylinder(4.0 * radius, radiusTop=0.0, radiusBottom=2.0 * radius)
        self._node(f"{path}/head").set_object(head, material)
        if ring:  # marks an axis (rotation or moment) rather than a translation or a force
            torus_r = 3.0 * radius
            self._node(f"{path}/ring").set_object(
                mg.Cylinder(0.6 * radius, radius=torus_r), mg.MeshLambertMaterial(color=color,
                                                                                   opacity=0.5))

    def _place_arrow(self, path: str, start, vector) -> None:
        """Point the arrow at ``path`` from ``start`` along ``vector`` [m] (hidden if ~zero)."""
        vector = np.asarray(vector, float)
        length = float(np.linalg.norm(vector))
        visible = length > 1e-9
        R = _rotation_to(vector) if visible else np.eye(3)
        length = max(length, 1e-9)
        node = self._node(path)
        node.set_transform(_homogeneous(R, start))
        shaft = _homogeneous(_Y_TO_Z, [0.0, 0.0, 0.5 * length], (1.0, length, 1.0))
        node["shaft"].set_transform(shaft)
        node["head"].set_transform(_homogeneous(_Y_TO_Z, [0.0, 0.0, length]))
        node["ring"].set_transform(_homogeneous(_Y_TO_Z, [0.0, 0.0, 0.55 * length]))
        node.set_property("visible", visible)

    # ------------------------------------------------------------------ drawing a state
    def show(self, q=None, object_pose: pin.SE3 | None = None, *,
             decomposition: ClosureDecomposition | None = None, forces=None,
             directions: bool = True) -> None:
        """Draw the grasp at one state.

        Args:
            q: (nq,) hand configuration; default the grasp's q0.
            object_pose: world placement of Sigma_O; default the initial pose.
            decomposition: the closure decomposition whose SAFC (E~_P2) and SPFC (Xi) directions
                are drawn at Sigma_O; default ``decompose(J, G_O)`` at this state.
            forces: (Ld,) or (L, d) contact forces by the fingers on the object, world axes [N];
                ``None`` hides the force arrows.
            directions: draw the SAFC and SPFC directions.
        """
        grasp = self.grasp
        q = grasp.q0 if q is None else grasp.hand.configuration(q)
        pose = grasp.object_pose0 if object_pose is None else object_pose
        kin = grasp.state(q, pose)
        self._hand.display(q)
        self._place_object(pose, self._node(""))
        f = None if forces is None else _stack_forces(forces, grasp.L, grasp.d)
        self._place_contacts(kin, f, self._node(""))
        self._node("directions").delete()
        if directions:
            dec = decompose(kin.J, kin.G_O, warn=False) if decomposition is None else decomposition
            self._draw_directions(dec, pose.translation)
        self._shown_q, self._shown_pose = q.copy(), pose.copy()
        self.frame_camera()

    def _place_object(self, pose: pin.SE3, target) -> None:
        target["object/body"].set_transform((pose * self._object_local).homogeneous)
        target["object/frame"].set_transform(pose.homogeneous)

    def _place_contacts(self, kin, forces: np.ndarray | None, target, *,
                        animated: bool = False) -> None:
        """Place points, cones and force arrows at ``kin``; ``target`` is the viewer or a frame."""
        grasp = self.grasp
        planar = grasp.mode == "planar"
        for i, name in enumerate(grasp.names):
            base = f"contacts/{i}_{name}"
            point, normal = kin.points[i], kin.normals[i]
            target[f"{base}/point"].set_transform(_homogeneous(np.eye(3), point))
            if planar:  # local x = in-plane tangent, y = world z, z = normal: the wedge lies in x-y
                t = kin.tangents[i, 0]
                R = np.column_stack([t, cross(normal, t), normal])
            else:
                R = _rotation_to(normal)
            target[f"{base}/cone"].set_transform(_homogeneous(R, point))
            if not animated:
                vector = np.zeros(3) if forces is None else self.force_scale * forces[i]
                self._place_arrow(f"{base}/force", point, vector)
            elif forces is not None:
                self._animate_arrow(target, f"{base}/force", point, self.force_scale * forces[i])

    def _animate_arrow(self, frame, path: str, start, vector) -> None:
        length = max(float(np.linalg.norm(vector)), 1e-9)
        R = _rotation_to(vector) if length > 1e-9 else np.eye(3)
        frame[path].set_transform(_homogeneous(R, start))
        frame[f"{path}/shaft"].set_property("scale", "vector3", [1.0, length, 1.0])
        frame[f"{path}/shaft"].set_property("position", "vector3", [0.0, 0.0, 0.5 * length])
        frame[f"{path}/head"].set_property("position", "vector3", [0.0, 0.0, length])

    def _draw_directions(self, dec: ClosureDecomposition, origin: np.ndarray) -> None:
        D = dec.G_O.shape[0]
        radius = 0.3 * self.point_radius
        groups = (("safc", dec.E_P2_tilde, COLORS["safc"]), ("spfc", dec.Xi.T, COLORS["spfc"]))
        for label, rows, color in groups:
            for k, row in enumerate(rows):
                if D == 3:
                    linear, angular = np.array([row[0], row[1], 0.0]), np.array([0.0, 0.0, row[2]])
                else:
                    linear, angular = np.asarray(row[:3]), np.asarray(row[3:])
                for part, vector, ring in (("linear", linear, False), ("angular", angular, True)):
                    path = f"directions/{label}_{k}/{part}"
                    if np.linalg.norm(vector) < 1e-9:
                        continue
                    self._make_arrow(path, color, radius, ring=ring)
                    self._place_arrow(path, origin, self.direction_length * vector)

    # ------------------------------------------------------------------ camera
    def frame_camera(self, *, target=None, distance: float | None = None) -> None:
        """Aim the default camera at the shown hand and object.

        Args:
            target: (3,) world point looked at [m]; default the centre of the hand's visual
                geometry, the object and the contacts.
            distance: camera distance to the target [m]; default fits all of them in view.
        """
        centres, radii = self._scene_spheres()
        lower = (centres - radii[:, None]).min(axis=0)
        upper = (centres + radii[:, None]).max(axis=0)
        centre = 0.5 * (lower + upper) if target is None else np.asarray(target, float)
        radius = float(np.max(np.linalg.norm(centres - centre, axis=1) + radii))
        # meshcat's camera: vertical field of view 75 deg; fit the bounding sphere with a margin
        dist = 1.7 * max(radius, 0.02) if distance is None else float(distance)
        offset = dist * self.camera_direction / np.linalg.norm(self.camera_direction)
        # meshcat's orbit camera always looks at the viewer's origin: shift the scene instead
        self._node("").set_transform(_homogeneous(np.eye(3), -centre))
        # the camera object lives in meshcat's y-up "rotated" frame: (x, y, z) -> (x, z, -y)
        self._node("/Cameras/default/rotated/<object>").set_property(
            "position", [float(offset[0]), float(offset[2]), float(-offset[1])])

    def _scene_spheres(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounding spheres (centres (K, 3), radii (K,)) [m] of the shown hand, object, contacts."""
        centres, radii = [], []
        for _, geom, placement in self._placed_geometries(self._shown_q):
            shape = geom.geometry  # (a mesh's vertices are already scaled by meshScale)
            shape.computeLocalAABB()
            centres.append(placement.act(np.asarray(shape.aabb_center)))
            radii.append(float(shape.aabb_radius))
        centres.append((self._shown_pose * self._object_local).translation)
        radii.append(self._object_extent)
        kin = self.grasp.state(self._shown_q, self._shown_pose)
        centres += list(kin.points)
        radii += [self.cone_height] * self.grasp.L
        return np.array(centres), np.array(radii)

    # ------------------------------------------------------------------ animation
    def animate(self, frames, *, fps: float | None = 30.0, play: bool = True,
                repetitions: int = 1) -> int:
        """Record an animation of a run (meshcat ``Animation``) into the scene.

        Args:
            frames: an :class:`AnimationFrames`; a mapping with keys ``times``, ``q``,
                ``object_poses`` and optionally ``forces`` (see
                :meth:`AnimationFrames.from_arrays`); or a
                :class:`~hybrid_grasp.simulation.SimulationResult` (anything with ``t``, ``q``,
                ``object_pose`` and ``forces``; see :meth:`AnimationFrames.from_result`).
            fps: frames per second of the animation; the nearest samples are drawn (``None``: one
                frame per sample).
            play: start playing when the page opens.
            repetitions: how many times it plays.

        The hand, the object, the contact points and cones follow the frames; the force arrows
        too when ``frames.forces`` is given (they are hidden otherwise); the SAFC / SPFC
        directions stay as :meth:`show` drew them. Replaces any previous animation.

        Returns:
            The number of animation frames.
        """
        if isinstance(frames, Mapping):
            frames = AnimationFrames.from_arrays(**frames)
        elif not isinstance(frames, AnimationFrames):
            if not all(hasattr(frames, name) for name in ("t", "q", "object_pose", "forces")):
                raise ShapeError("frames must be AnimationFrames, a mapping of arrays or a "
                                 f"SimulationResult, got {type(frames).__name__}")
            frames = AnimationFrames.from_result(frames)
        grasp = self.grasp
        nq = grasp.hand.nq
        if frames.q.shape[1] < nq:
            raise ShapeError(f"q has {frames.q.shape[1]} columns; the hand has nq = {nq}")
        if frames.forces is not None and frames.forces.shape[1:] != (grasp.L, grasp.d):
            raise ShapeError(f"forces must be (N, {grasp.L}, {grasp.d}), got {frames.forces.shape}")
        rate = 30.0 if fps is None else float(fps)
        indices = _sample(frames, fps)
        t0 = frames.times[0]
        anim = mc_animation.Animation(default_framerate=rate)
        for k in indices:
            q = frames.q[k, :nq]
            pose = frames.object_poses[k]
            frame_index = int(round((frames.times[k] - t0) * rate)) if fps is not None else int(k)
            with anim.at_frame(self._node(""), frame_index) as frame:
                # tracks hold position and quaternion only; a mesh scale stays from show()
                for kind, geom, placement in self._placed_geometries(q):
                    frame[self._hand.getViewerNodeName(geom, kind)].set_transform(
                        placement.homogeneous)
                self._place_object(pose, frame)
                kin = grasp.state(q, pose)
                forces = None
                if frames.forces is not None:
                    forces = np.zeros((grasp.L, 3))
                    forces[:, : grasp.d] = frames.forces[k]
                self._place_contacts(kin, forces, frame, animated=True)
        self._call(self._viewer.set_animation, anim, play=play, repetitions=int(repetitions))
        for i, name in enumerate(grasp.names):
            self._node(f"contacts/{i}_{name}/force").set_property(
                "visible", frames.forces is not None)
        return len(indices)

    # ------------------------------------------------------------------ output
    def static_html(self) -> str:
        """A standalone HTML page of the scene (meshcat's JavaScript inlined: works offline)."""
        if self._viewer is None:
            raise VisualizationError("the scene is closed")
        return self._call(self._viewer.static_html)

    @staticmethod
    def _call(method, *args, **kwargs):
        """Call a meshcat method, re-raising a server timeout as a VisualizationError."""
        try:
            return method(*args, **kwargs)
        except zmq.ZMQError as exc:
            raise VisualizationError(f"the meshcat server did not answer: {exc}") from exc

    def save_html(self, path: str | os.PathLike) -> Path:
        """Write :meth:`static_html` to ``path`` atomically (a temporary file, then os.replace)."""
        html = self.static_html()
        return atomic_write(path, lambda fh: fh.write(html))


def export_scene_html(grasp: Grasp, q, object_pose: pin.SE3 | None, path: str | os.PathLike, *,
                      decomposition: ClosureDecomposition | None = None, forces=None,
                      animation=None, **scene_options) -> Path:
    """Draw a grasp and write it as a standalone HTML page, atomically; the server is killed after.

    Args:
        grasp: the grasp.
        q: (nq,) hand configuration (``None``: q0).
        object_pose: world placement of Sigma_O (``None``: the initial pose).
        path: the ``.html`` file to write (its folder must exist).
        decomposition: drawn SAFC / SPFC directions; default computed at (q, object_pose).
        forces: (Ld,) or (L, d) contact forces [N] at that state, or ``None``.
        animation: an optional run to animate: AnimationFrames, a mapping of arrays or a
            SimulationResult (see :meth:`GraspScene.animate`).
        **scene_options: passed to :class:`GraspScene` (``force_scale``, ``cone_height``, ...).

    Returns:
        The path written.
    """
    with GraspScene(grasp, **scene_options) as scene:
        scene.show(q, object_pose, decomposition=decomposition, forces=forces)
        if animation is not None:
            scene.animate(animation)
        return scene.save_html(path)
