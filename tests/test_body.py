"""The body's geometry, read from the MJCF and checked against §4.2 and Fig. 7 of the paper."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import arm_lengths, inverse_kinematics

from selfprior_mj import tasks
from selfprior_mj.body import ControlledJoints, InfantPhysics
from selfprior_mj.body.tactile import patches_from_model


def _xy(physics: InfantPhysics, body: str) -> np.ndarray:
    return physics.data.ptr.body(body).xpos[:2].copy()


def test_link_lengths_match_the_paper(physics: InfantPhysics) -> None:
    """Torso 140 mm between the shoulders; upper arms 70 mm; forearms 80 mm (§4.2)."""
    physics.set_joint_positions(np.zeros(3))
    left_shoulder, right_shoulder = _xy(physics, "left_upper_arm"), _xy(physics, "right_upper_arm")
    assert np.linalg.norm(right_shoulder - left_shoulder) == pytest.approx(0.140)
    assert np.linalg.norm(_xy(physics, "left_forearm") - left_shoulder) == pytest.approx(0.070)
    left_forearm = physics.model.ptr.geom("left_forearm")
    assert 2 * left_forearm.size[1] == pytest.approx(0.080)  # capsule half-length
    assert arm_lengths(physics) == pytest.approx((0.070, 0.080))
    hand = physics.hand_world_position()[:2]
    assert np.linalg.norm(hand - right_shoulder) == pytest.approx(0.150)  # arm straight at 0, 0


def test_left_arm_is_fixed_at_the_papers_angles(physics: InfantPhysics) -> None:
    """Left shoulder 2π/3 and elbow π/3 under the mirror convention (angles from the shoulder
    line, pointing away from the torso, turning towards the front; elbow from the upper arm)."""
    shoulder, elbow = _xy(physics, "left_upper_arm"), _xy(physics, "left_forearm")
    upper = elbow - shoulder
    # The forearm's body frame has its x axis along the forearm (its geom runs from 0 to +x).
    forearm_dir = physics.data.ptr.body("left_forearm").xmat.reshape(3, 3)[:2, 0]
    # Mirror of the right arm: a direction at angle a from the left shoulder line is (-cos a, sin a).
    shoulder_angle = math.atan2(upper[1], -upper[0])
    forearm_angle = math.atan2(forearm_dir[1], -forearm_dir[0]) % (2 * math.pi)
    assert shoulder_angle == pytest.approx(2 * math.pi / 3)
    assert forearm_angle - shoulder_angle == pytest.approx(math.pi / 3)
    # Fig. 7: the left forearm lies across the front of the body, parallel to the torso.
    assert forearm_dir[1] == pytest.approx(0.0, abs=1e-12)
    assert elbow[1] > 0.05


def test_right_arm_mirrors_the_left_at_the_same_angles(physics: InfantPhysics) -> None:
    """At shoulder 2π/3 and elbow π/3 the right hand sits at the mirror image of the left wrist."""
    physics.set_joint_positions(np.array([2 * math.pi / 3, math.pi / 3, 0.0]))
    left_elbow = _xy(physics, "left_forearm")
    left_wrist = left_elbow + np.array([0.080, 0.0])
    np.testing.assert_allclose(physics.hand_world_position()[:2], left_wrist * [-1, 1], atol=1e-12)


def test_controlled_joints_ranges_and_step_sizes(physics: InfantPhysics) -> None:
    """Joint ranges [0, 2π/3], [0, 3π/4], [0, 20 mm]; steps 0.05 rad, 0.05 rad, 0.5 mm (§4.2)."""
    joints = physics.controlled_joints
    assert joints.names == ("right_shoulder", "right_elbow", "hand_height")
    np.testing.assert_allclose(
        joints.ranges, [[0, 2 * math.pi / 3], [0, 3 * math.pi / 4], [0, 0.020]], rtol=1e-15
    )
    np.testing.assert_allclose(joints.step_sizes, [0.05, 0.05, 0.0005])
    assert physics.hand_radius == pytest.approx(0.006)
    assert physics.sticker_radius == pytest.approx(0.004)


def test_tactile_grid_is_80_by_30_taxels_at_1mm_beside_the_forearm(physics: InfantPhysics) -> None:
    grid = physics.tactile_grid
    assert grid.shape == (80, 30)
    assert grid.size == pytest.approx((0.080, 0.030))
    assert grid.pitch == pytest.approx((0.001, 0.001))
    assert grid.touch_range == pytest.approx(0.010)
    # The grid's near edge (v = 0) runs along the forearm's axis, from elbow to wrist, in its
    # plane; the grid extends away from the torso (laterally).
    elbow = physics.from_grid([0.0, 0.0, 0.0])
    wrist = physics.from_grid([0.080, 0.0, 0.0])
    np.testing.assert_allclose(elbow[:2], _xy(physics, "left_forearm"), atol=1e-12)
    np.testing.assert_allclose(wrist - elbow, [0.080, 0.0, 0.0], atol=1e-12)
    far_edge = physics.from_grid([0.0, 0.030, 0.0])
    assert far_edge[1] - elbow[1] == pytest.approx(0.030)
    assert far_edge[2] == pytest.approx(0.0) and elbow[2] == pytest.approx(0.0)


def test_hand_reaches_every_taxel_within_the_joint_ranges(physics: InfantPhysics) -> None:
    """Every taxel centre and every grid corner is reachable by the hand centre (Fig. 7)."""
    grid = physics.tactile_grid
    centres_u, centres_v = grid.taxel_centres
    corners = [(0.0, 0.0), (grid.size[0], 0.0), (0.0, grid.size[1]), grid.size]
    points = [(u, v) for u in centres_u for v in centres_v] + corners
    joints = physics.controlled_joints
    worst = 0.0
    for u, v in points:
        shoulder, elbow = inverse_kinematics(physics, u, v)
        assert joints.low[0] <= shoulder <= joints.high[0], (u, v, shoulder)
        assert joints.low[1] <= elbow <= joints.high[1], (u, v, elbow)
        physics.set_joint_positions(np.array([shoulder, elbow, 0.0]))
        worst = max(worst, float(np.linalg.norm(physics.hand_position() - [u, v, 0.0])))
    assert worst < 1e-9


def test_higher_dof_body_has_its_own_joints_and_the_same_skin() -> None:
    physics = tasks.make_physics("infant_arm5.xml")
    assert physics.controlled_joints.names == (
        "right_shoulder_yaw",
        "right_shoulder_pitch",
        "right_shoulder_roll",
        "right_elbow",
        "right_wrist",
    )
    assert physics.tactile_grid == tasks.make_physics("infant.xml").tactile_grid


def test_a_body_without_skin_is_rejected_with_what_it_lacks() -> None:
    import mujoco

    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><joint name='j' range='0 1'/><geom size='.01'/></body>"
        "</worldbody><actuator><general joint='j' ctrlrange='-1 1'/></actuator></mujoco>"
    )
    with pytest.raises(ValueError, match="no skin.*_shape"):
        patches_from_model(model, [1])
    assert ControlledJoints.from_model(model).names == ("j",)


def test_a_hand_with_no_skin_it_can_press_is_rejected_when_the_body_loads() -> None:
    # two hands, and the only patch rides on the right hand's own forearm
    xml = """<mujoco>
      <custom><numeric name="tactile_range" data="0.01"/>
              <numeric name="skin_shape" data="8 3"/></custom>
      <worldbody><body name="trunk">
        <body name="right"><joint name="r" range="-1 1"/>
          <geom name="right_hand" size=".006"/>
          <site name="skin" type="box" size=".004 .0015 .0001"/></body>
        <body name="left"><joint name="l" range="-1 1"/><geom name="left_hand" size=".006"/>
        </body>
        <site name="sticker" type="cylinder" size=".004 .0001"/>
      </body></worldbody>
      <actuator><general joint="r" ctrlrange="-1 1"/><general joint="l" ctrlrange="-1 1"/>
      </actuator></mujoco>"""
    with pytest.raises(ValueError, match="'right_hand' can press no patch"):
        InfantPhysics.from_xml_string(xml)
