"""The built-in spatial scenario ``allegro-envelope``: a hybrid grasp whose contacts are where its
file says they are (on the block's faces and on the links' palmar surfaces)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hybrid_grasp import decompose, load_scenario
from hybrid_grasp.internal_forces import InternalForceOptimizer, internal_force_map
from hybrid_grasp.inverse_kinematics import solve_hand_configuration
from hybrid_grasp.problems import load_problem
from hybrid_grasp.trajectory import DesiredMotion

TOL = 1e-9


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("allegro-envelope")


@pytest.fixture(scope="module")
def grasp():
    return load_problem("allegro-envelope")


@pytest.fixture(scope="module")
def kin(grasp, scenario):
    return grasp.state(scenario.q0, scenario.object.pose)


@pytest.fixture(scope="module")
def dec(kin):
    return decompose(kin.J, kin.G_O)


def test_grasp_is_hybrid_with_the_stated_dimensions(dec, grasp):
    dims = dec.dims
    assert dec.classes.hybrid
    assert dims["a_tilde"] > 0 and dims["p"] > 0
    assert (grasp.L, dims["a_tilde"], dims["p"], dims["b_ext"]) == (4, 2, 4, 6)
    assert dims["dim_hyperstatic"] == 0  # the controller's force map needs unique forces
    assert all(r.clear_cut for r in dec.rank_decisions)


def test_contacts_cover_palm_and_every_phalanx(grasp):
    assert set(grasp.links) == {"palm_link", "link_1.0", "link_6.0", "link_15.0_tip"}


@pytest.mark.parametrize("index", range(4))
def test_contact_lies_on_a_box_face_with_the_inward_normal(scenario, kin, index):
    obj = scenario.object
    half = 0.5 * np.asarray(obj.size)
    centre = obj.pose.act(obj.com)  # a uniform box: G at its centre
    R = obj.pose.rotation
    local = R.T @ (kin.points[index] - centre)
    assert np.all(np.abs(local) <= half + TOL)  # inside or on the box
    on_face = np.flatnonzero(np.abs(np.abs(local) - half) <= TOL)
    assert on_face.size >= 1, f"contact {index} is not on a face: {local} vs {half}"
    axis = on_face[0]
    outward = np.sign(local[axis]) * R[:, axis]
    np.testing.assert_allclose(kin.normals[index], -outward, atol=TOL)


def test_finger_points_coincide_with_object_points_at_q0(kin):
    assert np.max(kin.separation()) <= 1e-12


# Where each point lies on its link (in the link's frame, from the STL meshes of
# example-robot-data's allegro_hand_description): a plane of the palm or a pad, the sharp outer
# edge of the index's proximal pad, the 12 mm fingertip sphere. ``palmar``: the least component of
# the contact normal along the link's palmar axis (+x of every Allegro link frame).
LINK_SURFACES = [
    # name, checked coordinates (indices), expected values [m], palmar
    ("palm", (0,), (0.0113,), 1.0),
    ("index_proximal", (0, 1), (0.0098, 0.01355), 0.99),
    ("middle_middle", (0,), (0.0098,), 1.0),
]


@pytest.mark.parametrize(("name", "axes", "values", "palmar"), LINK_SURFACES)
def test_contact_lies_on_the_palmar_surface_of_its_link(grasp, name, axes, values, palmar):
    i = grasp.names.index(name)
    np.testing.assert_allclose(grasp.points_in_link[i][list(axes)], values, atol=TOL)
    assert grasp.normals_local[i][0] >= palmar - TOL


def test_thumb_contact_is_on_the_pad_side_of_its_fingertip_sphere(grasp):
    i = grasp.names.index("thumb_distal")
    p_link, n_link = grasp.points_in_link[i], grasp.normals_local[i]
    assert abs(np.linalg.norm(p_link) - 0.012) <= TOL  # sphere of radius 12 mm at the tip frame
    np.testing.assert_allclose(p_link / 0.012, n_link, atol=1e-6)  # the normal is radial
    assert n_link[0] >= 0.5 and n_link[2] >= 0.0  # pad side, on the spherical cap


def test_weight_is_held_inside_the_friction_pyramids(scenario, grasp, kin, dec):
    w_O = scenario.object.h_Or(scenario.object.pose, np.zeros(6), scenario.hand.gravity, "spatial")
    force_map = internal_force_map(dec, dec.Lambda_ext, w_O)
    solution = InternalForceOptimizer(scenario.internal_forces).solve(kin, grasp.mu, force_map)
    assert not solution.fallback
    assert solution.design_margins.min() >= -1e-7
    np.testing.assert_allclose(kin.G_O @ solution.f, w_O, atol=1e-9)


def test_desired_rotation_stays_in_the_safc_and_can_be_followed(scenario, grasp, dec):
    axis = np.array(scenario.motion.axis)
    angular = dec.E_P2_tilde[:, 3:]
    assert np.abs(dec.E_P2_tilde[:, :3]).max() <= TOL  # Sigma_O is pinned by the palm
    assert np.linalg.norm(angular @ axis) == pytest.approx(1.0, abs=TOL)
    motion = DesiredMotion(scenario.object.pose, scenario.motion, "spatial")
    q = scenario.q0
    for t in np.linspace(0.0, scenario.motion.duration, 6):
        pose = motion.at(t).pose
        q = solve_hand_configuration(grasp, q, pose)  # raises if the pose is out of reach
        kin = grasp.state(q, pose)
        E2 = decompose(kin.J, kin.G_O).E_P2_tilde
        assert np.linalg.norm(E2[:, 3:] @ axis) == pytest.approx(1.0, abs=1e-7)
    rotation = pin.log3(pose.rotation @ scenario.object.pose.rotation.T)
    assert np.degrees(np.linalg.norm(rotation)) == pytest.approx(scenario.motion.end_angle_deg)
