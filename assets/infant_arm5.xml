<!-- A higher-DoF infant body: the paper's torso and tactile left forearm (common/) with a
     5-joint right arm, to show that the task needs no change for more degrees of freedom.

     Right arm: upper arm 70 mm, forearm 55 mm, hand link 25 mm (the same 150 mm reach as the
     paper's arm), a 6 mm sphere `right_hand` at its end. There is no pseudo-z slide: the hand's
     height above the skin comes from the shoulder's elevation and roll.
     - right_shoulder_yaw   [0, 2π/3]   in the xy-plane, the paper's shoulder convention
     - right_shoulder_pitch [0, 0.15]   elevation of the upper arm above the xy-plane
     - right_shoulder_roll  [-0.2, 0.2] about the upper arm's long axis (tilts the elbow's plane)
     - right_elbow          [0, 3π/4]   the paper's elbow convention
     - right_wrist          [-π/4, π/4] in the forearm's plane -->
<mujoco model="infant_arm5">
  <include file="common/scene.xml"/>
  <include file="common/tactile.xml"/>
  <include file="common/left_forearm_skin.xml"/>

  <worldbody>
    <include file="common/torso_left_arm.xml"/>

    <body name="right_upper_arm" pos="0.07 0 0">
      <joint name="right_shoulder_yaw" type="hinge" axis="0 0 1" range="0 2.0943951023931953"/>
      <joint name="right_shoulder_pitch" type="hinge" axis="0 -1 0" range="0 0.15"/>
      <joint name="right_shoulder_roll" type="hinge" axis="1 0 0" range="-0.2 0.2"/>
      <geom name="right_upper_arm" class="limb" fromto="0 0 0 0.07 0 0"/>
      <body name="right_forearm" pos="0.07 0 0">
        <joint name="right_elbow" type="hinge" axis="0 0 1" range="0 2.356194490192345"/>
        <geom name="right_forearm" class="limb" fromto="0 0 0 0.055 0 0"/>
        <body name="right_palm" pos="0.055 0 0">
          <joint name="right_wrist" type="hinge" axis="0 0 1"
                 range="-0.7853981633974483 0.7853981633974483"/>
          <geom name="right_palm" class="limb" fromto="0 0 0 0.025 0 0" size="0.0035"/>
          <geom name="right_hand" type="sphere" pos="0.025 0 0" size="0.006" material="hand"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- gear = step per unit action (rad per step). Elevation steps are small so that the hand
         moves up and down by about the paper's 0.5 mm per step. -->
    <general name="right_shoulder_yaw" joint="right_shoulder_yaw" gear="0.05" ctrlrange="-1 1"/>
    <general name="right_shoulder_pitch" joint="right_shoulder_pitch" gear="0.004"
             ctrlrange="-1 1"/>
    <general name="right_shoulder_roll" joint="right_shoulder_roll" gear="0.02" ctrlrange="-1 1"/>
    <general name="right_elbow" joint="right_elbow" gear="0.05" ctrlrange="-1 1"/>
    <general name="right_wrist" joint="right_wrist" gear="0.05" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
