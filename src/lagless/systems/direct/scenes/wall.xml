<!--
  The wall scene: a 3-DOF Cartesian robot (a carriage on three slide joints carrying a tool
  sphere) in front of a rigid wall. SI units throughout [m, kg, s, N].

  lagless.systems.direct.world.build_wall_world loads this file with mujoco.MjSpec and overwrites the
  values that WallParams sets (timestep, wall pose, wall contact parameters and friction,
  tool radius and mass, actuator limits); the values below are placeholders that match the
  WallParams defaults. The values it does not touch (joint range, damping and armature,
  friction-cone options) are part of the scene and documented here.

  The carriage has no mass of its own: the whole moving mass sits in the tool sphere, which
  all three slide joints carry and which lies beyond the force/torque site, so the sensor
  sees the tool's weight (removed by taring).
-->
<mujoco model="lagless_wall">
  <compiler angle="radian" autolimits="true"/>

  <!--
    elliptic cone: friction force bounded by a circle of radius friction * normal force.
    impratio: the friction rows are 100 times less regularised than the normal row, so that
    friction is hard (no slow creep) while the normal row stays a soft, SI-calibrated spring.
    noslip_iterations: a post-pass on the friction rows only (normal forces unchanged) that
    removes the residual creep of a tool held against the wall below the friction limit.
  -->
  <option timestep="0.001" gravity="0 0 -9.81" integrator="Euler" cone="elliptic"
          impratio="100" noslip_iterations="5" solver="Newton" iterations="50"
          tolerance="1e-10"/>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <worldbody>
    <light name="sun" pos="0.3 -0.5 1.5" dir="-0.2 0.3 -1" directional="true"/>
    <geom name="floor" type="plane" size="1 1 0.05" rgba="0.8 0.8 0.8 1"/>

    <!-- Face (the -x side) at x = home_x + wall_distance; spans y in [-0.3, 0.3], z in [0, 0.6]. -->
    <geom name="wall" type="box" pos="0.07 0 0.3" size="0.02 0.3 0.3" rgba="0.6 0.5 0.4 1"
          priority="1" condim="3" friction="0.3 0.005 0.0001"
          solref="-5294.1 -8.8235" solimp="0.1 0.1 0.001 0.5 2"/>

    <!-- The Cartesian stage; its origin is the tool's home position. -->
    <body name="carriage" pos="0 0 0.3">
      <!-- armature: reflected inertia of each axis drive [kg]; damping: drive friction [N·s/m] -->
      <joint name="x" type="slide" axis="1 0 0" range="-0.15 0.15" damping="0.5" armature="0.01"/>
      <joint name="y" type="slide" axis="0 1 0" range="-0.15 0.15" damping="0.5" armature="0.01"/>
      <joint name="z" type="slide" axis="0 0 1" range="-0.15 0.15" damping="0.5" armature="0.01"/>
      <!-- The tool, welded to the carriage (no joint). -->
      <body name="tool">
        <geom name="tool" type="sphere" size="0.01" mass="0.5" rgba="0.2 0.4 0.9 1"/>
        <site name="ft_site" size="0.002"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="motor_x" joint="x" gear="1" ctrllimited="true" ctrlrange="-20 20"
           forcelimited="true" forcerange="-20 20"/>
    <motor name="motor_y" joint="y" gear="1" ctrllimited="true" ctrlrange="-20 20"
           forcelimited="true" forcerange="-20 20"/>
    <motor name="motor_z" joint="z" gear="1" ctrllimited="true" ctrlrange="-20 20"
           forcelimited="true" forcerange="-20 20"/>
  </actuator>

  <sensor>
    <force name="ft_force" site="ft_site"/>
    <torque name="ft_torque" site="ft_site"/>
  </sensor>
</mujoco>
