<!-- The infant body of the paper's continuous environment (§4.2, Fig. 7).

     Right arm: upper arm 70 mm, forearm 80 mm, hinge joints `right_shoulder` in [0, 2π/3] and
     `right_elbow` in [0, 3π/4], a slide joint `hand_height` in [0, 20 mm] (the paper's pseudo-z
     axis) and a 6 mm sphere `right_hand` at the end of the forearm. Angle conventions: see
     common/torso_left_arm.xml.

     Controlled joints are those with an actuator. The task moves them kinematically: an action
     a in [-1, 1] changes the joint by gear * a per step (radians or metres per step). -->
<mujoco model="infant">
  <include file="common/scene.xml"/>
  <include file="common/tactile.xml"/>
  <include file="common/left_forearm_skin.xml"/>

  <worldbody>
    <include file="common/torso_left_arm.xml"/>

    <body name="right_upper_arm" pos="0.07 0 0">
      <joint name="right_shoulder" type="hinge" axis="0 0 1" range="0 2.0943951023931953"/>
      <geom name="right_upper_arm" class="limb" fromto="0 0 0 0.07 0 0"/>
      <body name="right_forearm" pos="0.07 0 0">
        <joint name="right_elbow" type="hinge" axis="0 0 1" range="0 2.356194490192345"/>
        <geom name="right_forearm" class="limb" fromto="0 0 0 0.08 0 0"/>
        <body name="right_hand" pos="0.08 0 0">
          <joint name="hand_height" type="slide" axis="0 0 1" range="0 0.02"/>
          <geom name="right_hand" type="sphere" size="0.006" material="hand"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- gear = step per unit action: 0.05 rad, 0.05 rad, 0.5 mm (§4.2). -->
    <general name="right_shoulder" joint="right_shoulder" gear="0.05" ctrlrange="-1 1"/>
    <general name="right_elbow" joint="right_elbow" gear="0.05" ctrlrange="-1 1"/>
    <general name="hand_height" joint="hand_height" gear="0.0005" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
