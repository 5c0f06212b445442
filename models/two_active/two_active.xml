<mujoco model="two_active">
  <compiler angle="radian"/>

  <option timestep="0.001" impratio="100" tolerance="1e-12" integrator="implicitfast" cone="elliptic"/>

  <size nkey="1"/>

  <worldbody>
    <body name="mb1">
      <inertial pos="0 0 0.35" mass="150" diaginertia="12.25 12.25 12.25"/>
      <joint name="mb1_x" type="slide" axis="1 0 0"/>
      <joint name="mb1_y" type="slide"/>
      <joint name="mb1_tilt" axis="0 -1 0"/>
      <geom name="mb1_chassis" size="0.35 0.1 0.345" pos="0 0 0.355" type="box" contype="0" conaffinity="0" group="1" rgba="0.35 0.45 0.6 1" mass="0"/>
      <geom name="mb1_mast" size="0.02 0.02 1" pos="0.35 0 1" type="box" contype="0" conaffinity="0" group="1" rgba="0.35 0.45 0.6 1" mass="0"/>
      <geom name="mb1_foot0" size="0.01" pos="-0.35 0 0.01" conaffinity="0" condim="1" priority="1" friction="0 0 0" solref="0.004" solimp="0.99 0.999" rgba="0.15 0.15 0.15 1" mass="0"/>
      <geom name="mb1_foot1" size="0.01" pos="0.35 0 0.01" conaffinity="0" condim="1" priority="1" friction="0 0 0" solref="0.004" solimp="0.99 0.999" rgba="0.15 0.15 0.15 1" mass="0"/>
      <site name="mb1_exit_upper" size="0.015" pos="0.35 0 2" rgba="0.9 0.2 0.2 1"/>
      <site name="mb1_exit_lower" size="0.015" pos="0.35 0 0.75" rgba="0.9 0.2 0.2 1"/>
    </body>
    <body name="mb2" pos="1.1 0 0">
      <inertial pos="0 0 0.35" mass="150" diaginertia="12.25 12.25 12.25"/>
      <joint name="mb2_x" type="slide" ref="1.1" axis="1 0 0"/>
      <joint name="mb2_y" type="slide"/>
      <joint name="mb2_tilt" axis="0 -1 0"/>
      <geom name="mb2_chassis" size="0.35 0.1 0.345" pos="0 0 0.355" type="box" contype="0" conaffinity="0" group="1" rgba="0.35 0.45 0.6 1" mass="0"/>
      <geom name="mb2_mast" size="0.02 0.02 1" pos="-0.35 0 1" type="box" contype="0" conaffinity="0" group="1" rgba="0.35 0.45 0.6 1" mass="0"/>
      <geom name="mb2_foot0" size="0.01" pos="-0.35 0 0.01" conaffinity="0" condim="1" priority="1" friction="0 0 0" solref="0.004" solimp="0.99 0.999" rgba="0.15 0.15 0.15 1" mass="0"/>
      <geom name="mb2_foot1" size="0.01" pos="0.35 0 0.01" conaffinity="0" condim="1" priority="1" friction="0 0 0" solref="0.004" solimp="0.99 0.999" rgba="0.15 0.15 0.15 1" mass="0"/>
      <site name="mb2_exit_upper" size="0.015" pos="-0.35 0 2" rgba="0.9 0.2 0.2 1"/>
      <site name="mb2_exit_lower" size="0.015" pos="-0.35 0 0.75" rgba="0.9 0.2 0.2 1"/>
    </body>
    <body name="platform" pos="0.55 0 1.375">
      <inertial pos="0 0 0" mass="1" diaginertia="0.0108 0.0108 0.0108"/>
      <joint name="platform_x" type="slide" ref="0.55" axis="1 0 0"/>
      <joint name="platform_y" type="slide" ref="1.375"/>
      <joint name="platform_phi" axis="0 -1 0"/>
      <geom name="platform_plate" size="0.15 0.05 0.1" type="box" contype="0" conaffinity="0" group="1" rgba="0.85 0.55 0.2 1" mass="0"/>
      <site name="platform_lower_left" size="0.012" pos="-0.15 0 -0.1" rgba="0.9 0.2 0.2 1"/>
      <site name="platform_upper_left" size="0.012" pos="-0.15 0 0.1" rgba="0.9 0.2 0.2 1"/>
      <site name="platform_lower_right" size="0.012" pos="0.15 0 -0.1" rgba="0.9 0.2 0.2 1"/>
      <site name="platform_upper_right" size="0.012" pos="0.15 0 0.1" rgba="0.9 0.2 0.2 1"/>
      <camera name="platform_track" quat="0.707107 0.707107 0 0" pos="0 -1.5 0" mode="track"/>
    </body>
  </worldbody>

  <tendon>
    <spatial name="cable_c11" width="0.004" rgba="0.9 0.9 0.2 1" springlength="2.1587">
      <site site="mb1_exit_upper"/>
      <site site="platform_lower_left"/>
    </spatial>
    <spatial name="cable_c21" width="0.004" rgba="0.9 0.9 0.2 1" springlength="0.820061">
      <site site="mb1_exit_lower"/>
      <site site="platform_upper_left"/>
    </spatial>
    <spatial name="cable_c12" width="0.004" rgba="0.9 0.9 0.2 1" springlength="2.1587">
      <site site="mb2_exit_upper"/>
      <site site="platform_lower_right"/>
    </spatial>
    <spatial name="cable_c22" width="0.004" rgba="0.9 0.9 0.2 1" springlength="0.820061">
      <site site="mb2_exit_lower"/>
      <site site="platform_upper_right"/>
    </spatial>
  </tendon>

  <equality>
    <joint name="brake_mb1" joint1="mb1_x" polycoef="0 0 0 0 0" active="false" solref="0.004" solimp="0.99 0.999"/>
    <joint name="brake_mb2" joint1="mb2_x" polycoef="0 0 0 0 0" active="false" solref="0.004" solimp="0.99 0.999"/>
  </equality>

  <actuator>
    <general name="tension_c11" tendon="cable_c11" ctrlrange="0 45" ctrllimited="true" gear="-1"/>
    <general name="tension_c21" tendon="cable_c21" ctrlrange="0 45" ctrllimited="true" gear="-1"/>
    <general name="tension_c12" tendon="cable_c12" ctrlrange="0 45" ctrllimited="true" gear="-1"/>
    <general name="tension_c22" tendon="cable_c22" ctrlrange="0 45" ctrllimited="true" gear="-1"/>
    <general name="drive_mb1" joint="mb1_x" ctrlrange="-1.5 0" ctrllimited="true" biastype="affine" gainprm="592176" biasprm="0 -592176 -18849.6"/>
    <general name="drive_mb2" joint="mb2_x" ctrlrange="1.1 4" ctrllimited="true" biastype="affine" gainprm="592176" biasprm="0 -592176 -18849.6"/>
  </actuator>

  <keyframe>
    <key name="initial" ctrl="24.9583 20.0417 24.9583 20.0417 0 1.1"/>
  </keyframe>
</mujoco>
