<!-- Shared scene of the infant bodies: units, options, look, floor, light and cameras.
     Included at the top level of a body file (MJCF <include>). SI units throughout. -->
<mujoco>
  <compiler angle="radian" autolimits="true"/>
  <!-- The bodies are kinematic (the paper moves joints directly, it simulates no dynamics):
       the task writes joint positions and recomputes kinematics. One control step is 20 ms
       of nominal time, which sets the frame rate of videos (50 fps); gravity is off so that a
       plain mj_step (used only by benchmarks) leaves the pose where it is. -->
  <option timestep="0.02" gravity="0 0 0"/>
  <visual>
    <global offwidth="640" offheight="640"/>
    <quality shadowsize="0"/>
    <headlight ambient="0.45 0.45 0.45" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
  </visual>

  <asset>
    <texture name="floor" type="2d" builtin="checker" rgb1="0.86 0.86 0.84" rgb2="0.80 0.80 0.78"
             width="256" height="256"/>
    <material name="floor" texture="floor" texrepeat="8 8"/>
    <material name="body" rgba="0.93 0.76 0.64 1"/>
    <material name="skin_sensor" rgba="1.0 0.92 0.84 1"/>
    <material name="hand" rgba="0.85 0.12 0.10 1"/>
    <material name="sticker" rgba="0.10 0.35 0.95 1"/>
  </asset>

  <default>
    <!-- Nothing collides: touch is computed from geometry (selfprior_mj.body.tactile). -->
    <geom contype="0" conaffinity="0" material="body"/>
    <site group="3"/>
    <default class="limb">
      <geom type="capsule" size="0.004"/>
    </default>
  </default>

  <worldbody>
    <geom name="floor" type="plane" pos="0 0.05 -0.012" size="0.3 0.3 0.01" material="floor"/>
    <light name="top" pos="0 0.05 0.6" dir="0 0 -1" castshadow="false"/>
    <!-- Looking straight down: image right = +x (the left forearm's length), image up = +y. -->
    <camera name="top" pos="0.02 0.06 0.40" xyaxes="1 0 0 0 1 0" fovy="40"/>
    <!-- From in front of and above the chest, so that the hand's height is visible. -->
    <camera name="oblique" pos="0.02 -0.14 0.25" xyaxes="1 0 0 0 0.25 0.21" fovy="42"/>
  </worldbody>
</mujoco>
