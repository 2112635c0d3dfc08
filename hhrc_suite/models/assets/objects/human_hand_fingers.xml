<mujoco model="hhrc_human_hand">
  <!-- the default human hand (HHRC_FINGERS=0: human_hand.xml), with fingers that move (models/hand_fingers.py): the four
       fingers on one hinge at the knuckles and an opposing thumb on a hinge at the heel of the palm, each a
       child body with gravity compensation, driven by a position actuator (added by add_hand_to_world).
       Closed on a block lying on the palm they press its two opposite faces across the hand's x axis;
       their tips stay ~8 mm short of the block's far face (palm down: of what it is set on); the thumb, shorter,
       presses its face higher, ~2 cm short of it (at the pass point h1's wrist rises 1.1-1.5 cm over its palm
       under h2's thumb side: a thumb as long as the fingers stopped on it at 1 rad).
       Otherwise as human_hand.xml (the rigid mitten): a right hand, palm up, fingers along +x.
       Frame: origin at the palm center; the palm's top surface is at z = +0.011.
       Collision geoms (group 0): palm, fingers, thumb, wrist, forearm (light: the hand is carried by its weld).
       Visual only (group 1): palm pads, sleeve.
       The hand is a dynamic body (free joint added by HumanHandObject) with gravity compensation,
       meant to be welded to an invisible mocap target that is moved every control step. -->
  <worldbody>
    <body>
      <body name="object" gravcomp="1">
        <geom name="palm" type="box" size="0.048 0.042 0.011" pos="0 0 0" group="0" friction="1.0 0.005 0.0001" condim="4" solref="0.008 1" solmix="1e6" rgba="0.93 0.75 0.62 1"/>
        <geom name="heel_pad" type="ellipsoid" size="0.030 0.036 0.012" pos="-0.030 0.004 -0.001" group="1" contype="0" conaffinity="0" mass="1e-8" rgba="0.93 0.75 0.62 1"/>
        <geom name="thenar_pad" type="ellipsoid" size="0.030 0.016 0.012" pos="-0.016 -0.030 0.000" euler="0 0 -0.5" group="1" contype="0" conaffinity="0" mass="1e-8" rgba="0.93 0.75 0.62 1"/>
        <geom name="wrist" type="capsule" fromto="-0.050 0 -0.004 -0.085 0 -0.010" size="0.030" group="0" mass="0.02" friction="1.0 0.005 0.0001" condim="4" solref="0.008 1" solmix="1e6" rgba="0.93 0.75 0.62 1"/>
        <geom name="forearm" type="capsule" fromto="-0.085 0 -0.010 -0.330 0 -0.060" size="0.034" group="0" mass="0.05" friction="1.0 0.005 0.0001" condim="4" solref="0.008 1" solmix="1e6" rgba="0.93 0.75 0.62 1"/>
        <geom name="sleeve" type="cylinder" fromto="-0.250 0 -0.044 -0.340 0 -0.062" size="0.042" group="1" contype="0" conaffinity="0" mass="1e-8" rgba="0.25 0.35 0.55 1"/>
        <!-- the four fingers: one hinge at the knuckles (x 0.044, the palm mid-plane); closing curls them toward the palm side (+z) -->
        <body name="fingers" pos="0.044 0 0" gravcomp="1">
          <joint name="fingers_flex" type="hinge" axis="0 -1 0" range="-0.05 2.4" limited="true" damping="0.03" armature="0.0005"/>
          <geom name="index0" type="capsule" fromto="0.0000 -0.0290 0.0000 0.0270 -0.0290 0.0040" size="0.0085" group="0" friction="1.0 0.005 0.0001" condim="4" solref="0.008 1" solmix="1e6" rgba="0.93 0.75 0.62 1"/>
          <geom name="index1" type="capsule" fromto="0.0270 -0.0290 0.0040 0.0400 -0.0290 0.0090" size="0.0085" group="0" friction="1.0 0.005 0.0001" condim="4" solref="0.008 1" solmix="1e6" rgba="0.93 0.75 0.62 1"/>
          <geom name="middle0" type="capsule" fromto="0.0000 -0.0095 0.0000 0.0280 -0.0095 0.0040" size="0.0088" group="0" friction="1.0 0.005 0.0001" condim="4" solref="0.008 1" solmix="1e6" rgba="0.93 0.75 0.62 1"/>
          <geom name="middle1" type="capsule" fromto="0.0280 -0.0095 0.0040 0.0410 -0.0095 0.0090" size="0.0088" group="0" friction="1.0 0.005 0.0001" condim="4" solref="0.008 1" solmix="1e6" rgba="0.93 0.75 0.62 1"/>
          <geom name="ring0" type="capsule" fromto="0.0000 0.0095 0.0000 0.0270 0.0095 0.0040" size="0.0085" group="0" friction="1.0 0.005 0.0001" condim="4" solref="0.008 1" solmix="1e6" rgba="0.93 0.75 0.62 1"/>
          <geom name="ring1" type="capsule" fromto="0.0270 0.0095 0.0040 0.0400 0.0095 0.0090" size="0.0085" group="0" friction="1.0 0.005 0.0001" condim="4" solref="0.008 1" solmix="1e6" rgba="0.93 0.75 0.62 1"/>
          <geom name="little0" type="capsule" fromto="0.0000 0.0280 0.0000 0.0240 0.0280 0.0040" size="0.0075" group="0" friction="1.0 0.005 0.0001" condim="4" solref="0.008 1" solmix="1e6" rgba="0.93 0.75 0.62 1"/>
          <geom name="little1" type="capsule" fromto="0.0240 0.0280 0.0040 0.0360 0.0280 0.0090" size="0.0075" group="0" friction="1.0 0.005 0.0001" condim="4" solref="0.008 1" solmix="1e6" rgba="0.93 0.75 0.62 1"/>
        </body>
        <!-- the thumb: a hinge at the heel of the palm (x -0.044); open it lies back inside the wrist, closing it rises to oppose the fingers -->
        <body name="thumb" pos="-0.044 0 0" gravcomp="1">
          <joint name="thumb_flex" type="hinge" axis="0 1 0" range="-0.05 2.4" limited="true" damping="0.03" armature="0.0005"/>
          <geom name="thumb0" type="capsule" fromto="0.0000 0.0000 0.0000 -0.0180 0.0000 0.0000" size="0.0095" group="0" friction="1.0 0.005 0.0001" condim="4" solref="0.008 1" solmix="1e6" rgba="0.93 0.75 0.62 1"/>
          <geom name="thumb1" type="capsule" fromto="-0.0180 0.0000 0.0000 -0.0290 0.0000 0.0030" size="0.009" group="0" friction="1.0 0.005 0.0001" condim="4" solref="0.008 1" solmix="1e6" rgba="0.93 0.75 0.62 1"/>
        </body>
        <site name="palm_site" pos="0 0 0.011" size="0.004" rgba="0 0 0 0"/>
      </body>
      <site rgba="0 0 0 0" size="0.005" pos="0 0 -0.011" name="bottom_site"/>
      <site rgba="0 0 0 0" size="0.005" pos="0 0 0.04" name="top_site"/>
      <site rgba="0 0 0 0" size="0.005" pos="0.12 0.08 0" name="horizontal_radius_site"/>
    </body>
  </worldbody>
</mujoco>
