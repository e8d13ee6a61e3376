"""Tests of hybrid_grasp.shapes: volumes and inertias against closed forms derived by hand, mesh
hulls against scipy's qhull, and objects and scenario files built from shapes."""

from __future__ import annotations

import itertools
import math
import tomllib
import warnings

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial import ConvexHull

from hybrid_grasp import Grasp, RigidObject
from hybrid_grasp.exceptions import ConfigurationError, ModelError, ScenarioError
from hybrid_grasp.plots import object_outline
from hybrid_grasp.problems import load_problem
from hybrid_grasp.scenario import builtin_scenarios, parse_scenario
from hybrid_grasp.shapes import Box, Capsule, ConvexMesh, Cylinder, Sphere, shape_from_table
from tests.meshes import write_stl

MASS = 0.7
REL = 1e-12


def _capsule_inertia(m: float, r: float, h: float) -> np.ndarray:
    """A cylinder (length h) and two half-spheres of radius r at uniform density: the half-spheres'
    centroids are 3r/8 from the cylinder's end faces (parallel-axis theorem)."""
    v_c, v_s = math.pi * r * r * h, 4.0 / 3.0 * math.pi * r**3
    m_c, m_s = m * v_c / (v_c + v_s), m * v_s / (v_c + v_s)
    i_zz = m_c * r * r / 2 + m_s * 2 * r * r / 5
    i_xx = m_c * (h * h / 12 + r * r / 4) + m_s * (2 * r * r / 5 + h * h / 4 + 3 * h * r / 8)
    return np.diag([i_xx, i_xx, i_zz])


CLOSED_FORMS = [
    (Box((0.1, 0.2, 0.3)), 0.006,
     MASS / 12 * np.diag([0.2**2 + 0.3**2, 0.1**2 + 0.3**2, 0.1**2 + 0.2**2])),
    (Cylinder(0.03, 0.1), math.pi * 0.03**2 * 0.1,
     MASS * np.diag([(3 * 0.03**2 + 0.1**2) / 12] * 2 + [0.03**2 / 2])),
    (Sphere(0.05), 4 / 3 * math.pi * 0.05**3, MASS * 2 / 5 * 0.05**2 * np.eye(3)),
    (Capsule(0.02, 0.1), math.pi * 0.02**2 * 0.1 + 4 / 3 * math.pi * 0.02**3,
     _capsule_inertia(MASS, 0.02, 0.1)),
]


@pytest.mark.parametrize(("shape", "volume", "inertia"), CLOSED_FORMS,
                         ids=lambda x: getattr(x, "kind", ""))
def test_volumes_and_inertias_match_the_closed_forms(shape, volume, inertia):
    assert shape.volume == pytest.approx(volume, rel=REL)
    np.testing.assert_allclose(shape.inertia(MASS), inertia, rtol=REL, atol=1e-18)


def test_a_box_mesh_is_the_box(tmp_path):
    """A box written as an STL triangulation, away from the file's origin and in millimetres."""
    half, centre = np.array([50.0, 100.0, 150.0]), np.array([1000.0, 2000.0, 3000.0])
    corners = np.array(list(itertools.product([-1, 1], repeat=3))) * half + centre
    write_stl(tmp_path / "box.stl", corners)
    mesh = ConvexMesh(tmp_path / "box.stl", scale=1e-3)
    np.testing.assert_allclose(mesh.offset, centre * 1e-3, rtol=1e-6)  # float32 meshes
    box = Box((0.1, 0.2, 0.3))
    assert mesh.volume == pytest.approx(box.volume, rel=1e-6)
    np.testing.assert_allclose(mesh.inertia(MASS), box.inertia(MASS), rtol=1e-5, atol=1e-12)
    np.testing.assert_allclose(mesh.extent, box.extent, rtol=1e-6)


@pytest.mark.parametrize("seed", range(4))
def test_a_random_mesh_hull_matches_qhull(tmp_path, seed):
    points = np.random.default_rng(seed).normal(size=(40, 3)) * [0.03, 0.05, 0.02]
    write_stl(tmp_path / "blob.stl", points)
    mesh = ConvexMesh(tmp_path / "blob.stl")
    hull = ConvexHull(points)
    assert mesh.volume == pytest.approx(hull.volume, rel=1e-5)
    # the centroid of the hull (a sum over tetrahedra from an interior point) is the offset
    inner = points[hull.vertices].mean(axis=0)
    tets = [(points[s] - inner) for s in hull.simplices]
    volumes = np.array([abs(np.linalg.det(t)) / 6 for t in tets])
    centroids = np.array([inner + t.sum(axis=0) / 4 for t in tets])
    np.testing.assert_allclose(mesh.offset, volumes @ centroids / volumes.sum(), atol=1e-7)
    inertia = mesh.inertia(MASS)
    np.testing.assert_allclose(inertia, inertia.T, atol=1e-15)
    assert np.linalg.eigvalsh(inertia)[0] > 0


def test_an_object_takes_its_inertia_from_its_shape_unless_given():
    obj = RigidObject.create(MASS, center_of_gravity=[0.1, 0.0, 0.2], shape=Cylinder(0.03, 0.1))
    np.testing.assert_allclose(obj.inertia, CLOSED_FORMS[1][2], rtol=REL)
    assert obj.shape == Cylinder(0.03, 0.1) and obj.size is None
    given = RigidObject.create(MASS, center_of_gravity=[0, 0, 0], shape=Sphere(0.05),
                               inertia=2e-3 * np.eye(3))
    np.testing.assert_array_equal(given.inertia, 2e-3 * np.eye(3))
    box = RigidObject.create(MASS, center_of_gravity=[0, 0], size=[0.1, 0.2])
    assert box.shape == Box((0.1, 0.2, 0.0)) and box.size.tolist() == [0.1, 0.2, 0.0]


@pytest.mark.parametrize(("make", "error", "message"), [
    (lambda: Cylinder(-0.1, 0.1), ConfigurationError, "radius must be a finite number in (0, "),
    (lambda: Sphere(2e3), ConfigurationError, "radius must be a finite number in (0, 1000] [m]"),
    (lambda: Capsule(0.01, True), ConfigurationError, "length must be a finite number"),
    (lambda: ConvexMesh("no/such.stl"), ModelError, "no mesh file no/such.stl"),
    (lambda: shape_from_table("sphere", radius=0.1, size=[1, 1, 1]), ConfigurationError,
     "shape must be given with exactly its dimensions (a sphere needs radius; got radius, size)"),
])
def test_bad_shapes_are_named(make, error, message):
    with pytest.raises(error) as info:
        make()
    assert message in str(info.value)


def test_a_flat_mesh_is_refused(tmp_path):
    (tmp_path / "flat.stl").write_text(
        "solid f\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
        "endloop\nendfacet\nendsolid f\n")
    with pytest.raises(ModelError, match="flat.stl"):
        ConvexMesh(tmp_path / "flat.stl")


def test_scenario_objects_from_shapes(tmp_path):
    """object.shape in a scenario file, a mesh path read next to the file."""
    data = tomllib.loads(builtin_scenarios()["paper-sec8"].read_text())
    corners = np.array(list(itertools.product([-1, 1], repeat=3))) * [0.05, 0.053, 0.01]
    write_stl(tmp_path / "plate.stl", corners)
    source = str(tmp_path / "scenario.toml")
    for table, inertia in [
        ({"shape": "mesh", "mesh": "plate.stl"}, Box((0.1, 0.106, 0.02)).inertia(0.408)),
        ({"shape": "cylinder", "radius": 0.05, "length": 0.02},
         Cylinder(0.05, 0.02).inertia(0.408)),
    ]:
        obj = dict(data["object"], **table)
        del obj["size"]
        scenario = parse_scenario(dict(data, object=obj), source=source)
        np.testing.assert_allclose(scenario.object.inertia, inertia, rtol=1e-5, atol=1e-12)
    obj = dict(data["object"], shape="mesh", mesh="missing.stl")
    del obj["size"]
    with pytest.raises(ScenarioError) as info:
        parse_scenario(dict(data, object=obj), source=source)
    assert str(info.value).startswith("object.mesh: no mesh file ")


@pytest.mark.parametrize(("shape", "extent"), [
    (Box((0.1, 0.06, 0.0)), (0.1, 0.06)),
    (Sphere(0.05), (0.1, 0.1)),
    (Cylinder(0.05, 0.02), (0.1, 0.1)),       # standing along z: its disk
    (Capsule(0.03, 0.04), (0.06, 0.06)),
])
def test_figure_outlines_follow_the_shape(shape, extent):
    """Panel (a) of figure3 draws the object's outline in the x-y plane, closed, at its pose."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the paper's contacts are not on these objects
        base = load_problem("paper")
        obj = RigidObject.create(0.4, center_of_gravity=[0.03, 0.07], shape=shape)
        grasp = Grasp(base.hand, obj, base.contacts, base.q0)
    turned = pin.SE3(pin.utils.rotate("z", 0.3), grasp.object_pose0.translation)
    outline = object_outline(grasp, turned)
    np.testing.assert_array_equal(outline[0], outline[-1])
    centre = turned.act(obj.com)
    local = (outline - centre) @ turned.rotation  # back in the body axes
    np.testing.assert_allclose(np.ptp(local[:, :2], axis=0), extent, atol=1e-3 * max(extent))
