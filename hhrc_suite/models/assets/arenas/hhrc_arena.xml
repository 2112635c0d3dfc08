<mujoco model="hhrc_arena">
  <!-- HHRC workspace: one long table shared by the robot (at -x) and two humans (at +x).
       Same element names as robosuite's table_arena.xml (table, table_collision, table_visual,
       table_top, table_leg*_visual), so that TableArena can configure it. Only builtin textures
       are used (no files). Area markings are visual-only geoms placed by HHRCArena. -->
  <asset>
    <texture builtin="gradient" height="256" rgb1=".9 .9 1." rgb2=".2 .3 .4" type="skybox" width="256"/>
    <texture name="hhrc_floor_tex" type="2d" builtin="checker" rgb1="0.72 0.72 0.70" rgb2="0.62 0.62 0.60" width="256" height="256"/>
    <material name="floorplane" texture="hhrc_floor_tex" texrepeat="6 6" texuniform="true" reflectance="0.01" shininess="0.0" specular="0.0"/>
    <texture name="hhrc_wood_tex" type="cube" builtin="flat" rgb1="0.62 0.48 0.34" rgb2="0.55 0.42 0.30" width="64" height="64"/>
    <material name="table_wood" texture="hhrc_wood_tex" reflectance="0.0" shininess="0.1" specular="0.1"/>
    <material name="table_legs_metal" rgba="0.55 0.55 0.58 1" reflectance="0.5" shininess="0.6"/>
    <material name="walls_mat" rgba="0.86 0.86 0.84 1" reflectance="0.0" shininess="0.1" specular="0.1"/>
  </asset>
  <worldbody>
    <geom condim="3" group="1" material="floorplane" name="floor" pos="0 0 0" size="3 3 .125" type="plane"/>
    <geom pos="-1.6 0 1.5" quat="0.5 0.5 0.5 0.5" size="2.5 1.5 0.01" type="box" conaffinity="0" contype="0" group="1" name="wall_rear_visual" material="walls_mat"/>
    <geom pos="0 2.5 1.5" quat="0.7071 0.7071 0 0" size="3 1.5 0.01" type="box" conaffinity="0" contype="0" group="1" name="wall_left_visual" material="walls_mat"/>
    <body name="table" pos="0 0 0.4">
      <geom pos="0 0 0" size="0.4 0.4 0.4" type="box" group="0" name="table_collision" friction="1 0.005 0.0001" solref="0.008 1" solmix="1e6"/>
      <geom pos="0 0 0" size="0.4 0.4 0.4" type="box" conaffinity="0" contype="0" group="1" name="table_visual" material="table_wood"/>
      <site pos="0 0 0.4" name="table_top" size="0.001 0.001 0.001" rgba="0 0 0 0"/>
      <geom pos="0 0 0" size="0.05 0.1" type="cylinder" conaffinity="0" contype="0" group="1" name="table_leg1_visual" material="table_legs_metal"/>
      <geom pos="0 0 0" size="0.05 0.1" type="cylinder" conaffinity="0" contype="0" group="1" name="table_leg2_visual" material="table_legs_metal"/>
      <geom pos="0 0 0" size="0.05 0.1" type="cylinder" conaffinity="0" contype="0" group="1" name="table_leg3_visual" material="table_legs_metal"/>
      <geom pos="0 0 0" size="0.05 0.1" type="cylinder" conaffinity="0" contype="0" group="1" name="table_leg4_visual" material="table_legs_metal"/>
      <!-- area markings: positions and sizes are set by HHRCArena -->
      <geom name="robot_block_area" type="box" size="0.1 0.1 0.0005" pos="0 0 0.4" rgba="0.35 0.55 0.85 0.45" conaffinity="0" contype="0" group="1"/>
      <geom name="handover_marker" type="cylinder" size="0.035 0.0005" pos="0 0 0.4" rgba="0.95 0.65 0.15 0.5" conaffinity="0" contype="0" group="1"/>
      <geom name="build_area" type="box" size="0.1 0.1 0.0005" pos="0 0 0.4" rgba="0.30 0.70 0.35 0.45" conaffinity="0" contype="0" group="1"/>
    </body>
    <light pos="0.5 -0.5 2.5" dir="-0.2 0.2 -1" specular="0.3 0.3 0.3" directional="true" castshadow="false"/>
    <light pos="-0.5 0.5 2.5" dir="0.2 -0.2 -1" diffuse="0.4 0.4 0.4" directional="true" castshadow="false"/>
    <!-- robosuite's standard cameras -->
    <camera mode="fixed" name="frontview" pos="1.6 0 1.45" quat="0.56 0.43 0.43 0.56"/>
    <camera mode="fixed" name="birdview" pos="-0.2 0 3.0" quat="0.7071 0 0 0.7071"/>
    <camera mode="fixed" name="agentview" pos="0.5 0 1.35" quat="0.653 0.271 0.271 0.653"/>
    <camera mode="fixed" name="sideview" pos="-0.0565 1.2761 1.4880" quat="0.0099 0.0069 0.5912 0.8064"/>
    <!-- HHRC cameras: aimed by HHRCArena (look-at) -->
    <camera mode="fixed" name="hhrc_overview" pos="1.6 -1.4 2.0" xyaxes="1 0 0 0 1 0"/>
    <camera mode="fixed" name="hhrc_handover" pos="0.6 -0.7 1.3" xyaxes="1 0 0 0 1 0"/>
  </worldbody>
</mujoco>
