<!-- The skin's touch range, one for every patch of every body (selfprior_mj.body.tactile).
     Each patch is a box site S with its own numeric S_shape (taxels along, across). -->
<mujoco>
  <custom>
    <!-- Touch range (m): a hand at height h reads 1 - h / range, nothing above it (§4.2). -->
    <numeric name="tactile_range" data="0.01"/>
  </custom>
</mujoco>
