<!-- Torso and the left arm with its tactile forearm, shared by every body (Fig. 7, §4.2).
     Included inside <worldbody>.

     Angle conventions (the paper gives ranges, not zeros; these reproduce Fig. 7):
     - The torso runs along the world x axis, shoulders at x = -70 mm (left) and +70 mm (right);
       the body faces +y. Both arms lie in the xy-plane (z = 0).
     - A shoulder angle is measured from the shoulder line, pointing away from the torso, and
       turns towards the front (+y). An elbow angle is measured from the upper arm and turns
       the same way. The two arms are mirror images: on the right arm both turn
       counter-clockwise about +z, on the left arm clockwise.
     - The left arm is rigid at shoulder 2π/3 and elbow π/3: its upper arm points forward and
       inwards (world yaw π - 2π/3 = π/3) and its forearm runs parallel to the torso, across the
       front of the body (world yaw π - 2π/3 - π/3 = 0), from the elbow at (-35.0, 60.6) mm to the
       wrist at (45.0, 60.6) mm. -->
<mujoco>
  <body name="torso">
    <geom name="torso" class="limb" fromto="-0.07 0 0 0.07 0 0" size="0.007"/>
    <body name="left_upper_arm" pos="-0.07 0 0" euler="0 0 1.0471975511965976">
      <geom name="left_upper_arm" class="limb" fromto="0 0 0 0.07 0 0"/>
      <body name="left_forearm" pos="0.07 0 0" euler="0 0 -1.0471975511965976">
        <geom name="left_forearm" class="limb" fromto="0 0 0 0.08 0 0"/>
        <!-- Tactile sensor surface, 80 x 30 mm, lying laterally beside the forearm (on the side
             away from the torso). The site's frame is the grid's frame: x along the forearm
             (elbow -> wrist), y across it (away from the torso), z the surface normal; the sensor
             plane is the site's xy-plane. Its taxel counts and touch range are the custom
             numerics `tactile_shape` (common/left_forearm_skin.xml) and `tactile_range` (common/tactile.xml). -->
        <site name="tactile" type="box" pos="0.04 0.015 0" size="0.04 0.015 0.0002"
              material="skin_sensor" group="0"/>
        <!-- The caregiver's sticker: radius 4 mm, height 0, on the sensor surface. The task
             moves it (site_pos) and shows or hides it (alpha) when it attaches or removes it. -->
        <site name="sticker" type="cylinder" pos="0.04 0.015 0.0003" size="0.004 0.0001"
              material="sticker" rgba="0.10 0.35 0.95 0" group="0"/>
      </body>
    </body>
  </body>
</mujoco>
