"""Tests of hybrid_grasp.urdf_checks: URDF files that are not fixed-base hands are refused, by
name."""

from __future__ import annotations

import pytest

from hybrid_grasp import HandModel
from hybrid_grasp.descriptions import project_urdf
from hybrid_grasp.exceptions import ModelError
from hybrid_grasp.urdf_checks import check_urdf

LINK = ('<link name="{name}"><inertial><origin xyz="0.05 0 0" rpy="0 0 0"/><mass value="0.02"/>'
        '<inertia ixx="1e-6" ixy="0" ixz="0" iyy="2e-5" iyz="0" izz="2e-5"/></inertial></link>')
JOINT = ('<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
         '<origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="{axis}"/>'
         '<limit lower="{lower}" upper="{upper}" effort="1" velocity="1"/></joint>')


UNIT_INERTIA = '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>'


def _urdf(tmp_path, links=("palm", "a", "b"), joints=None, raw: str | None = None):
    if raw is None:
        joints = joints if joints is not None else [
            dict(name="j1", parent="palm", child="a"), dict(name="j2", parent="a", child="b")]
        body = "".join(LINK.format(name=n) for n in links)
        for j in joints:
            spec = dict(kind="revolute", xyz="0.1 0 0", axis="0 0 1", lower="-1", upper="1")
            spec.update(j)
            body += JOINT.format(**spec)
        raw = f'<?xml version="1.0"?><robot name="t">{body}</robot>'
    path = tmp_path / "hand.urdf"
    path.write_text(raw)
    return path


def test_a_good_hand_passes_and_loads(tmp_path):
    path = _urdf(tmp_path)
    check_urdf(path)
    assert HandModel.from_urdf(path, "planar").nq == 2
    check_urdf(project_urdf("two_finger_planar"))
    check_urdf(project_urdf("three_link_planar"))


@pytest.mark.parametrize(("spec", "element", "fragment"), [
    (dict(joints=[dict(name="j1", parent="palm", child="a"),
                  dict(name="j2", parent="b", child="b")]), "j2", "also its parent"),
    (dict(joints=[dict(name="j1", parent="palm", child="a"),
                  dict(name="j2", parent="a", child="c")]), "j2", "child link 'c' is not defined"),
    (dict(joints=[dict(name="j1", parent="palm", child="a"),
                  dict(name="j2", parent="palm", child="a")]), "a", "child of two joints"),
    (dict(joints=[dict(name="j1", parent="palm", child="a")]), "b", "one root link"),
    (dict(links=("palm", "a", "b", "c"),
          joints=[dict(name="j1", parent="palm", child="a"), dict(name="j2", parent="b", child="c"),
                  dict(name="j3", parent="c", child="b")]), None, "cycle"),
    (dict(joints=[dict(name="j1", parent="palm", child="a", kind="floating"),
                  dict(name="j2", parent="a", child="b")]), "j1", "'floating'"),
    (dict(joints=[dict(name="j1", parent="palm", child="a", kind="planar"),
                  dict(name="j2", parent="a", child="b")]), "j1", "'planar'"),
    (dict(joints=[dict(name="j1", parent="palm", child="a"),
                  dict(name="j2", parent="a", child="b", kind="floating")]), "j2", "'floating'"),
    (dict(joints=[dict(name="j1", parent="palm", child="a", xyz="1e300 0 0"),
                  dict(name="j2", parent="a", child="b")]), "joint 'j1'", "more than 1000 m"),
    (dict(joints=[dict(name="j1", parent="palm", child="a", lower="1", upper="-1"),
                  dict(name="j2", parent="a", child="b")]), "j1", "exceeds upper"),
    (dict(joints=[dict(name="j1", parent="palm", child="a", axis="0 0 2"),
                  dict(name="j2", parent="a", child="b")]), "j1", "unit vector"),
    (dict(joints=[dict(name="j1", parent="palm", child="a", xyz="0.1 abc 0"),
                  dict(name="j2", parent="a", child="b")]), "joint 'j1'", "3 finite numbers"),
    (dict(joints=[dict(name="j1", parent="palm", child="a", axis="nan 0 1"),
                  dict(name="j2", parent="a", child="b")]), "joint 'j1'", "finite"),
    (dict(joints=[dict(name="j1", parent="palm", child="a", kind="ball"),
                  dict(name="j2", parent="a", child="b")]), "j1", "type must be one of"),
    (dict(raw='<robot name="t"><link name="a"/><link name="a"/></robot>'), "a", "defined twice"),
    (dict(raw='<robot name="t"><link name="a"/></robo>'), None, "not well-formed XML"),
    (dict(raw='<notarobot/>'), None, "root element must be <robot>"),
    (dict(raw='<robot name="t"><link name="a"><inertial><mass value="-1"/>' + UNIT_INERTIA +
              '</inertial></link></robot>'), "a", "mass must be > 0 kg, got -1.0"),
    (dict(raw='<robot name="t"><link name="a"><inertial><mass value="x"/>' + UNIT_INERTIA +
              '</inertial></link></robot>'), "link 'a'", "1 finite number"),
    (dict(raw='<robot name="t"><link name="a"><inertial><mass value="1"/></inertial></link>'
              '</robot>'), "link 'a'", "<inertial> has no <inertia>"),
    (dict(raw='<robot name="t"><link name="a"><visual><origin xyz="1 2"/></visual></link>'
              '</robot>'), "link 'a' <visual>", "must be 3 finite numbers"),
    (dict(raw='<robot name="t"><link name="a"/><link name="b"/><joint name="j" type="revolute">'
              '<parent link="a"/><child link="b"/></joint></robot>'), "joint 'j'",
     "a revolute joint needs a <limit>"),
])
def test_bad_urdfs_name_the_element(tmp_path, spec, element, fragment):
    path = _urdf(tmp_path, **spec)
    with pytest.raises(ModelError) as info:
        check_urdf(path)
    assert fragment in str(info.value)
    assert str(path) in str(info.value) or (element and element in str(info.value))
    if element is not None and not element.startswith(("joint", "link")):
        assert info.value.element == element or element in str(info.value)
    with pytest.raises(ModelError):  # and the hand loader says the same
        HandModel.from_urdf(path, "planar")
