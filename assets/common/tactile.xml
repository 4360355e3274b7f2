<!-- The tactile skin's parameters, read by selfprior_mj.body.tactile.TactileGrid.
     A body that defines its own grid changes these and the `tactile_grid` site. -->
<mujoco>
  <custom>
    <!-- Taxels along x and across y of the `tactile_grid` site (1 mm pitch on 80 x 30 mm). -->
    <numeric name="tactile_grid_shape" data="80 30"/>
    <!-- Touch range (m): a hand at height h reads 1 - h / range, nothing above it (§4.2). -->
    <numeric name="tactile_range" data="0.01"/>
  </custom>
</mujoco>
