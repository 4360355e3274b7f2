<!-- A whole infant: the paper's torso with both arms free and skin on five patches.

     Lengths are the paper's (§4.2): torso 140 mm between the shoulders, upper arms 70 mm,
     forearms 80 mm (elbow to wrist). Each hand is a 6 mm sphere on a 15 mm palm beyond the
     wrist, so that the wrist moves it.

     Each arm has the 5-joint arm's joints (infant_arm5.xml), mirrored on the left. The angle
     conventions are those of common/torso_left_arm.xml: a shoulder angle is measured from the
     shoulder line, pointing away from the torso, and turns towards the front (+y); an elbow
     angle from the upper arm, the same way; on the right arm both turn counter-clockwise about
     +z, on the left clockwise. At shoulder yaw 2π/3 and elbow π/3 the left arm is where the
     paper fixes it, its forearm across the front of the body from (-35.0, 60.6) to
     (45.0, 60.6) mm, and the right arm is its mirror image.
     - <side>_shoulder_yaw   [0, 3π/4]   in the xy-plane: the paper's 2π/3 and 15° more, the
                                        adduction across the chest that lets each hand reach
                                        the other arm's upper arm and the middle of the chest
     - <side>_shoulder_pitch [0, 0.15]   elevation of the upper arm above the xy-plane
     - <side>_shoulder_roll  [-0.2, 0.2] about the upper arm's long axis
     - <side>_elbow          [0, 3π/4]   the paper's elbow range
     - <side>_wrist          [-π/4, π/4] in the forearm's plane

     Skin (box sites; x along, y across, z the outward normal; numerics <site>_shape below):
     - tactile_left_forearm, tactile_right_forearm: 80 x 30 mm at 1 mm (80 x 30 taxels), lying
       beside the forearm on its side away from the torso when the arm is folded across the
       front, as the paper's left forearm does. On the right forearm, a mirror image, v runs
       from the outer edge towards the forearm (a right-handed frame with the normal up cannot
       mirror the left one).
     - tactile_left_upper_arm, tactile_right_upper_arm: 25 x 20 mm at 1 mm (25 x 20), centred
       on the upper arm, from 40 mm after the shoulder to 5 mm before the elbow: the part the
       other hand reaches (nearer the shoulder it does not, within these joint ranges), at the
       forearm's pitch.
     - tactile_torso: the front of the torso, a vertical face (normal +y, towards the arms),
       90 x 30 mm at 2 mm (45 x 15): from 25 mm inside one shoulder to 25 mm inside the other,
       and 15 mm above and below the arms' plane, where the hands reach. The largest patch has
       the coarsest pitch, so that it holds fewer taxels than a forearm; the hand's disk still
       presses about 28 taxels there and the sticker about 13.
       The arms' patches face up, as the paper's forearm does: the hands press them from above
       and the chest from in front.
     A hand never presses the patches of its own arm (selfprior_mj.body.tactile). -->
<mujoco model="infant_whole">
  <include file="common/scene.xml"/>
  <include file="common/tactile.xml"/>

  <custom>
    <numeric name="tactile_left_forearm_shape" data="80 30"/>
    <numeric name="tactile_right_forearm_shape" data="80 30"/>
    <numeric name="tactile_left_upper_arm_shape" data="25 20"/>
    <numeric name="tactile_right_upper_arm_shape" data="25 20"/>
    <numeric name="tactile_torso_shape" data="45 15"/>
  </custom>

  <default>
    <default class="skin">
      <site type="box" material="skin_sensor" group="0"/>
    </default>
  </default>

  <worldbody>
    <body name="torso">
      <geom name="torso" class="limb" fromto="-0.07 0 0 0.07 0 0" size="0.007"/>
      <!-- The chest: the torso's front face (y = 7 mm, its radius), normal +y, u from the left
           shoulder's side to the right's, v downwards. -->
      <site name="tactile_torso" class="skin" pos="0 0.007 0" xyaxes="1 0 0 0 0 -1"
            size="0.045 0.015 0.0002"/>
      <!-- The caregiver's sticker (radius 4 mm): the task hangs it on the patch it attaches it
           to and shows or hides it (alpha). -->
      <site name="sticker" type="cylinder" pos="0 0 0.0003" size="0.004 0.0001"
            material="sticker" rgba="0.10 0.35 0.95 0" group="0"/>

      <body name="left_upper_arm" pos="-0.07 0 0" euler="0 0 3.141592653589793">
        <joint name="left_shoulder_yaw" type="hinge" axis="0 0 -1" range="0 2.356194490192345"/>
        <joint name="left_shoulder_pitch" type="hinge" axis="0 -1 0" range="0 0.15"/>
        <joint name="left_shoulder_roll" type="hinge" axis="-1 0 0" range="-0.2 0.2"/>
        <geom name="left_upper_arm" class="limb" fromto="0 0 0 0.07 0 0"/>
        <site name="tactile_left_upper_arm" class="skin" pos="0.0525 0 0"
              size="0.0125 0.01 0.0002"/>
        <body name="left_forearm" pos="0.07 0 0">
          <joint name="left_elbow" type="hinge" axis="0 0 -1" range="0 2.356194490192345"/>
          <geom name="left_forearm" class="limb" fromto="0 0 0 0.08 0 0"/>
          <site name="tactile_left_forearm" class="skin" pos="0.04 0.015 0"
                size="0.04 0.015 0.0002"/>
          <body name="left_palm" pos="0.08 0 0">
            <joint name="left_wrist" type="hinge" axis="0 0 -1"
                   range="-0.7853981633974483 0.7853981633974483"/>
            <geom name="left_palm" class="limb" fromto="0 0 0 0.015 0 0" size="0.0035"/>
            <geom name="left_hand" type="sphere" pos="0.015 0 0" size="0.006" material="hand"/>
          </body>
        </body>
      </body>

      <body name="right_upper_arm" pos="0.07 0 0">
        <joint name="right_shoulder_yaw" type="hinge" axis="0 0 1" range="0 2.356194490192345"/>
        <joint name="right_shoulder_pitch" type="hinge" axis="0 -1 0" range="0 0.15"/>
        <joint name="right_shoulder_roll" type="hinge" axis="1 0 0" range="-0.2 0.2"/>
        <geom name="right_upper_arm" class="limb" fromto="0 0 0 0.07 0 0"/>
        <site name="tactile_right_upper_arm" class="skin" pos="0.0525 0 0"
              size="0.0125 0.01 0.0002"/>
        <body name="right_forearm" pos="0.07 0 0">
          <joint name="right_elbow" type="hinge" axis="0 0 1" range="0 2.356194490192345"/>
          <geom name="right_forearm" class="limb" fromto="0 0 0 0.08 0 0"/>
          <site name="tactile_right_forearm" class="skin" pos="0.04 -0.015 0"
                size="0.04 0.015 0.0002"/>
          <body name="right_palm" pos="0.08 0 0">
            <joint name="right_wrist" type="hinge" axis="0 0 1"
                   range="-0.7853981633974483 0.7853981633974483"/>
            <geom name="right_palm" class="limb" fromto="0 0 0 0.015 0 0" size="0.0035"/>
            <geom name="right_hand" type="sphere" pos="0.015 0 0" size="0.006" material="hand"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- gear = step per unit action (rad per step), as on the 5-joint arm. -->
    <general name="left_shoulder_yaw" joint="left_shoulder_yaw" gear="0.05" ctrlrange="-1 1"/>
    <general name="left_shoulder_pitch" joint="left_shoulder_pitch" gear="0.004"
             ctrlrange="-1 1"/>
    <general name="left_shoulder_roll" joint="left_shoulder_roll" gear="0.02" ctrlrange="-1 1"/>
    <general name="left_elbow" joint="left_elbow" gear="0.05" ctrlrange="-1 1"/>
    <general name="left_wrist" joint="left_wrist" gear="0.05" ctrlrange="-1 1"/>
    <general name="right_shoulder_yaw" joint="right_shoulder_yaw" gear="0.05" ctrlrange="-1 1"/>
    <general name="right_shoulder_pitch" joint="right_shoulder_pitch" gear="0.004"
             ctrlrange="-1 1"/>
    <general name="right_shoulder_roll" joint="right_shoulder_roll" gear="0.02"
             ctrlrange="-1 1"/>
    <general name="right_elbow" joint="right_elbow" gear="0.05" ctrlrange="-1 1"/>
    <general name="right_wrist" joint="right_wrist" gear="0.05" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
