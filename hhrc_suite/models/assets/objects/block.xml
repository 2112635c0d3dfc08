<mujoco model="hhrc_block">
  <!-- A toy block: a 4.5 cm cube. Color is set per instance by BlockObject (visual geom rgba).
       solref 8 ms, as the table's and the hands' (MuJoCo's default, 20 ms, let a block falling on another sink
       in over several substeps); solmix 1e-6: a block|block contact takes it, a contact with the table, a hand
       (solmix 1e6) or the robot (1) takes theirs. -->
  <worldbody>
    <body>
      <body name="object">
        <geom name="box" type="box" size="0.0225 0.0225 0.0225" pos="0 0 0" density="600"
              friction="1.0 0.005 0.0001" condim="4" solref="0.008 1" solmix="1e-6" group="0" rgba="0.8 0.8 0.8 1"/>
      </body>
      <site rgba="0 0 0 0" size="0.005" pos="0 0 -0.0225" name="bottom_site"/>
      <site rgba="0 0 0 0" size="0.005" pos="0 0 0.0225" name="top_site"/>
      <site rgba="0 0 0 0" size="0.005" pos="0.0225 0.0225 0" name="horizontal_radius_site"/>
    </body>
  </worldbody>
</mujoco>
