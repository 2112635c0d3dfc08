<mujoco model="hhrc_block">
  <!-- A toy block: a 4.5 cm cube. Color is set per instance by BlockObject (visual geom rgba). -->
  <worldbody>
    <body>
      <body name="object">
        <geom name="box" type="box" size="0.0225 0.0225 0.0225" pos="0 0 0" density="600"
              friction="1.0 0.005 0.0001" condim="4" group="0" rgba="0.8 0.8 0.8 1"/>
      </body>
      <site rgba="0 0 0 0" size="0.005" pos="0 0 -0.0225" name="bottom_site"/>
      <site rgba="0 0 0 0" size="0.005" pos="0 0 0.0225" name="top_site"/>
      <site rgba="0 0 0 0" size="0.005" pos="0.0225 0.0225 0" name="horizontal_radius_site"/>
    </body>
  </worldbody>
</mujoco>
