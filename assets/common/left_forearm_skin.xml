<!-- The taxels of the rigid left forearm's patch, the site `tactile` of torso_left_arm.xml:
     80 along x and 30 across y, a 1 mm pitch on its 80 x 30 mm (§4.2). -->
<mujoco>
  <custom>
    <numeric name="tactile_shape" data="80 30"/>
  </custom>
</mujoco>
