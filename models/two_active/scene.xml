<mujoco model="two_active scene">
  <include file="two_active.xml"/>

  <compiler angle="radian"/>

  <asset>
    <texture type="2d" colorspace="auto" name="grid" builtin="checker" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3" width="300" height="300"/>
    <texture type="skybox" colorspace="auto" name="sky" builtin="gradient" rgb1="0.32 0.42 0.52" rgb2="0.02 0.03 0.05" width="64" height="384"/>
    <material name="grid" texture="grid" texrepeat="5 5"/>
  </asset>

  <worldbody>
    <geom name="floor" size="6.2 12 0.05" pos="1.25 0 0" type="plane" contype="0" material="grid"/>
    <camera name="overview" quat="0.707107 0.707107 0 0" pos="1.25 -6.27394 1"/>
    <light name="top" castshadow="false" pos="1.25 -2 5" dir="0 0.447214 -0.894427" type="directional"/>
  </worldbody>
  <equality>
    <joint name="hold_platform_phi" joint1="platform_phi" solref="0.02 1"/>
  </equality>
</mujoco>
