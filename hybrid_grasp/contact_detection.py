"""Contacts found from geometry: the hand's collision shapes against the object's shape.

The hand's ``<collision>`` elements are read into a Pinocchio geometry model (coal shapes, placed
by forward kinematics); the object's :class:`~hybrid_grasp.shapes.Shape` joins it, placed at its
centre of gravity G with the body axes, paired with every link shape, so that one
``pinocchio.computeDistances`` call measures all pairs. For every link shape within
``tolerance`` of the object, coal's signed distance gives the nearest points (on the link, on the
object), the gap (negative: a penetration) and the unit direction from the link into the object,
which is the inward contact normal of :mod:`hybrid_grasp.contacts`.

Which body the normal is fixed to (``normal_on``) follows the smooth surface of the pair, decided
from the feature of the object's shape at its nearest point: a face of a box or of a mesh's hull
(whose plane then gives the normal exactly), the side or a cap of a cylinder, any point of a sphere
or a capsule gives ``"object"`` (a fingertip on a face keeps the face's normal as the grasp moves);
an edge or a vertex of the object (a box corner, a hull's edge, a cylinder's rim) gives ``"link"``
(the corner rests on the link's surface, whose normal it keeps). Contacts of links that move
together (joined by fixed joints, as a fingertip link and its phalanx) at one place (within
:data:`MERGE_RADIUS` or the tolerance, normals within :data:`MERGE_ANGLE`) are one contact: the
deepest, or of equal gaps the most distal link's.

Planar objects are thin plates (no thickness): for the distance queries they are given
:data:`PLANAR_THICKNESS` along z, which changes no distance in the x-y plane.

A link lying along a face of a box or of a mesh's hull (a line or patch contact) gives its extreme
points on the face instead of one nearest point: the two end points of a cylinder or capsule lying
on it, the corners of a box lying flat on it, each with the face's normal; so does an object lying
on a flat face of a box or convex link (a box's corners on a palm). The points are the corners or
ends of one shape that lie inside the other's face, not the clipped polygon: a rod lying across a
face narrower than itself gives one point. Each point's normal belongs to the face it lies on: a
link's ends on the object's face ``"object"``, the object's corners on a link's face ``"link"``.

Penetrations: coal's EPA gives the direction of a penetration; for pairs of polyhedra it runs to
:data:`EPA_TOLERANCE`, and a nearest point gives its face's normal only when coal's direction
agrees with it (:data:`FACE_ANGLE`). A pair whose direction is undefined even after a repeated
query is a ModelError. Known limits: coal 3.0's sphere-cylinder distance is wrong when the
sphere's centre is inside the cylinder (a penetration deeper than the sphere's radius), and a
mesh hull's faces are told apart by their planes, so next to a face bent by less than about
1e-4 rad a strip of its neighbour reads as an edge.

Cost: one ``computeDistances`` call over every link-object pair, then numpy over the touching
pairs only (about 46 ``constraintDynamics`` calls' worth of time for the Allegro hand's 21 link
shapes against a box, ``pytest benchmarks --benchmark-only -k "geometry or unit"``).
"""

from __future__ import annotations

import itertools
import math
import weakref
from collections.abc import Sequence
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from . import validation
from .contacts import Contact, NormalBody
from .descriptions import package_dirs_for
from .exceptions import ModelError
from .hand import HandModel
from .rigid_object import RigidObject
from .shapes import Box, Capsule, Cylinder, Shape, Sphere, distinct_planes

#: Default distance below which a link and the object touch [m].
DEFAULT_TOLERANCE = 1e-4
#: A nearest point within this of a face's plane lies on that face [m] (edges and vertices lie on
#: two or more).
FEATURE_TOL = 1e-6
#: A link touching a face at points farther apart than this [m] lies along it (a line or patch
#: contact, reported by its end points).
LINE_MIN_LENGTH = 1e-3
#: Contacts of one rigid body closer than this [m] (or the tolerance, if smaller) ...
MERGE_RADIUS = 1e-4
#: ... and with normals within this angle [rad] are one contact.
MERGE_ANGLE = math.radians(10.0)
#: The displacement [m] of a degenerate query's repetition (see ContactDetector._distance).
NUDGE = 1e-12
#: coal's EPA tolerance [m] and iteration cap for pairs of polyhedra (see _make_signed).
EPA_TOLERANCE, EPA_ITERATIONS = 1e-8, 1000
#: A nearest point on a face gives that face's normal only when coal's direction is within this
#: angle [rad] of it, or the pair is not penetrating by more than 10 FEATURE_TOL (EPA places the
#: nearest points of a penetration to about 1e-6 m only: a point near an edge can seem to lie on
#: one face, and is then an edge's point, with coal's direction; at a touch, or within that
#: depth, the face's normal is the better answer).
FACE_ANGLE = math.radians(1.0)
#: The z extent given to a planar object's plate for distance queries [m].
PLANAR_THICKNESS = 0.1


@dataclass(frozen=True)
class GeometricContact:
    """One contact found from geometry (world axes, at the configuration it was found at).

    Attributes:
        link: the hand link whose collision shape touches the object.
        point: (3,) the nearest point on the link's surface [m].
        object_point: (3,) the nearest point on the object's surface [m].
        normal: (3,) inward unit normal, from the link into the object.
        normal_on: ``"link"`` or ``"object"``, the body the normal is fixed to.
        gap: signed distance [m]; negative for a penetration.
    """

    link: str
    point: np.ndarray
    object_point: np.ndarray
    normal: np.ndarray
    normal_on: NormalBody
    gap: float

    def to_contact(self, mu: float, name: str | None = None, mode: str = "spatial") -> Contact:
        """The :class:`~hybrid_grasp.contacts.Contact` declaring it (world frame, at the point on
        the link; planar: its x-y components)."""
        d = 2 if mode == "planar" else 3
        return Contact(self.link, self.point[:d], self.normal[:d], mu, "world", name,
                       self.normal_on)


class ContactDetector:
    """The collision geometry of one hand and one object, queried at any configuration.

    Args:
        hand: a hand loaded from a URDF file with ``<collision>`` elements.
        obj: the object, with a shape.
        tolerance: links closer than this to the object touch it [m].
    """

    def __init__(self, hand: HandModel, obj: RigidObject, *,
                 tolerance: float = DEFAULT_TOLERANCE):
        if hand.urdf_path is None:
            raise ModelError("contacts from geometry need a hand loaded from a URDF file")
        if obj.shape is None:
            raise ModelError("contacts from geometry need the object's shape (object.shape)")
        self.hand = hand
        self.object = obj
        self.tolerance = validation.real(tolerance, "tolerance", positive=True,
                                         high=validation.MAX_LENGTH, unit="[m]")
        self.geometry_model = collision_model(hand)
        if self.geometry_model.ngeoms == 0:
            raise ModelError(f"{hand.urdf_path}: no <collision> geometry: contacts from geometry "
                             "need the links' collision shapes")
        self._shape = query_geometry(obj.shape, hand.mode)
        self._links = [hand.model.frames[g.parentFrame].name
                       for g in self.geometry_model.geometryObjects]
        # the face planes of the polyhedral link shapes, and the corners of those whose extreme
        # points do not depend on the direction (boxes, convex meshes; see _patch)
        self._link_planes = [_geometry_planes(g.geometry)
                             for g in self.geometry_model.geometryObjects]
        self._link_ends = [_corners(g.geometry) for g in self.geometry_model.geometryObjects]
        self._link_extended = [not isinstance(g.geometry, coal.Sphere)
                               for g in self.geometry_model.geometryObjects]
        self._link_reach = [_reach(g.geometry) + self.tolerance
                            for g in self.geometry_model.geometryObjects]
        # the object as one more geometry, placed on the world before each query, paired with
        # every link shape: one computeDistances call measures every pair in C++
        self._object_index = self.geometry_model.addGeometryObject(
            pin.GeometryObject("object", 0, 0, pin.SE3.Identity(), self._shape))
        for i in range(self._object_index):
            self.geometry_model.addCollisionPair(pin.CollisionPair(i, self._object_index))
        self.geometry_data = self.geometry_model.createData()
        polyhedral = isinstance(self._shape, coal.Box | coal.ConvexBase)
        for request, geometry in zip(self.geometry_data.distanceRequests,
                                     self.geometry_model.geometryObjects, strict=False):
            _make_signed(request, polyhedral and isinstance(geometry.geometry,
                                                            coal.Box | coal.ConvexBase))
        # live views of the per-shape results and placements (updated in place by each
        # computeDistances; indexing the containers anew costs a binding call each time)
        self._results = list(self.geometry_data.distanceResults)
        self._placements = list(self.geometry_data.oMg)
        self.data = hand.model.createData()
        self._shape_frame = obj.shape_frame
        self._planes = obj.shape.face_planes()
        self._object_ends = _corners(self._shape)
        self._depth = {f.name: _frame_depth(hand.model, i) for i, f in
                       enumerate(hand.model.frames)}
        self._parent_joint = {f.name: f.parentJoint for f in hand.model.frames}

    def object_placement(self, object_pose: pin.SE3) -> pin.SE3:
        """The world placement of the object's shape: at G, in the body axes."""
        return object_pose * self._shape_frame

    def find(self, q, object_pose: pin.SE3) -> list[GeometricContact]:
        """Every link-object contact within the tolerance at hand configuration q (nq,) and
        object pose, in the order of the hand's collision shapes (one per touching pair, merged
        across fixed joints; see the module docstring)."""
        shape_pose = self._measure(q, object_pose)
        near = [pair for pair in self._pairs(shape_pose) if pair[1] <= self.tolerance]
        if not near:
            return []
        results = [result for _, _, result in near]
        on_link = np.array([result.getNearestPoint1() for result in results])
        on_object = np.array([result.getNearestPoint2() for result in results])
        faces, smooth = self._features((on_object - shape_pose.translation) @ shape_pose.rotation)
        normals = np.array([result.normal for result in results])
        normals /= np.linalg.norm(normals, axis=1)[:, None]
        on_face = faces >= 0  # a face's normal exactly (coal's direction is as exact as GJK)
        if on_face.any():
            face_normals = -(self._planes[0][faces[on_face]] @ shape_pose.rotation.T)
            shallow = np.array([gap for _, gap, _ in near])[on_face] > -10.0 * FEATURE_TOL
            agree = shallow | (np.einsum("kd,kd->k", face_normals, normals[on_face])
                               >= math.cos(FACE_ANGLE))
            normals[np.flatnonzero(on_face)[agree]] = face_normals[agree]
            edge = np.flatnonzero(on_face)[~agree]  # (see FACE_ANGLE)
            faces[edge], smooth[edge] = -1, False
        ends, end_gaps = self._object_ends_toward(normals, on_link, shape_pose)
        # how many of the object's candidate points touch each contact's plane: the one that
        # touches is always among them, a patch on the link's face needs another
        if end_gaps is None:
            near_ends = np.zeros(len(near), dtype=int)
        else:  # (and within reach of the link's shape: its bounding sphere about its origin)
            centres = np.array([self._placements[i].translation for i, _, _ in near])
            reach = np.array([self._link_reach[i] for i, _, _ in near])
            within = np.linalg.norm(ends - centres[:, None, :], axis=2) <= reach[:, None]
            near_ends = np.count_nonzero((end_gaps <= self.tolerance) & within, axis=1)
        found: list[GeometricContact] = []
        for k, (index, gap, _) in enumerate(near):
            contact = GeometricContact(self._links[index], on_link[k], on_object[k], normals[k],
                                       "object" if smooth[k] else "link", gap)
            link_side = faces[k] >= 0 and self._link_extended[index]
            object_side = self._link_planes[index] is not None and (
                near_ends[k] >= 2 or (link_side and near_ends[k] >= 1))
            if link_side or object_side:
                found += self._patch(contact, index, int(faces[k]), shape_pose,
                                     ends[k] if object_side else None,
                                     end_gaps[k] if object_side else None) or [contact]
            else:
                found.append(contact)
        return self._merged(found)

    def _features(self, local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For nearest points (k, 3) on the object's surface, in its frame: the index (k,) of the
        face of a polyhedral object each lies inside (-1 on an edge or a vertex, or for a curved
        shape), and whether each lies on a smooth patch of the surface (k,) (inside a face, on a
        sphere, a capsule, a cylinder's side or cap; not on an edge or a vertex)."""
        shape = self.object.shape
        if self._planes is not None:
            normals, offsets = self._planes
            on = np.abs(local @ normals.T - offsets) <= FEATURE_TOL
            single = on.sum(axis=1) == 1
            return np.where(single, on.argmax(axis=1), -1), single
        none = np.full(len(local), -1)
        if isinstance(shape, Sphere | Capsule):
            return none, np.ones(len(local), dtype=bool)
        if isinstance(shape, Cylinder):
            on_side = np.abs(np.hypot(local[:, 0], local[:, 1]) - shape.radius) <= FEATURE_TOL
            on_cap = np.abs(local[:, 2]) >= shape.length / 2.0 - FEATURE_TOL
            return none, on_side != on_cap
        raise ModelError(f"no contact features for a {type(shape).__name__}")

    def _object_ends_toward(self, normals: np.ndarray, points: np.ndarray, shape_pose: pin.SE3
                            ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """For K contacts (inward normals (K, 3), points on the links (K, 3)): the object's
        points that can lie on a flat link face there, world axes (K, m, 3) (its vertices, or a
        cylinder's or a capsule's two end points toward the face), and their gaps to each
        contact's plane (K, m); ``(None, None)`` for a sphere."""
        R, t = shape_pose.rotation, shape_pose.translation
        if self._object_ends is not None:
            world = self._object_ends @ R.T + t
            if self.hand.mode == "planar":  # a plate's corners at each contact's height (its
                ends = np.repeat(world[None], len(normals), axis=0)  # slab's are not corners)
                ends[:, :, 2] = points[:, None, 2]
            else:
                ends = np.broadcast_to(world, (len(normals), *world.shape))
        elif isinstance(self._shape, coal.Cylinder | coal.Capsule):
            away = -normals @ R  # (K, 3): toward the link, in the shape's frame
            radial = away if isinstance(self._shape, coal.Capsule) else away * [1.0, 1.0, 0.0]
            size = np.linalg.norm(radial, axis=1)
            radial = radial / np.where(size > 1e-9, size, 1.0)[:, None]
            half = np.array([0.0, 0.0, self._shape.halfLength])
            local = np.stack([half + self._shape.radius * radial,
                              -half + self._shape.radius * radial], axis=1)  # (K, 2, 3)
            ends = local @ R.T + t
            if not isinstance(self._shape, coal.Capsule):  # an end face toward the link: no line
                ends = np.where((size > 1e-9)[:, None, None], ends, np.nan)
        else:
            return None, None
        gaps = np.einsum("kmd,kd->km", ends - points[:, None, :], normals)
        return ends, np.where(np.isnan(gaps), np.inf, gaps)

    def _patch(self, contact: GeometricContact, index: int, face: int, shape_pose: pin.SE3,
               object_ends: np.ndarray | None, object_gaps: np.ndarray | None
               ) -> list[GeometricContact]:
        """A line or patch contact: where the pair touches inside a flat face (of a polyhedral
        object, or of a box or convex link shape), the extreme points of the other shape that
        lie on that face (a rod's two ends, a box's corners on a face, a box object's corners on
        a link's face), each with the pair's normal; empty when the contact is a single point.
        ``object_ends``, ``object_gaps``: the object's candidate points (m, 3) and their gaps to
        the contact's plane (m,) (:meth:`_object_ends_toward`), or ``None``."""
        link_planes = self._link_planes[index]
        if face < 0 and link_planes is None:
            return []
        n, tol = contact.normal, self.tolerance
        link_ends = None
        if face >= 0:
            link_ends = self._link_ends[index]
            placement = self._placements[index]
            if link_ends is None:
                link_ends = _support_points(self.geometry_model.geometryObjects[index].geometry,
                                            placement.rotation.T @ n)
            link_ends = _world(link_ends, placement)
        link_gaps = None if link_ends is None else (contact.object_point - link_ends) @ n
        close = (0 if link_gaps is None else int(np.count_nonzero(link_gaps <= tol))) + (
            0 if object_gaps is None else int(np.count_nonzero(object_gaps <= tol)))
        if close < 2:
            return []
        on_link, on_object, gaps, bodies = [], [], [], []
        if link_gaps is not None:  # the link's extreme points on the object's face
            feet = link_ends + link_gaps[:, None] * n
            keep = (link_gaps <= tol) & _inside(  # (sideways: on the face, to FEATURE_TOL)
                (feet - shape_pose.translation) @ shape_pose.rotation, self._planes, FEATURE_TOL)
            on_link.append(link_ends[keep])
            on_object.append(feet[keep])
            gaps.append(link_gaps[keep])
            bodies += ["object"] * int(np.count_nonzero(keep))  # (on the object's face)
        if object_gaps is not None and link_planes is not None:
            placement = self._placements[index]
            if _on_one_face(placement.actInv(contact.point), link_planes):
                feet = object_ends - object_gaps[:, None] * n  # the object's points on the face
                keep = (object_gaps <= tol) & _inside(
                    (feet - placement.translation) @ placement.rotation, link_planes,
                    FEATURE_TOL)
                on_link.append(feet[keep])
                on_object.append(object_ends[keep])
                gaps.append(object_gaps[keep])
                bodies += ["link"] * int(np.count_nonzero(keep))  # (corners on the link's face)
        if not gaps:
            return []
        on_link, on_object = np.vstack(on_link), np.vstack(on_object)
        gaps = np.concatenate(gaps)
        kept: list[int] = []
        axes = 2 if self.hand.mode == "planar" else 3  # (a plate's slab: z is not a direction)
        for k in range(len(gaps)):  # coinciding corners of the two shapes are one point
            if all(np.linalg.norm(on_link[k, :axes] - on_link[j, :axes]) > tol for j in kept):
                kept.append(k)
        if len(kept) < 2 or max(float(np.linalg.norm(on_link[a] - on_link[b])) for a in kept
                                for b in kept) <= LINE_MIN_LENGTH:
            return []
        return [GeometricContact(contact.link, on_link[k], on_object[k], n, bodies[k],
                                 float(gaps[k])) for k in kept]

    def link_gaps(self, q, object_pose: pin.SE3) -> dict[str, float]:
        """The signed distance [m] of each link with a collision shape to the object (its
        smallest over the link's shapes)."""
        gaps: dict[str, float] = {}
        for index, gap, _ in self._pairs(self._measure(q, object_pose)):
            link = self._links[index]
            gaps[link] = min(gap, gaps.get(link, np.inf))
        return gaps

    def _measure(self, q, object_pose: pin.SE3) -> pin.SE3:
        """Place the hand at q (nq,) and the object at its pose, and measure every link-object
        pair with one ``pinocchio.computeDistances`` call; the object shape's placement."""
        q = self.hand.configuration(q)
        if not isinstance(object_pose, pin.SE3):
            raise ModelError(f"object_pose must be a pin.SE3, got {type(object_pose).__name__}")
        shape_pose = self.object_placement(object_pose)
        self.geometry_model.geometryObjects[self._object_index].placement = shape_pose
        pin.computeDistances(self.hand.model, self.data, self.geometry_model,
                             self.geometry_data, q)
        return shape_pose

    def _pairs(self, shape_pose: pin.SE3):
        """(collision shape index, signed distance, coal result) for every collision shape of the
        hand, as last measured."""
        for index, result in enumerate(self._results):
            gap = result.min_distance
            # (the direction matters, and is checked, only where the link may touch)
            if not gap > self.tolerance and not (math.isfinite(gap) and _has_direction(result)):
                gap, result = self._distance(index, shape_pose)
            yield index, float(gap), result

    def _distance(self, index: int, target: pin.SE3):
        """coal's signed distance of one pair (link shape ``index``, the object at ``target``) and
        its result, for the degenerate pairs: a sphere centred exactly on a face has no defined
        direction (coal returns NaN, or a zero normal), so the query is repeated with the link
        moved by NUDGE, far below any tolerance; a pair still without a direction is a
        ModelError, never a NaN normal."""
        geometry = self.geometry_model.geometryObjects[index].geometry
        placement = self._placements[index]
        request = self.geometry_data.distanceRequests[index]
        for shift in (0.0, NUDGE):
            result = coal.DistanceResult()
            moved = placement if shift == 0.0 else pin.SE3(placement.rotation,
                                                           placement.translation + shift)
            gap = coal.distance(geometry, moved, self._shape, target, request, result)
            if math.isfinite(gap) and _has_direction(result) and math.isfinite(
                    float(np.sum(result.getNearestPoint1()))):
                return float(gap), result
        raise ModelError(f"coal's distance between link {self._links[index]!r} and the object "
                         f"has no direction at this configuration (gap {gap:.3g} m: a degenerate "
                         "penetration, such as a sphere centred on the object's axis)")

    def _merged(self, found: list[GeometricContact]) -> list[GeometricContact]:
        """One contact per place on bodies that move together: contacts of one rigid body within
        MERGE_RADIUS of each other and with normals within MERGE_ANGLE are one, the deepest (of
        equal gaps, the most distal link's); two shapes of one body touching the object at one
        place from different sides stay two contacts."""
        if len(found) < 2:
            return found
        twins = _twins(found, [self._parent_joint[c.link] for c in found],
                       min(self.tolerance, MERGE_RADIUS))
        if np.count_nonzero(twins) == len(found):  # (each contact with itself only)
            return found
        kept: list[int] = []  # indices into found
        for i, contact in enumerate(found):
            twin = next((k for k, j in enumerate(kept) if twins[j, i]), None)
            if twin is None:
                kept.append(i)
                continue
            other = found[kept[twin]]
            deeper = contact.gap < other.gap - FEATURE_TOL
            level = abs(contact.gap - other.gap) <= FEATURE_TOL
            if deeper or (level and self._depth[contact.link] > self._depth[other.link]):
                kept[twin] = i
        return [found[i] for i in kept]


def _has_direction(result: coal.DistanceResult) -> bool:
    """Whether coal's result has a unit direction (coal returns NaN, or zeros, where the pair's
    direction is undefined)."""
    normal = result.normal
    return all(map(math.isfinite, normal)) and float(normal @ normal) > 0.25


def _twins(found: list[GeometricContact], bodies: list[int], radius: float) -> np.ndarray:
    """(n, n) bool: which pairs of the contacts lie on one body (``bodies``: their parent
    joints) within ``radius`` [m] of each other with normals within MERGE_ANGLE (the diagonal is
    True)."""
    points = np.array([c.point for c in found])
    normals = np.array([c.normal for c in found])
    body = np.array(bodies)
    return ((body[:, None] == body[None, :])
            & (np.linalg.norm(points[:, None] - points[None], axis=2) <= radius)
            & (normals @ normals.T >= math.cos(MERGE_ANGLE)))


def _reach(geometry) -> float:
    """The radius [m] of a sphere about a shape's origin that contains it."""
    geometry.computeLocalAABB()
    return float(geometry.aabb_radius + np.linalg.norm(np.array(geometry.aabb_center)))


def _world(points: np.ndarray | None, placement: pin.SE3) -> np.ndarray | None:
    """Points (k, 3) of a placed shape's frame in world axes (``None`` stays ``None``)."""
    return None if points is None else points @ placement.rotation.T + placement.translation


def _corners(geometry) -> np.ndarray | None:
    """The vertices (k, 3) of a box or a convex hull in its frame (the points of it that can lie
    on a plane, whatever the plane); ``None`` for curved shapes."""
    if isinstance(geometry, coal.Box):
        return np.array(list(itertools.product([-1.0, 1.0], repeat=3))) * np.array(
            geometry.halfSide)
    if isinstance(geometry, coal.ConvexBase):
        return np.array(geometry.points())
    return None


def _support_points(geometry, direction: np.ndarray) -> np.ndarray | None:
    """The points of an extended shape that can lie on a plane facing ``direction`` (unit, the
    shape's frame): a box's corners, a convex hull's vertices (:func:`_corners`), the two end
    points of a cylinder's or a capsule's surface toward the plane; ``None`` for a sphere and for
    a cylinder whose end face faces the plane."""
    corners = _corners(geometry)
    if corners is not None:
        return corners
    if isinstance(geometry, coal.Cylinder | coal.Capsule):
        radial = np.array([direction[0], direction[1], 0.0])
        if isinstance(geometry, coal.Capsule):
            radial = direction  # the end spheres' points toward the plane
        elif np.linalg.norm(radial) < 1e-9:  # the axis faces the plane: an end face, not a line
            return None
        radial = radial / np.linalg.norm(radial)
        ends = np.array([[0.0, 0.0, geometry.halfLength], [0.0, 0.0, -geometry.halfLength]])
        return ends + geometry.radius * radial
    return None


def _geometry_planes(geometry) -> tuple[np.ndarray, np.ndarray] | None:
    """The face planes (outward normals (F, 3), offsets (F,)) of a coal box or convex shape, in
    its frame; ``None`` for curved shapes."""
    if isinstance(geometry, coal.Box):
        return Box(tuple(2.0 * np.array(geometry.halfSide))).face_planes()
    if isinstance(geometry, coal.ConvexBase):
        return distinct_planes(np.array(geometry.normals()), -np.array(geometry.offsets()))
    return None


def _on_one_face(point: np.ndarray, planes: tuple[np.ndarray, np.ndarray]) -> bool:
    """Whether a point (3,) of a polyhedron's surface, in its frame, lies inside one face."""
    normals, offsets = planes
    return int(np.sum(np.abs(normals @ point - offsets) <= FEATURE_TOL)) == 1


def _inside(points: np.ndarray, planes: tuple[np.ndarray, np.ndarray],
            tolerance: float) -> np.ndarray:
    """Whether each point (k, 3), in a polyhedron's frame, lies within ``tolerance`` of its solid
    (k,)."""
    return np.all(points @ planes[0].T - planes[1] <= tolerance, axis=1)


def _frame_depth(model: pin.Model, frame_id: int) -> int:
    """How many frames lie between a frame and the world (its distance along the tree)."""
    depth = 0
    while frame_id != 0:
        frame_id = model.frames[frame_id].parentFrame
        depth += 1
    return depth


#: The collision models that :func:`link_surface_distances` reads (and never modifies), by hand,
#: each with its shapes' indices by link name.
_COLLISION_MODELS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def collision_model(hand: HandModel) -> pin.GeometryModel:
    """The hand's URDF ``<collision>`` shapes as a Pinocchio geometry model."""
    return pin.buildGeomFromUrdf(hand.model, str(hand.urdf_path), pin.GeometryType.COLLISION,
                                 package_dirs=package_dirs_for(hand.urdf_path))


def _make_signed(request: coal.DistanceRequest, polyhedra: bool = False
                 ) -> coal.DistanceRequest:
    """A distance request for signed distances (penetrations negative), GJK to 1e-10 m; for a
    pair of polyhedra (boxes, convex meshes) EPA to EPA_TOLERANCE too: at coal's default (1e-6)
    its penetration normals of box pairs are off by up to 46 deg in 3 % of shallow penetrations
    (against a separating-axis test), at 1e-8 by none. (Tighter EPA is unreliable on curved
    shapes in coal 3.0, which keep its default.)"""
    request.enable_signed_distance = True
    request.gjk_tolerance = 1e-10
    if polyhedra:
        request.epa_tolerance = EPA_TOLERANCE
        request.epa_max_iterations = EPA_ITERATIONS
    return request


def query_geometry(shape: Shape, mode: str) -> coal.CollisionGeometry:
    """The object's coal geometry for contact queries, in the shape's frame (a planar plate gets
    :data:`PLANAR_THICKNESS` along z; a thin plate in spatial mode is a ModelError)."""
    if isinstance(shape, Box) and shape.size[2] == 0.0:
        if mode != "planar":
            raise ModelError("a thin plate (a box with a zero side) has no surface to touch in "
                             "spatial mode")
        return coal.Box(shape.size[0], shape.size[1], PLANAR_THICKNESS)
    return shape.geometry()


def link_surface_distances(hand: HandModel, q, links: Sequence[str],
                           points: np.ndarray) -> list[float | None]:
    """Signed distances [m] of world points (L, 3) to the collision shapes of their links at
    hand configuration q (the smallest over a link's shapes; negative inside), ``None`` for a
    link without collision shapes (or a hand without any): how far declared contact points are
    from the finger's surface."""
    points = validation.array(points, "points", shape=(len(links), 3))
    if hand.urdf_path is None:
        return [None] * len(links)
    if hand not in _COLLISION_MODELS:  # (built once per hand: a dataset's rows share their hand)
        model = collision_model(hand)
        shapes: dict[str, list[int]] = {}
        for k, g in enumerate(model.geometryObjects):
            shapes.setdefault(hand.model.frames[g.parentFrame].name, []).append(k)
        _COLLISION_MODELS[hand] = model, shapes
    model, shapes = _COLLISION_MODELS[hand]
    data = model.createData()
    pin.updateGeometryPlacements(hand.model, hand.model.createData(), model, data,
                                 hand.configuration(q))
    distances: list[float | None] = []
    for link, point in zip(links, points, strict=True):
        gaps = [_point_distance(point, model.geometryObjects[k].geometry, data.oMg[k])
                for k in shapes.get(link, ())]
        distances.append(min(gaps) if gaps else None)
    return distances


def _point_distance(point: np.ndarray, geometry, placement: pin.SE3) -> float:
    """Signed distance [m] of a point (3,) to a placed coal geometry (a cylinder in closed form:
    coal's sphere-cylinder distance measures a point on a cap to the side wall)."""
    if isinstance(geometry, coal.Cylinder):
        local = placement.actInv(np.asarray(point, float))
        radial = math.hypot(local[0], local[1]) - geometry.radius
        axial = abs(local[2]) - geometry.halfLength
        if radial <= 0.0 and axial <= 0.0:
            return max(radial, axial)
        return math.hypot(max(radial, 0.0), max(axial, 0.0))
    gap = coal.distance(coal.Sphere(_PROBE_RADIUS), pin.SE3(np.eye(3), point), geometry,
                        placement, _make_signed(coal.DistanceRequest()), coal.DistanceResult())
    return float(gap) + _PROBE_RADIUS


def point_gaps(obj: RigidObject, object_pose: pin.SE3, points: np.ndarray,
               mode: str = "spatial") -> np.ndarray | None:
    """Signed distances (L,) [m] of world points (L, 3) to the object's surface at a pose
    (negative inside), or ``None`` for an object without a shape: how far declared contact
    points are from the object."""
    points = validation.array(points, "points", shape=(None, 3))
    if obj.shape is None:
        return None
    shape = query_geometry(obj.shape, mode)
    placement = object_pose * obj.shape_frame
    return np.array([_point_distance(p, shape, placement) for p in points])


#: Radius of the sphere standing for a point in :func:`point_gaps` [m].
_PROBE_RADIUS = 1e-9
