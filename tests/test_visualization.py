"""hybrid_grasp.visualization: standalone pages of a grasp, animations, the server's lifetime."""

from __future__ import annotations

import base64
import os
import re
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

from hybrid_grasp import Grasp, RigidObject, decompose, load_scenario
from hybrid_grasp.exceptions import ShapeError, VisualizationError
from hybrid_grasp.internal_forces import InternalForceOptimizer, internal_force_map
from hybrid_grasp.inverse_kinematics import solve_hand_configuration
from hybrid_grasp.problems import load_problem
from hybrid_grasp.shapes import Capsule, Sphere
from hybrid_grasp.trajectory import DesiredMotion
from hybrid_grasp.visualization import (
    AnimationFrames,
    GraspScene,
    export_scene_html,
)

SCENARIOS = ["paper-sec8", "allegro-envelope"]
#: The registry's problem of each scenario's grasp.
PROBLEM_OF = {"paper-sec8": "paper", "allegro-envelope": "allegro-envelope"}
_COMMAND = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)')


def commands(html: str) -> list[bytes]:
    """The msgpack-encoded meshcat commands of a static page (one blob per command)."""
    return [base64.b64decode(blob) for blob in _COMMAND.findall(html)]


def child_pids() -> set[int]:
    """Live child processes of this test process (Linux /proc)."""
    me, out = os.getpid(), set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == me and fields[0] != "Z":
                out.add(int(entry.name))
    return out


def state(name: str):
    """A scenario's grasp at q0 with its decomposition and designed contact forces (L, d) [N]."""
    scenario = load_scenario(name)
    grasp = load_problem(PROBLEM_OF[name])
    kin = grasp.state(scenario.q0, grasp.object_pose0)
    dec = decompose(kin.J, kin.G_O)
    w_O = scenario.object.h_Or(scenario.object.pose, np.zeros(grasp.D), scenario.hand.gravity,
                               grasp.mode)
    force_map = internal_force_map(dec, dec.Lambda_ext, w_O)
    f = InternalForceOptimizer(scenario.internal_forces).solve(kin, grasp.mu, force_map).f
    return scenario, grasp, dec, f.reshape(grasp.L, grasp.d)


@pytest.mark.parametrize("name", SCENARIOS)
def test_export_writes_a_standalone_page_with_the_scene(tmp_path, name):
    scenario, grasp, dec, forces = state(name)
    before = child_pids()
    path = export_scene_html(grasp, scenario.q0, None, tmp_path / "scene.html",
                             decomposition=dec, forces=forces)
    assert path == tmp_path / "scene.html"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.html"]  # no temporary file left
    html = path.read_text(encoding="utf-8")
    assert len(html) > 200_000 and "MeshCat.Viewer" in html
    assert "<script src=" not in html and "https://" not in html  # offline: everything inlined
    blob = b"".join(commands(html))
    expected = [b"/meshcat/grasp/hand/visuals/", b"/meshcat/grasp/object/body",
                b"/meshcat/grasp/object/frame", b"BoxGeometry"]
    for i, contact in enumerate(grasp.names):
        base = f"/meshcat/grasp/contacts/{i}_{contact}"
        expected += [f"{base}/{part}".encode() for part in ("point", "cone", "force/shaft")]
    for label, count in (("safc", dec.dims["a_tilde"]), ("spfc", dec.dims["p"])):
        expected += [f"/meshcat/grasp/directions/{label}_{k}/".encode() for k in range(count)]
    for needle in expected:
        assert needle in blob, needle
    geometries = [g.name for g in pin.buildGeomFromUrdf(
        scenario.hand.model, str(scenario.hand.urdf_path), pin.GeometryType.VISUAL,
        package_dirs=[str(p) for p in Path(scenario.hand.urdf_path).parents]).geometryObjects]
    for geometry in geometries:
        assert f"/meshcat/grasp/hand/visuals/{geometry}".encode() in blob
    assert child_pids() <= before  # the meshcat server is gone


@pytest.mark.parametrize("hand_geometry", ["collision", "both"])
def test_the_hands_collision_shapes_are_drawn_where_pinocchio_places_them(tmp_path,
                                                                         hand_geometry):
    """Every URDF <collision> shape of the Allegro hand is a node of the page, last placed at its
    world placement at q0 (the matrix meshcat receives, column-major, to 1e-12 m); the visual
    meshes are visible only with "both"."""
    scenario, grasp, dec, _ = state("allegro-envelope")
    path = export_scene_html(grasp, scenario.q0, None, tmp_path / "scene.html",
                             decomposition=dec, hand_geometry=hand_geometry)
    messages = [umsgpack.unpackb(blob) for blob in commands(path.read_text(encoding="utf-8"))]
    placed = {m["path"]: np.reshape(m["matrix"], (4, 4)).T for m in messages
              if m["type"] == "set_transform"}
    hand = scenario.hand
    model = pin.buildGeomFromUrdf(hand.model, str(hand.urdf_path), pin.GeometryType.COLLISION,
                                  package_dirs=[str(p) for p in Path(hand.urdf_path).parents])
    data = model.createData()
    pin.updateGeometryPlacements(hand.model, hand.model.createData(), model, data, scenario.q0)
    assert model.ngeoms == 21
    for k, geometry in enumerate(model.geometryObjects):
        np.testing.assert_allclose(placed[f"/meshcat/grasp/hand/collisions/{geometry.name}"],
                                   data.oMg[k].homogeneous, atol=1e-12)
    visible = {m["path"]: m["value"] for m in messages
               if m["type"] == "set_property" and m["property"] == "visible"}
    assert visible["/meshcat/grasp/hand/collisions"] is True
    assert visible["/meshcat/grasp/hand/visuals"] is (hand_geometry == "both")


def test_server_runs_inside_the_scene_and_is_killed_on_exit():
    _, grasp, _, _ = state("paper-sec8")
    with GraspScene(grasp) as scene:
        process = scene.server_process
        assert process.poll() is None
        assert scene.url.startswith("http://127.0.0.1:")
    assert process.poll() is not None
    assert scene.server_process is None
    with pytest.raises(ProcessLookupError):
        os.kill(process.pid, 0)
    scene.close()  # idempotent
    with pytest.raises(VisualizationError):
        scene.static_html()


def test_export_replaces_an_existing_page(tmp_path):
    scenario, grasp, _, _ = state("paper-sec8")
    target = tmp_path / "scene.html"
    target.write_text("old")
    export_scene_html(grasp, None, None, target)
    assert "MeshCat.Viewer" in target.read_text(encoding="utf-8")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.html"]


def test_animation_of_the_allegro_motion(tmp_path):
    scenario, grasp, _, _ = state("allegro-envelope")
    motion = DesiredMotion(scenario.object.pose, scenario.motion, "spatial")
    times = np.linspace(0.0, scenario.motion.duration, 7)
    q, poses, forces = scenario.q0, [], []
    qs = []
    for t in times:
        pose = motion.at(t).pose
        q = solve_hand_configuration(grasp, q, pose)
        qs.append(q)
        poses.append(pose)
        forces.append(np.full((grasp.L, grasp.d), 0.1 * t))
    xyzquat = np.array([pin.SE3ToXYZQUAT(p) for p in poses])
    frames = AnimationFrames.from_arrays(times, np.array(qs), xyzquat, np.array(forces))
    for a, b in zip(frames.object_poses, poses, strict=True):
        np.testing.assert_allclose(a.homogeneous, b.homogeneous, atol=1e-12)
    with GraspScene(grasp) as scene:
        scene.show()
        assert scene.animate(frames, fps=6) == len(times)
        path = scene.save_html(tmp_path / "scene.html")
    blob = b"".join(commands(path.read_text(encoding="utf-8")))
    for needle in (b"set_animation", b"/meshcat/grasp/object/body", b".quaternion", b".scale",
                   b"/meshcat/grasp/hand/visuals/link_15.0_tip_0"):
        assert needle in blob, needle


def test_animation_frames_accept_planar_poses_and_reject_bad_shapes():
    frames = AnimationFrames.from_arrays([0.0, 1.0], np.zeros((2, 4)), [[0.1, 0.2, 0.5], [0, 0, 0]])
    np.testing.assert_allclose(frames.object_poses[0].translation, [0.1, 0.2, 0.0])
    np.testing.assert_allclose(frames.object_poses[0].rotation, pin.utils.rotate("z", 0.5))
    with pytest.raises(ShapeError):
        AnimationFrames.from_arrays([0.0, 1.0], np.zeros((3, 4)), [pin.SE3.Identity()] * 2)
    with pytest.raises(ShapeError):
        AnimationFrames.from_arrays([1.0, 0.0], np.zeros((2, 4)), [pin.SE3.Identity()] * 2)
    with pytest.raises(ShapeError):
        AnimationFrames.from_arrays([0.0, 1.0], np.zeros((2, 4)), np.zeros((2, 5)))
    with pytest.raises(ShapeError):
        AnimationFrames.from_arrays([0.0], np.zeros((1, 4)), [pin.SE3.Identity()],
                                    forces=np.zeros((1, 3)))


def test_scene_rejects_bad_options():
    _, grasp, _, _ = state("paper-sec8")
    with pytest.raises(ShapeError):
        GraspScene(grasp, force_scale=-1.0)
    with pytest.raises(ShapeError):
        GraspScene(grasp, camera_direction=(0.0, 0.0, 0.0))
    with pytest.raises(ShapeError, match="hand_geometry must be one of visual, collision, both, "
                                         "got 'collisions'"):
        GraspScene(grasp, hand_geometry="collisions")


def test_animation_accepts_a_simulation_result(tmp_path):
    scenario, grasp, _, forces = state("paper-sec8")
    n = 5
    pose = scenario.object.pose
    planar_pose = [pose.translation[0], pose.translation[1], 0.0]
    object_joint = np.tile([pose.translation[0], pose.translation[1], 1.0, 0.0], (n, 1))
    result = SimpleNamespace(  # the fields of hybrid_grasp.simulation.SimulationResult it reads
        t=np.linspace(0.0, 0.1, n),
        q=np.hstack([np.tile(scenario.q0, (n, 1)), object_joint]),  # hand joints, then object's
        object_pose=np.tile(planar_pose, (n, 1)),
        forces=np.repeat(forces[None], n, axis=0),
        n_records=n,
        pose_at=lambda k: pin.SE3(np.eye(3), np.array([*planar_pose[:2], 0.0])),  # theta = 0
    )
    path = export_scene_html(grasp, None, None, tmp_path / "scene.html", animation=result)
    assert b"set_animation" in b"".join(commands(path.read_text(encoding="utf-8")))


@pytest.mark.parametrize(("shape", "needles"), [
    (Capsule(0.02, 0.05), [b"/meshcat/grasp/object/body/shaft", b"/meshcat/grasp/object/body/top",
                           b"CylinderGeometry", b"SphereGeometry"]),
    (Sphere(0.04), [b"/meshcat/grasp/object/body", b"SphereGeometry"]),
])
def test_object_shapes_are_drawn(tmp_path, shape, needles):
    """A spatial grasp of the Allegro hand with its object replaced by another shape."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the contacts are not on this object's surface
        base = load_problem("allegro-4")
        obj = RigidObject.create(0.2, center_of_gravity=base.object.pose.act(base.object.com),
                                 shape=shape)
        grasp = Grasp(base.hand, obj, base.contacts, base.q0)
    html = export_scene_html(grasp, None, None, tmp_path / "shape.html").read_text("utf-8")
    blob = b"".join(commands(html))
    for needle in needles:
        assert needle in blob, needle
