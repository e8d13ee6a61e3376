"""Tests of hybrid_grasp.contact_detection: contacts found from the hand's collision shapes and
the object's shape, and scenario files whose contacts name only their links."""

from __future__ import annotations

import copy
import itertools
import math
import tomllib
import warnings

import coal
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybrid_grasp import HandModel, RigidObject, decompose, load_scenario
from hybrid_grasp.contact_detection import (
    ContactDetector,
    GeometricContact,
    link_surface_distances,
    point_gaps,
)
from hybrid_grasp.exceptions import ContactGeometryWarning, ModelError, ScenarioError
from hybrid_grasp.experiment import run_scenario
from hybrid_grasp.scenario import builtin_scenarios, parse_scenario
from hybrid_grasp.shapes import Box, Capsule, ConvexMesh, Cylinder, Sphere
from tests.meshes import write_stl
from tests.urdfs import joint, link, robot

PAPER = tomllib.loads(builtin_scenarios()["paper-sec8"].read_text())
SOURCE = str(builtin_scenarios()["paper-sec8"])
#: The paper hand's collision rods have a radius of 1e-7 m (urdf/two_finger_planar.urdf).
ROD = 1e-7


def _links_only(data: dict) -> dict:
    """The paper's scenario with each contact given by its link (and mu, name) alone."""
    data = copy.deepcopy(data)
    data["contacts"] = [{"name": c["name"], "link": c["link"], "mu": c["mu"]}
                        for c in data["contacts"]]
    return data


def test_the_papers_contacts_are_recovered_from_geometry():
    typed = load_scenario().grasp()
    found = parse_scenario(_links_only(PAPER), source=SOURCE).grasp()
    assert found.normal_on == ("link", "link", "object")  # corners on links, a tip on a face
    s, t = found.initial_state(), typed.initial_state()
    np.testing.assert_allclose(s.points, t.points, rtol=0, atol=1e-6)
    np.testing.assert_allclose(s.normals, t.normals, rtol=0, atol=1e-6)
    assert decompose(s.J, s.G_O).dims == decompose(t.J, t.G_O).dims


def test_the_paper_run_from_geometry_meets_the_same_figures():
    scenario = parse_scenario(_links_only(PAPER), source=SOURCE)
    found = run_scenario(scenario, write=False, duration=0.3, progress=False).summary
    typed = run_scenario(load_scenario(), write=False, duration=0.3, progress=False).summary
    for key in ("max_phi_error_vs_analytic_deg", "max_phi_error_vs_analytic_after_0.1s_deg",
                "min_friction_margin_N"):
        assert found[key] == pytest.approx(typed[key], abs=1e-5), key
    assert found["decoupling_residual_motion"] <= 1e-8
    assert found["max_constraint_violation_m"] <= 1e-9


def test_contacts_auto_and_near():
    data = copy.deepcopy(PAPER)
    data["contacts"] = "auto"
    data["geometry"] = {"mu": 0.3}
    grasp = parse_scenario(data, source=SOURCE).grasp()
    assert grasp.links == ("finger1_link1", "finger1_link2", "finger2_tip")
    data = _links_only(PAPER)
    data["contacts"][0]["near"] = [-0.02, 0.02]
    assert parse_scenario(data, source=SOURCE).grasp().L == 3


@pytest.mark.parametrize(("edit", "key", "message"), [
    (lambda d: d["contacts"][0].update(link="finger2_link1"), "contacts[0].link",
     "'finger2_link1' does not touch the object at q0 (within 0.0001 m); the links that do: "
     "finger1_link1, finger1_link2, finger2_tip"),
    (lambda d: d["contacts"][0].update(normal_on="object"), "contacts[0].normal_on",
     "is taken from the geometry when point and normal are not given"),
    (lambda d: d.update(contacts="auto"), "geometry.mu", "is required"),
    (lambda d: d.update(geometry={"tolerance": -1.0}), "geometry.tolerance",
     "must be a finite number"),
])
def test_contacts_from_geometry_errors_name_the_key(edit, key, message):
    data = _links_only(PAPER)
    edit(data)
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data, source=SOURCE)
    assert str(info.value).startswith(f"{key}: ") and message in str(info.value), str(info.value)


def test_an_object_without_a_shape_or_a_hand_without_collisions_is_refused(tmp_path):
    hand = HandModel.from_urdf("two_finger_planar", "planar")
    blob = RigidObject.create(1.0, center_of_gravity=[0, 0], inertia=np.eye(3) * 1e-3)
    with pytest.raises(ModelError, match="need the object's shape"):
        ContactDetector(hand, blob)
    bare = HandModel.from_urdf("three_link_planar", "planar")
    with pytest.raises(ModelError, match="no <collision> geometry"):
        ContactDetector(bare, RigidObject.create(1.0, center_of_gravity=[0, 0], size=[1, 1]))


# ---------------------------------------------------------------------- random poses
PROBE = 0.01
PROBE_URDF = robot("probe", link("base", inertial=False),
                   link("probe", f'<sphere radius="{PROBE}"/>'),
                   joint("j", "revolute", "base", "probe"))
SHAPES = {"box": Box((0.06, 0.04, 0.08)), "cylinder": Cylinder(0.03, 0.08),
          "sphere": Sphere(0.035), "capsule": Capsule(0.02, 0.05)}
#: The vertices of the mesh object: 30 points of an ellipsoid (semi-axes 30, 40, 25 mm).
BLOB = np.random.default_rng(7).normal(size=(30, 3))
BLOB = BLOB / np.linalg.norm(BLOB, axis=1)[:, None] * [0.03, 0.04, 0.025]


@pytest.fixture(scope="module")
def shapes(tmp_path_factory):
    """SHAPES and a mesh: the hull of BLOB, from an STL file."""
    path = write_stl(tmp_path_factory.mktemp("mesh") / "blob.stl", BLOB)
    return dict(SHAPES, mesh=ConvexMesh(path))


@pytest.fixture(scope="module")
def probe_hand(tmp_path_factory):
    path = tmp_path_factory.mktemp("probe") / "probe.urdf"
    path.write_text(PROBE_URDF)
    return HandModel.from_urdf(path, "spatial")


def _probe_distance(shape, placement: pin.SE3) -> tuple[float, np.ndarray]:
    """coal's signed distance from the probe sphere at the origin to the shape, and the unit
    direction from the probe to the shape."""
    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    request.gjk_tolerance = 1e-12
    result = coal.DistanceResult()
    distance = coal.distance(coal.Sphere(PROBE), coal.Transform3s(np.eye(3), np.zeros(3)),
                             shape.geometry(), coal.Transform3s(placement.rotation,
                                                                placement.translation),
                             request, result)
    return float(distance), np.array(result.normal)


def _surface_distance(shape, placement: pin.SE3, point: np.ndarray) -> float:
    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    result = coal.DistanceResult()
    return float(coal.distance(coal.Sphere(1e-9), coal.Transform3s(np.eye(3), point),
                               shape.geometry(), coal.Transform3s(placement.rotation,
                                                                  placement.translation),
                               request, result)) + 1e-9


@settings(max_examples=40, deadline=None, derandomize=True)
@given(kind=st.sampled_from([*sorted(SHAPES), "mesh"]), seed=st.integers(0, 10**6),
       gap=st.floats(-2e-3, 5e-3))
def test_found_points_lie_on_both_surfaces(probe_hand, shapes, kind, seed, gap):
    """For an object placed at a random orientation with its surface ``gap`` from the probe
    sphere (negative: overlapping), the contact found has its points on both surfaces, its
    signed gap, and a unit normal pointing from the probe into the object; where the object's
    point lies inside a face (of a box or a mesh's hull) the normal is that face's, exactly."""
    shape = shapes[kind]
    rng = np.random.default_rng(seed)
    R = pin.exp3(rng.normal(size=3))
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    # place the object along -direction, then slide it along the normal of the pair until the
    # probe's gap to it is the one wanted (exact for separated convex shapes; a few steps else)
    obj0 = RigidObject.create(0.2, center_of_gravity=[0, 0, 0], shape=shape, rotation=R)
    pose = pin.SE3(R, -0.2 * direction)
    for _ in range(20):
        distance, normal = _probe_distance(shape, pose)
        if abs(distance - gap) < 1e-10:
            break
        pose = pin.SE3(R, pose.translation - (distance - gap) * normal)
    detector = ContactDetector(probe_hand, obj0, tolerance=0.01)
    (contact,) = detector.find(np.zeros(1), pose)
    assert contact.gap == pytest.approx(gap, abs=1e-6)
    assert np.linalg.norm(contact.normal) == pytest.approx(1.0, abs=1e-12)
    assert np.linalg.norm(contact.point) == pytest.approx(PROBE, abs=1e-6)  # on the probe
    assert abs(_surface_distance(shape, pose, contact.object_point)) <= 1e-6  # on the object
    # from the probe into the object: the object's centre lies ahead, and the points differ by
    # the gap along the normal
    assert contact.normal @ (pose.translation - contact.point) > 0.0
    np.testing.assert_allclose(contact.object_point - contact.point, gap * contact.normal,
                               atol=2e-6)
    smooth = kind in ("sphere", "capsule")
    assert contact.normal_on == "object" or not smooth
    planes = shape.face_planes()
    if planes is not None:
        local = (contact.object_point - pose.translation) @ pose.rotation
        on = np.flatnonzero(np.abs(local @ planes[0].T - planes[1]) <= 1e-6)
        assert contact.normal_on == ("object" if on.size == 1 else "link")
        if on.size == 1:
            np.testing.assert_allclose(contact.normal, -pose.rotation @ planes[0][on[0]],
                                       atol=1e-12)


def test_box_faces_and_corners_decide_the_normals_body(probe_hand):
    box = RigidObject.create(0.2, center_of_gravity=[0, 0, 0], shape=Box((0.06, 0.04, 0.08)))
    detector = ContactDetector(probe_hand, box, tolerance=1e-3)
    face = detector.find(np.zeros(1), pin.SE3(np.eye(3), np.array([0.03 + PROBE, 0.0, 0.0])))
    corner_direction = np.array([0.03, 0.02, 0.04]) / np.linalg.norm([0.03, 0.02, 0.04])
    corner = detector.find(np.zeros(1), pin.SE3(np.eye(3), -(np.array([0.03, 0.02, 0.04])
                                                            + PROBE * corner_direction)))
    assert len(corner) == 1
    assert [c.normal_on for c in face] == ["object"]
    np.testing.assert_allclose(face[0].normal, [1.0, 0.0, 0.0], atol=1e-9)  # probe -> box
    assert [c.normal_on for c in corner] == ["link"]
    np.testing.assert_allclose(corner[0].normal, -corner_direction, atol=1e-6)


def test_point_gaps_of_declared_contacts():
    grasp = load_scenario().grasp()
    s = grasp.initial_state()
    np.testing.assert_allclose(point_gaps(grasp.object, grasp.object_pose0, s.points,
                                          "planar"), 0.0, atol=1e-15)
    moved = s.points + [[-0.001, 0, 0], [0, 0, 0], [-0.002, 0, 0]]  # C11 out, C21 in
    gaps = point_gaps(grasp.object, grasp.object_pose0, moved, "planar")
    assert gaps[0] == pytest.approx(0.001, abs=1e-9)  # off the left face
    assert gaps[2] == pytest.approx(-0.002, abs=1e-9)


def test_hand_typed_contacts_are_checked_against_the_links_surface():
    """A typed point 5 mm off its link's collision shapes draws a warning naming the contact and
    the distance; the built-in scenarios' typed contacts lie on their links."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", ContactGeometryWarning)
        load_scenario("paper-sec8")
        load_scenario("allegro-envelope")
    data = copy.deepcopy(PAPER)
    point = data["contacts"][0]["point"]
    data["contacts"][0]["point"] = [point[0] - 0.005 / math.sqrt(2), point[1] - 0.005 /
                                    math.sqrt(2)]  # 5 mm along -normal: off finger 1's link 1
    with pytest.warns(ContactGeometryWarning, match=r"contact C11 \(index 0\) is 5\.0 mm off the "
                                                    r"surface of link 'finger1_link1'"):
        parse_scenario(data, source=SOURCE)
    distances = link_surface_distances(load_scenario().hand, load_scenario().q0,
                                       ["finger1_link1", "palm"], np.zeros((2, 3)))
    assert distances[1] is None  # the palm has no collision shape


ROD_URDF = robot("rod", link("base", inertial=False),
                 link("rod", '<cylinder radius="0.005" length="0.08"/>',
                      origin='<origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>'),
                 joint("j", "revolute", "base", "rod"))


def test_a_link_lying_along_a_face_touches_it_at_both_ends(tmp_path):
    """A rod (a cylinder along x, radius 5 mm, 80 mm long) lying on a box's top face gives two
    contacts at its ends, both with the face's normal; tilted, it touches at one point."""
    path = tmp_path / "rod.urdf"
    path.write_text(ROD_URDF)
    hand = HandModel.from_urdf(path, "spatial")
    box = RigidObject.create(0.2, center_of_gravity=[0, 0, 0], shape=Box((0.2, 0.1, 0.04)))
    detector = ContactDetector(hand, box)
    lying = pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.025]))  # top face 5 mm below the axis
    contacts = detector.find(np.zeros(1), lying)
    assert len(contacts) == 2
    np.testing.assert_allclose(sorted(c.point[0] for c in contacts), [-0.04, 0.04], atol=1e-9)
    for c in contacts:
        np.testing.assert_allclose(c.normal, [0.0, 0.0, -1.0], atol=1e-12)
        assert c.normal_on == "object" and abs(c.gap) <= 1e-9
        np.testing.assert_allclose(c.point[2], -0.005, atol=1e-9)
    tilted = pin.SE3(pin.utils.rotate("y", 0.05), np.array([0.0, 0.0, -0.025]))
    assert len(detector.find(np.zeros(1), tilted)) <= 1


def test_a_link_lying_along_a_mesh_face_touches_it_at_both_ends(tmp_path):
    """The rod on the top face of a mesh's hull (a hexagonal prism, 20 mm high, turned about
    its axis and tilted): two contacts at the rod's ends with the face's normal."""
    path = tmp_path / "rod.urdf"
    path.write_text(ROD_URDF)
    hand = HandModel.from_urdf(path, "spatial")
    angles = np.arange(6) * np.pi / 3
    ring = np.column_stack([0.1 * np.cos(angles), 0.1 * np.sin(angles), np.zeros(6)])
    prism = write_stl(tmp_path / "prism.stl", np.vstack([ring + [0, 0, 0.01],
                                                         ring - [0, 0, 0.01]]))
    obj = RigidObject.create(0.2, center_of_gravity=[0, 0, 0], shape=ConvexMesh(prism))
    detector = ContactDetector(hand, obj)
    # the prism turned about its axis and tilted about the rod (x): its top face, of normal n,
    # carries the rod's line of points nearest to it, 5 mm from the axis along -n
    R = pin.utils.rotate("x", 0.3) @ pin.utils.rotate("z", 0.4)
    n = R[:, 2]
    contacts = detector.find(np.zeros(1), pin.SE3(R, -0.015 * n))
    assert len(contacts) == 2
    np.testing.assert_allclose(sorted(c.point[0] for c in contacts), [-0.04, 0.04], atol=1e-9)
    for c in contacts:
        np.testing.assert_allclose(c.normal, -n, atol=1e-7)  # (the STL's float precision)
        assert c.normal_on == "object" and abs(c.gap) <= 1e-6
        np.testing.assert_allclose(c.point, [c.point[0], 0.0, 0.0] - 0.005 * n, atol=1e-9)


def test_contacts_of_one_body_merge_only_at_one_place_with_one_normal(probe_hand):
    """Two contacts of one rigid body 50 um apart are one when their normals agree (the deeper
    kept) and two when the normals differ by 35 deg (two sides of the object)."""
    box = RigidObject.create(0.2, center_of_gravity=[0, 0, 0], shape=Box((0.06, 0.04, 0.08)))
    detector = ContactDetector(probe_hand, box, tolerance=1e-3)
    n = np.array([1.0, 0.0, 0.0])
    turned = pin.utils.rotate("z", math.radians(35.0)) @ n
    a = GeometricContact("probe", np.zeros(3), np.zeros(3), n, "object", 1e-5)
    b = GeometricContact("probe", np.array([5e-5, 0, 0]), np.zeros(3), n, "object", -2e-4)
    c = GeometricContact("probe", np.array([5e-5, 0, 0]), np.zeros(3), turned, "link", -5e-4)
    assert detector._merged([a, b]) == [b]
    assert detector._merged([a, c]) == [a, c]


def test_a_turned_mesh_cube_has_six_faces_and_face_normals(tmp_path, probe_hand):
    """A cube written turned in its STL file (single-precision vertices): its hull has 6 faces,
    not 12 triangles' planes, and a probe at a face centre gets that face's normal, fixed to the
    object."""
    corners = np.array(list(itertools.product([-0.02, 0.02], repeat=3)))
    turned = corners @ pin.exp3(np.array([0.4, -0.3, 0.7])).T
    cube = ConvexMesh(write_stl(tmp_path / "cube.stl", turned))
    normals, _ = cube.face_planes()
    assert normals.shape == (6, 3)
    obj = RigidObject.create(0.1, center_of_gravity=[0, 0, 0], shape=cube)
    n = normals[0]  # outward; put the probe's surface on that face's centre, outside
    pose = pin.SE3(np.eye(3), -(0.02 + PROBE) * n)
    (contact,) = ContactDetector(probe_hand, obj, tolerance=1e-4).find(np.zeros(1), pose)
    assert contact.normal_on == "object"
    np.testing.assert_allclose(contact.normal, -n, atol=1e-6)


def test_points_on_a_cylinders_caps_are_on_its_surface():
    """point_gaps of a cylinder (closed form: coal's sphere-cylinder distance measures a cap's
    point to the side wall): 0 at the centre of a cap, -r inside on the axis' middle, 1 mm above a
    cap."""
    obj = RigidObject.create(0.2, center_of_gravity=[0, 0, 0], shape=Cylinder(0.03, 0.08))
    points = np.array([[0, 0, 0.04], [0, 0, 0.0], [0, 0, 0.041], [0.031, 0, 0.0]])
    np.testing.assert_allclose(point_gaps(obj, obj.pose, points), [0.0, -0.03, 0.001, 0.001],
                               atol=1e-12)


# ---------------------------------------------------------------------- degenerate and shallow
def _one_link_hand(tmp_path, geometry: str, mode: str = "spatial") -> HandModel:
    """A hand of one link whose collision shape is ``geometry`` (URDF text) at the origin."""
    path = tmp_path / "one.urdf"
    path.write_text(robot("one", link("base", inertial=False), link("l", geometry),
                          joint("j", "revolute", "base", "l")))
    return HandModel.from_urdf(path, mode)


def _separating_axis(half_a, half_b, R_b, t_b) -> tuple[float, np.ndarray]:
    """Penetration depth [m] and unit direction (from A into B) of two boxes, box A at the origin
    with the world axes, by the separating-axis test over their 15 axes."""
    axes = [*np.eye(3), *R_b.T] + [np.cross(a, b) for a in np.eye(3) for b in R_b.T]
    best = (math.inf, None)
    for axis in axes:
        if np.linalg.norm(axis) < 1e-9:
            continue
        axis = axis / np.linalg.norm(axis)
        along = float(t_b @ axis)
        depth = np.sum(half_a * np.abs(axis)) + np.sum(half_b * np.abs(R_b.T @ axis)) - abs(along)
        if depth < best[0]:
            best = (float(depth), axis * np.sign(along))
    return best


def test_shallow_box_penetrations_have_the_separating_axis_normal(tmp_path):
    """A box link penetrating a box object by 2e-5 .. 1e-4 m (inside the tolerance) at 150 random
    poses: every contact's normal is within 1 deg of the separating-axis direction and the
    deepest gap is the separating-axis depth to 1e-7 m (coal's EPA at its default tolerance was
    off by up to 46 deg in about 3 % of such poses)."""
    hand = _one_link_hand(tmp_path, '<box size="0.04 0.02 0.01"/>')
    half_a, half_b = np.array([0.02, 0.01, 0.005]), np.array([0.03, 0.02, 0.04])
    detector = ContactDetector(hand, RigidObject.create(0.2, center_of_gravity=[0, 0, 0],
                                                        shape=Box(tuple(2 * half_b))))
    link_box, object_box = coal.Box(*(2 * half_a)), coal.Box(*(2 * half_b))
    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    rng = np.random.default_rng(11)
    for _ in range(150):
        R = pin.exp3(rng.normal(size=3))
        u = rng.normal(size=3)
        target = rng.uniform(2e-5, 1e-4)
        pose = pin.SE3(R, -0.2 * u / np.linalg.norm(u))
        for _ in range(30):  # moved along coal's direction until its gap is -target
            result = coal.DistanceResult()
            gap = coal.distance(link_box, pin.SE3.Identity(), object_box, pose, request, result)
            if abs(gap + target) < 1e-11:
                break
            pose = pin.SE3(R, pose.translation - (gap + target) * np.array(result.normal))
        depth, axis = _separating_axis(half_a, half_b, R, pose.translation)
        contacts = detector.find(np.zeros(1), pose)
        assert contacts
        for c in contacts:
            assert float(c.normal @ axis) >= math.cos(math.radians(1.0)), (c.normal, axis)
        assert min(c.gap for c in contacts) == pytest.approx(-depth, abs=1e-7)


def test_a_pair_without_a_direction_is_an_error_not_a_nan(tmp_path):
    """A sphere link (radius 10 mm) centred on a cylinder object's cap centre, where coal's
    direction is zero: the repeated query gives the cap's contact (gap -10 mm, normal into the
    cap); centred on the cylinder's centre, where no query has a direction, a ModelError naming
    the link, not a NaN normal."""
    hand = _one_link_hand(tmp_path, '<sphere radius="0.01"/>')
    cylinder = RigidObject.create(0.2, center_of_gravity=[0, 0, 0], shape=Cylinder(0.03, 0.08))
    detector = ContactDetector(hand, cylinder, tolerance=1e-3)
    (contact,) = detector.find(np.zeros(1), pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.04])))
    np.testing.assert_allclose(contact.normal, [0.0, 0.0, -1.0], atol=1e-9)
    assert contact.gap == pytest.approx(-0.01, abs=1e-9) and contact.normal_on == "object"
    with pytest.raises(ModelError, match="link 'l'.*no direction"):
        detector.find(np.zeros(1), pin.SE3.Identity())


def test_a_plate_on_a_thin_palm_touches_at_both_corners_in_the_plane(tmp_path):
    """Planar: a 40 x 20 mm plate resting with its long edge on a 10 mm thick box palm touches
    it at the edge's two corners (x = -+20 mm), their normals fixed to the palm."""
    hand = _one_link_hand(tmp_path, '<box size="0.1 0.01 0.01"/>', mode="planar")
    plate = RigidObject.create(0.1, center_of_gravity=[0, 0], size=[0.04, 0.02])
    contacts = ContactDetector(hand, plate).find(
        np.zeros(1), pin.SE3(np.eye(3), np.array([0.0, 0.015, 0.0])))
    assert len(contacts) == 2
    np.testing.assert_allclose(sorted(c.point[0] for c in contacts), [-0.02, 0.02], atol=1e-9)
    for c in contacts:
        np.testing.assert_allclose(c.point[1:], [0.005, 0.0], atol=1e-9)
        assert c.normal_on == "link"


@pytest.mark.parametrize("tilt", [0.0, 1e-3, -1e-3])
def test_an_objects_corners_on_a_link_face_keep_the_links_normal(tmp_path, tilt):
    """A 30 mm cube resting on a palm, flat or tilted by 1 mrad (its corners within the
    tolerance): the same four corners touch, each with normal_on = "link" (an object's corner
    on a link's face), whatever the tilt."""
    hand = _one_link_hand(tmp_path, '<box size="0.1 0.1 0.01"/>')
    cube = RigidObject.create(0.2, center_of_gravity=[0, 0, 0], shape=Box((0.03, 0.03, 0.03)))
    R = pin.utils.rotate("x", tilt) @ pin.utils.rotate("y", tilt)
    corners = np.array(list(itertools.product([-0.015, 0.015], repeat=3))) @ R.T
    pose = pin.SE3(R, np.array([0.0, 0.0, 0.005 - corners[:, 2].min()]))
    contacts = ContactDetector(hand, cube).find(np.zeros(1), pose)
    assert len(contacts) == 4
    assert [c.normal_on for c in contacts] == ["link"] * 4
