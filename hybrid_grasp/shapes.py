"""Shapes of grasped objects: a box, a cylinder, a sphere, a capsule, or the convex hull of a mesh.

Each shape is given in its own frame, centred on its centroid (a mesh is shifted so that the
centroid of its convex hull is the origin), and knows its volume, its rotational inertia at
uniform density and its collision geometry for coal (the collision library that ships with
Pinocchio). Cylinders and capsules have their axis along z; ``length`` is the length of the
cylindrical part (a capsule adds a half-sphere of ``radius`` at each end).

Mass properties come from coal's own ``computeVolume`` and ``computeMomentofInertiaRelatedToCOM``
(scaled from unit density to the given mass), except a box's, whose closed form also covers a
thin plate (a zero side; :func:`hybrid_grasp.inertia.box_inertia`). Meshes (STL, OBJ, ... as coal's
loader reads them, in float precision) are replaced by their convex hull, which is what a contact
with a rigid hand can touch.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import coal
import numpy as np

from . import validation
from .exceptions import ConfigurationError, ModelError
from .inertia import box_inertia

#: The shapes a scenario's ``object.shape`` can name.
SHAPES = ("box", "cylinder", "sphere", "capsule", "mesh")


class Shape:
    """A solid in its own frame, centred on its centroid (see the module docstring)."""

    kind: str

    def geometry(self) -> coal.CollisionGeometry:
        """The coal collision geometry, in the shape's frame."""
        raise NotImplementedError

    @property
    def volume(self) -> float:
        """[m^3]."""
        return float(self.geometry().computeVolume())

    def inertia(self, mass: float) -> np.ndarray:
        """(3, 3) rotational inertia about the centroid, shape axes [kg m^2], at uniform density
        for ``mass`` [kg]."""
        geometry = self.geometry()
        return mass / float(geometry.computeVolume()) * np.array(
            geometry.computeMomentofInertiaRelatedToCOM())

    def face_planes(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The planes of a polyhedral shape's faces in its frame: outward unit normals (F, 3)
        and offsets (F,) [m], the solid being ``normals @ x <= offsets``; ``None`` for a curved
        shape."""
        return None

    @property
    def extent(self) -> np.ndarray:
        """(3,) the sides of the shape's axis-aligned bounding box [m] (for drawing)."""
        geometry = self.geometry()
        geometry.computeLocalAABB()
        box = geometry.aabb_local
        return np.array(box.max_) - np.array(box.min_)


def _length(value, name: str, *, allow_zero: bool = False) -> float:
    return validation.real(value, name, positive=not allow_zero, nonnegative=allow_zero,
                           high=validation.MAX_LENGTH, unit="[m]")


@dataclass(frozen=True)
class Box(Shape):
    """A box of sides ``size`` (3,) [m] along its axes; the third side may be 0 (a thin plate)."""

    size: tuple[float, float, float]
    kind: str = field(default="box", init=False)

    def __post_init__(self):
        size = validation.vector(self.size, "size", 3, bound=validation.MAX_LENGTH,
                                 what="3 box sides [m]")
        if min(size[0], size[1]) <= 0.0 or size[2] < 0.0:
            raise ConfigurationError("size", self.size, "positive box sides [m] (the third may "
                                     "be 0: a thin plate)")
        object.__setattr__(self, "size", tuple(size.tolist()))

    def geometry(self) -> coal.Box:
        return coal.Box(*self.size)

    @property
    def volume(self) -> float:
        return float(np.prod(self.size))

    def inertia(self, mass: float) -> np.ndarray:
        return box_inertia(mass, np.array(self.size))

    def face_planes(self) -> tuple[np.ndarray, np.ndarray]:
        """Six faces, or the four sides of a thin plate (its edge faces along x and y)."""
        axes = 2 if self.size[2] == 0.0 else 3
        normals = np.vstack([np.eye(3)[:axes], -np.eye(3)[:axes]])
        half = np.array(self.size[:axes]) / 2.0
        return normals, np.concatenate([half, half])

    @property
    def extent(self) -> np.ndarray:
        return np.array(self.size)


@dataclass(frozen=True)
class _Round(Shape):
    """A shape of revolution about z given by ``radius`` and ``length`` [m] (coal's
    ``coal_type(radius, length)``)."""

    radius: float
    length: float
    coal_type = None
    zero_length = False  # whether the length may be 0

    def __post_init__(self):
        object.__setattr__(self, "radius", _length(self.radius, "radius"))
        object.__setattr__(self, "length", _length(self.length, "length",
                                                   allow_zero=self.zero_length))

    def geometry(self) -> coal.CollisionGeometry:
        return self.coal_type(self.radius, self.length)


@dataclass(frozen=True)
class Cylinder(_Round):
    """A cylinder of ``radius`` and ``length`` [m], its axis along z."""

    kind: str = field(default="cylinder", init=False)
    coal_type = coal.Cylinder


@dataclass(frozen=True)
class Sphere(Shape):
    """A sphere of ``radius`` [m]."""

    radius: float
    kind: str = field(default="sphere", init=False)

    def __post_init__(self):
        object.__setattr__(self, "radius", _length(self.radius, "radius"))

    def geometry(self) -> coal.Sphere:
        return coal.Sphere(self.radius)


@dataclass(frozen=True)
class Capsule(_Round):
    """A capsule: a cylinder of ``radius`` and ``length`` [m] along z capped by half-spheres
    (``length`` may be 0: a sphere)."""

    kind: str = field(default="capsule", init=False)
    coal_type = coal.Capsule
    zero_length = True


@dataclass(frozen=True)
class ConvexMesh(Shape):
    """The convex hull of a mesh file, scaled by ``scale`` (the file's unit in metres), shifted so
    that the hull's centroid is the origin.

    Attributes:
        offset: (3,) the hull's centroid in the file's frame [m] (after scaling).
        vertices: (n, 3) the hull's vertices in the shape's frame [m].
    """

    path: Path
    scale: float = 1.0
    kind: str = field(default="mesh", init=False)

    def __post_init__(self):
        path = Path(self.path)
        if not path.is_file():
            raise ModelError(f"no mesh file {path} (looked for {path.resolve()})")
        scale = validation.real(self.scale, "scale", positive=True, high=validation.MAX_LENGTH)
        try:
            mesh = coal.MeshLoader().load(str(path), np.full(3, scale))
            mesh.buildConvexHull(True, "Qt")
            hull = mesh.convex
        except Exception as exc:  # coal raises plain errors for unreadable or flat meshes
            lines = [line for line in str(exc).splitlines() if line.startswith("message:")]
            reason = (lines[0] if lines else str(exc).splitlines()[0])[:200]
            raise ModelError(f"mesh {path}: cannot build its convex hull ({reason})") from exc
        if hull is None or not hull.computeVolume() > 0.0:
            raise ModelError(f"mesh {path}: its convex hull has no volume (a flat mesh?)")
        offset = np.array(hull.computeCOM(), float)
        points = np.array(hull.points(), float) - offset
        if float(np.abs(points).max()) > validation.MAX_LENGTH:
            raise ModelError(f"mesh {path}: larger than {validation.MAX_LENGTH:g} m (scale "
                             f"{scale:g}: is the file in millimetres?)")
        vertices = coal.StdVec_Vec3s()
        for point in points:
            vertices.append(point)
        object.__setattr__(self, "path", path)
        object.__setattr__(self, "scale", scale)
        object.__setattr__(self, "offset", offset)
        object.__setattr__(self, "vertices", points)
        object.__setattr__(self, "_hull", coal.Convex.convexHull(vertices, True, "Qt"))
        object.__setattr__(self, "_planes", distinct_planes(
            np.array(self._hull.normals()), -np.array(self._hull.offsets())))

    def geometry(self) -> coal.ConvexBase:
        return self._hull

    def face_planes(self) -> tuple[np.ndarray, np.ndarray]:
        """The hull's faces (coplanar triangles, whose planes agree to 1e-6, make one face)."""
        return self._planes


def distinct_planes(normals: np.ndarray, offsets: np.ndarray, tol: float = 1e-6
                     ) -> tuple[np.ndarray, np.ndarray]:
    """The distinct planes among (F, 3) unit normals and (F,) offsets (coal's hull has one plane
    per triangle, ``normal @ x + offset = 0``; the offsets given here are already negated). Two
    triangles of one face differ by the mesh file's single precision (up to about 4e-7 in their
    normals once the face is turned in the file), hence the default ``tol``."""
    kept: list[int] = []
    for k in range(len(offsets)):
        if not any(np.abs(normals[k] - normals[j]).max() <= tol and abs(offsets[k] - offsets[j])
                   <= tol for j in kept):
            kept.append(k)
    return normals[kept], offsets[kept]


def shape_from_table(kind: str, *, size=None, radius=None, length=None, mesh=None,
                     scale: float = 1.0) -> Shape:
    """A shape from a scenario's keys (``object.shape`` and its dimensions)."""
    validation.choice(kind, "shape", SHAPES)
    needs = {"box": {"size"}, "cylinder": {"radius", "length"}, "sphere": {"radius"},
             "capsule": {"radius", "length"}, "mesh": {"mesh"}}[kind]
    given = {name for name, value in (("size", size), ("radius", radius), ("length", length),
                                      ("mesh", mesh)) if value is not None}
    if given != needs:
        raise ConfigurationError("shape", kind, f"given with exactly its dimensions (a {kind} "
                                 f"needs {', '.join(sorted(needs))}; got "
                                 f"{', '.join(sorted(given)) or 'none'})")
    if kind == "box":
        return Box(size)
    if kind == "cylinder":
        return Cylinder(radius, length)
    if kind == "sphere":
        return Sphere(radius)
    if kind == "capsule":
        return Capsule(radius, length)
    return ConvexMesh(Path(mesh), scale)
