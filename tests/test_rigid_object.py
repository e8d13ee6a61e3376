"""Tests of hybrid_grasp.rigid_object: RigidObject, D_GO (eq. (1)), M_Or and h_Or (eq. (13)).

The references are computed independently: v_G = v_O + omega x (p_G - p_O), the kinetic energy
0.5 m |v_G|^2 + 0.5 omega^T I omega, Newton-Euler about G transported to Sigma_O's origin, and
Pinocchio's spatial inertia moved to Sigma_O.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from hybrid_grasp import RigidObject
from hybrid_grasp.exceptions import ConfigurationError, ModelError
from hybrid_grasp.inertia import box_inertia
from hybrid_grasp.problems import load_problem
from hybrid_grasp.shapes import Sphere
from hybrid_grasp.spatial import skew
from tests import reference_problems as rp

EXACT = 1e-12


def general_spatial_object() -> RigidObject:
    """An object with a full (non-diagonal) inertia, rotated, Sigma_O away from G."""
    R0 = pin.rpy.rpyToMatrix(0.4, 0.9, -0.3)
    inertia = R0 @ np.diag([0.002, 0.003, 0.004]) @ R0.T
    return RigidObject.create(0.7, center_of_gravity=[0.1, -0.2, 0.3], inertia=inertia,
                              rotation=pin.rpy.rpyToMatrix(1.0, -0.5, 2.0),
                              frame_origin=[0.05, 0.1, 0.2])


def paper_object() -> RigidObject:
    return load_problem("paper").object


def allegro_object() -> RigidObject:
    """The box of the Allegro kinematic test grasp: rotated, Sigma_O away from G."""
    return load_problem("allegro-links", contacts=1).object


def rotated_planar_object() -> RigidObject:
    return RigidObject.create(0.3, center_of_gravity=[0.2, -0.1], size=[0.08, 0.05], rotation=0.7,
                              frame_origin=[0.05, 0.03])


OBJECTS = {
    "paper": (paper_object, "planar"),
    "rotated-planar": (rotated_planar_object, "planar"),
    "allegro": (allegro_object, "spatial"),
    "general-spatial": (general_spatial_object, "spatial"),
}


def random_pose(mode: str, seed: int | None, obj: RigidObject) -> pin.SE3:
    if seed is None:
        return obj.pose
    rng = np.random.default_rng(seed)
    if mode == "planar":
        return pin.SE3(pin.utils.rotate("z", rng.uniform(-3, 3)), np.append(rng.normal(size=2), 0))
    return pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))


def split_twist(v_O: np.ndarray, mode: str) -> tuple[np.ndarray, np.ndarray]:
    """(v, omega) in 3-D from a planar (v_x, v_y, omega_z) or spatial twist."""
    if mode == "planar":
        return np.array([v_O[0], v_O[1], 0.0]), np.array([0.0, 0.0, v_O[2]])
    return v_O[:3].copy(), v_O[3:].copy()


def restrict(force: np.ndarray, moment: np.ndarray, mode: str) -> np.ndarray:
    if mode == "planar":
        return np.array([force[0], force[1], moment[2]])
    return np.concatenate([force, moment])


CASES = [(name, seed) for name in OBJECTS for seed in (None, 1, 2)]


# ---------------------------------------------------------------------- construction
@pytest.mark.parametrize(
    ("mass", "size", "expected"),
    [
        (12.0, [1.0, 2.0, 3.0], [13.0, 10.0, 5.0]),  # m/12 (b^2 + c^2, a^2 + c^2, a^2 + b^2)
        (12.0, [1.0, 2.0, 0.0], [4.0, 1.0, 5.0]),  # thin plate in the x-y plane
        (0.408, [0.1, 0.075 * math.sqrt(2), 0.0], [0.408 * 0.01125 / 12, 0.408 * 0.01 / 12,
                                              0.408 * 0.02125 / 12]),  # the paper's object
    ],
)
def test_box_inertia(mass, size, expected):
    np.testing.assert_allclose(box_inertia(mass, size), np.diag(expected), rtol=1e-15, atol=0)


def test_create_from_world_data():
    R = pin.utils.rotate("z", 0.5)
    obj = RigidObject.create(2.0, center_of_gravity=[1.0, 2.0], size=[0.2, 0.1], rotation=0.5,
                             frame_origin=[0.5, 1.0])
    np.testing.assert_allclose(obj.pose.rotation, R, rtol=0.0, atol=1e-16)
    np.testing.assert_array_equal(obj.pose.translation, [0.5, 1.0, 0.0])
    np.testing.assert_allclose(obj.com, R.T @ np.array([0.5, 1.0, 0.0]), rtol=0.0, atol=1e-15)
    np.testing.assert_allclose(obj.com_offset(obj.pose), [0.5, 1.0, 0.0], rtol=0.0, atol=1e-15)
    np.testing.assert_array_equal(obj.size, [0.2, 0.1, 0.0])
    np.testing.assert_allclose(obj.inertia, box_inertia(2.0, [0.2, 0.1, 0.0]), rtol=1e-15)
    inertia = obj.spatial_inertia()
    assert inertia.mass == 2.0
    np.testing.assert_array_equal(inertia.lever, obj.com)
    np.testing.assert_allclose(inertia.inertia, obj.inertia, rtol=1e-15)


def test_create_defaults_frame_origin_to_G_and_copies_inputs():
    inertia = np.diag([1.0, 2.0, 2.5])
    obj = RigidObject.create(1.0, center_of_gravity=[0.1, 0.2, 0.3], inertia=inertia)
    np.testing.assert_array_equal(obj.com, np.zeros(3))
    np.testing.assert_array_equal(obj.pose.translation, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(obj.pose.rotation, np.eye(3))
    inertia[0, 0] = 100.0
    assert obj.inertia[0, 0] == 1.0
    for array in (obj.inertia, obj.com):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1.0


def test_paper_object():
    obj = paper_object()
    answers = rp.paper_known_answers()
    assert obj.mass == rp.PAPER_OBJECT_MASS
    np.testing.assert_array_equal(obj.pose.translation, np.zeros(3))
    np.testing.assert_allclose(obj.com[:2], answers.center_of_gravity, rtol=0.0, atol=EXACT)
    np.testing.assert_allclose(obj.size[:2], [rp.PAPER_OBJECT_WIDTH, rp.PAPER_OBJECT_HEIGHT],
                               rtol=0.0, atol=EXACT)


MASS_RULE = "mass must be a finite number in (0, 1e+06] [kg], "


@pytest.mark.parametrize(
    ("kwargs", "error", "fragment"),
    [
        (dict(mass=0.0), ConfigurationError, MASS_RULE + "got 0.0"),
        (dict(mass=-1.0), ConfigurationError, MASS_RULE + "got -1.0"),
        (dict(mass=math.nan), ConfigurationError, MASS_RULE + "got nan"),
        (dict(mass=2e6), ConfigurationError, MASS_RULE + "got 2000000.0"),
        (dict(size=None), ModelError, "give the object's inertia, its size (a box) or its shape"),
        (dict(shape=Sphere(0.1)), ModelError, "give size (a box) or shape for the object, not "
                                              "both"),
        (dict(size=None, shape="ball"), ConfigurationError,
         "shape must be a hybrid_grasp.shapes.Shape, got 'ball'"),
        (dict(size=None, inertia=np.eye(2)), ConfigurationError,
         "inertia must be a 3x3 matrix [kg m^2], got array("),
        (dict(size=None, inertia=np.diag([1.0, -1.0, 1.0])), ModelError, "not positive definite"),
        (dict(size=None, inertia=np.diag([1.0, 1.0, 3.0])), ModelError, "triangle inequality"),
        (dict(size=None, inertia=[[1.0, 0.5, 0], [0, 1.0, 0], [0, 0, 1.0]]), ModelError,
         "not symmetric"),
        (dict(size=[0.0, 0.1]), ConfigurationError, "size must be positive box sides"),
        (dict(size=[0.1, -0.1, 0.1]), ConfigurationError, "size must be positive box sides"),
        (dict(center_of_gravity=[0.0, 0.0, 0.0, 0.0]), ConfigurationError,
         "center_of_gravity must be a finite 2- or 3-vector"),
        (dict(center_of_gravity=[math.nan, 0.0]), ConfigurationError,
         "center_of_gravity must be a finite"),
        (dict(frame_origin=[1.0]), ConfigurationError,
         "frame_origin must be a finite 2- or 3-vector"),
        (dict(rotation=np.ones((3, 3))), ConfigurationError,
         "rotation must be an angle [rad] or a 3x3"),
        (dict(rotation=np.diag([1.0, 1.0, -1.0])), ConfigurationError, "rotation must be an angle"),
        (dict(rotation=np.eye(2)), ConfigurationError, "rotation must be an angle"),
    ],
)
def test_invalid_object(kwargs, error, fragment):
    arguments = dict(mass=1.0, center_of_gravity=[0.1, 0.2], size=[0.1, 0.2])
    arguments.update(kwargs)
    mass = arguments.pop("mass")
    with pytest.raises(error) as info:
        RigidObject.create(mass, **arguments)
    assert fragment in str(info.value)


def _object_at(name: str, pose_seed: int):
    """One of OBJECTS, its mode and a random pose of it."""
    make, mode = OBJECTS[name]
    obj = make()
    return obj, mode, random_pose(mode, pose_seed, obj)


# ---------------------------------------------------------------------- D_GO, eq. (1) and (5)
@pytest.mark.parametrize(("name", "pose_seed"), CASES)
def test_D_GO_maps_the_twist_of_O_to_the_velocity_of_G(name, pose_seed):
    obj, mode, pose = _object_at(name, pose_seed)
    D = obj.D_GO(pose, mode)
    r = pose.rotation @ obj.com  # p_G - p_O in world axes
    rng = np.random.default_rng(7)
    n = 3 if mode == "planar" else 6
    assert D.shape == (n, n)
    for _ in range(4):
        v_O = rng.normal(size=n)
        v, omega = split_twist(v_O, mode)
        np.testing.assert_allclose(D @ v_O, restrict(v + np.cross(omega, r), omega, mode),
                                   rtol=0.0, atol=EXACT)
        # eq. (5): w_O = D_GO^T w_G, the force unchanged and the moment moved from G to O
        force, moment = rng.normal(size=3), rng.normal(size=3)
        if mode == "planar":
            force[2], moment[:2] = 0.0, 0.0
        w_G = restrict(force, moment, mode)
        np.testing.assert_allclose(D.T @ w_G, restrict(force, moment + np.cross(r, force), mode),
                                   rtol=0.0, atol=EXACT)


def test_D_GO_by_hand():
    obj = RigidObject.create(1.0, center_of_gravity=[0.3, -0.2, 0.1], size=[0.1, 0.1, 0.1],
                             frame_origin=[0.0, 0.0, 0.0])
    np.testing.assert_array_equal(obj.D_GO(obj.pose, "planar"),
                                  [[1.0, 0.0, 0.2], [0.0, 1.0, 0.3], [0.0, 0.0, 1.0]])
    expected = np.eye(6)
    expected[:3, 3:] = [[0.0, 0.1, 0.2], [-0.1, 0.0, 0.3], [-0.2, -0.3, 0.0]]  # -[r x]
    np.testing.assert_allclose(obj.D_GO(obj.pose, "spatial"), expected, rtol=0.0, atol=1e-16)
    np.testing.assert_array_equal(skew(np.array([1.0, 2.0, 3.0])),
                                  [[0, -3, 2], [3, 0, -1], [-2, 1, 0]])


# ---------------------------------------------------------------------- M_Or, eq. (13)
@pytest.mark.parametrize(("name", "pose_seed"), CASES)
def test_M_Or_gives_the_kinetic_energy(name, pose_seed):
    obj, mode, pose = _object_at(name, pose_seed)
    M = obj.M_Or(pose, mode)
    np.testing.assert_allclose(M, M.T, rtol=0.0, atol=1e-15 * np.abs(M).max())  # to rounding
    assert np.linalg.eigvalsh(M)[0] > 0.0
    r = pose.rotation @ obj.com
    I_world = pose.rotation @ obj.inertia @ pose.rotation.T
    rng = np.random.default_rng(8)
    for _ in range(4):
        v_O = rng.normal(size=M.shape[0])
        v, omega = split_twist(v_O, mode)
        v_G = v + np.cross(omega, r)
        energy = 0.5 * obj.mass * v_G @ v_G + 0.5 * omega @ I_world @ omega
        assert 0.5 * v_O @ M @ v_O == pytest.approx(energy, rel=1e-13, abs=0.0)


@pytest.mark.parametrize(("name", "pose_seed"), [c for c in CASES if OBJECTS[c[0]][1] == "spatial"])
def test_M_Or_is_pinocchios_spatial_inertia_at_O_in_world_axes(name, pose_seed):
    obj, mode, pose = _object_at(name, pose_seed)
    world_aligned_at_O = pin.SE3(pose.rotation, np.zeros(3))
    expected = world_aligned_at_O.act(obj.spatial_inertia()).matrix()
    np.testing.assert_allclose(obj.M_Or(pose, mode), expected, rtol=0.0, atol=1e-14)


def test_paper_M_Or_by_hand():
    """Planar M_Or about Sigma_O: [[m, 0, -m r_y], [0, m, m r_x], [-m r_y, m r_x, I_G + m r^2]]."""
    obj = paper_object()
    m = rp.PAPER_OBJECT_MASS
    a, b = rp.PAPER_OBJECT_WIDTH, rp.PAPER_OBJECT_HEIGHT
    rx, ry = rp.paper_known_answers().center_of_gravity
    I_G = m * (a * a + b * b) / 12
    expected = [[m, 0.0, -m * ry], [0.0, m, m * rx],
                [-m * ry, m * rx, I_G + m * (rx * rx + ry * ry)]]
    np.testing.assert_allclose(obj.M_Or(obj.pose, "planar"), expected, rtol=0.0, atol=1e-15)
    np.testing.assert_allclose(obj.M_r(obj.pose, "planar"), np.diag([m, m, I_G]), rtol=1e-15)


# ---------------------------------------------------------------------- h_Or, eq. (13)
def newton_euler_wrench_about_O(obj: RigidObject, pose: pin.SE3, v_O, a_O, gravity, mode):
    """The wrench the fingers must apply about O for the acceleration a_O = v_O' (world axes):
    m (a_G - g) = F, I w' + w x I w = tau_G, tau_O = tau_G + r x F,
    with a_G = a_O + w' x r + w x (w x r)."""
    r = pose.rotation @ obj.com
    I_world = pose.rotation @ obj.inertia @ pose.rotation.T
    _, omega = split_twist(v_O, mode)
    a, omega_dot = split_twist(a_O, mode)
    a_G = a + np.cross(omega_dot, r) + np.cross(omega, np.cross(omega, r))
    force = obj.mass * (a_G - gravity)
    moment_G = I_world @ omega_dot + np.cross(omega, I_world @ omega)
    return restrict(force, moment_G + np.cross(r, force), mode)


GRAVITIES = {"planar": np.array([0.0, -9.81, 0.0]), "spatial": np.array([0.0, 0.0, -9.81])}


@pytest.mark.parametrize(("name", "pose_seed"), CASES)
def test_h_Or_matches_newton_euler(name, pose_seed):
    obj, mode, pose = _object_at(name, pose_seed)
    rng = np.random.default_rng(9)
    gravities = [GRAVITIES[mode], np.zeros(3)]
    gravities.append(np.append(rng.normal(size=2), 0.0) if mode == "planar" else rng.normal(size=3))
    M = obj.M_Or(pose, mode)
    for gravity in gravities:
        v_O = rng.normal(size=M.shape[0])
        a_O = rng.normal(size=M.shape[0])
        wrench = M @ a_O + obj.h_Or(pose, v_O, gravity, mode)
        expected = newton_euler_wrench_about_O(obj, pose, v_O, a_O, gravity, mode)
        np.testing.assert_allclose(wrench, expected, rtol=0.0, atol=1e-12 * np.abs(expected).max())


@pytest.mark.parametrize("name", list(OBJECTS))
def test_h_Or_at_rest_is_the_gravity_wrench_about_O(name):
    make, mode = OBJECTS[name]
    obj = make()
    gravity = GRAVITIES[mode]
    r = obj.com_offset(obj.pose)
    weight = obj.mass * gravity
    expected = restrict(-weight, -np.cross(r, weight), mode)
    h = obj.h_Or(obj.pose, np.zeros(3 if mode == "planar" else 6), gravity, mode)
    np.testing.assert_allclose(h, expected, rtol=0.0, atol=1e-15)


def test_h_Or_gyroscopic_and_centripetal_terms_by_hand():
    """Spatial, Sigma_O at G, omega = (0, 0, w) about a principal axis: h_Or = (-m g, 0) for any w;
    Sigma_O 1 m from G along x with omega = (0, 0, w): the centripetal force -m w^2 r at G."""
    inertia = np.diag([1.0, 2.0, 2.5])
    at_G = RigidObject.create(2.0, center_of_gravity=[0, 0, 0], inertia=inertia)
    g = np.array([0.0, 0.0, -9.81])
    np.testing.assert_allclose(at_G.h_Or(at_G.pose, np.array([0, 0, 0, 0, 0, 3.0]), g, "spatial"),
                               [0, 0, 2.0 * 9.81, 0, 0, 0], rtol=0.0, atol=1e-14)
    # omega = (1, 1, 0): omega x I omega = (1, 1, 0) x (1, 2, 0) = (0, 0, 1)
    np.testing.assert_allclose(at_G.h_Or(at_G.pose, np.array([0, 0, 0, 1.0, 1.0, 0]), g, "spatial"),
                               [0, 0, 2.0 * 9.81, 0, 0, 1.0], rtol=0.0, atol=1e-14)
    offset = RigidObject.create(2.0, center_of_gravity=[1.0, 0, 0], inertia=inertia,
                                frame_origin=[0, 0, 0])
    w = 3.0
    # force on G: m (a_G - g), a_G = -w^2 r; moment about O: r x F = (1,0,0) x (-m w^2, 0, m 9.81)
    expected = [-2.0 * w * w, 0, 2.0 * 9.81, 0, -2.0 * 9.81, 0]
    np.testing.assert_allclose(offset.h_Or(offset.pose, np.array([0, 0, 0, 0, 0, w]), g, "spatial"),
                               expected, rtol=0.0, atol=1e-13)
    np.testing.assert_allclose(
        offset.h_Or(offset.pose, np.array([0, 0, w]), np.array([0, -9.81, 0]), "planar"),
        [-2.0 * w * w, 2.0 * 9.81, 2.0 * 9.81], rtol=0.0, atol=1e-13)
