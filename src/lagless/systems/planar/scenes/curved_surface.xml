<!--
  The curved-surface scene: a planar 2-DOF arm (standing in for the PR2 arm of Willaert et
  al., 2012) holding a stick whose point-like tip touches a rigid vertical cylinder. SI units
  throughout [m, kg, s, N, rad].

  Everything moves in the horizontal plane z = 0.1 (the working height): the arm's joints all
  turn about world z, so gravity (-z) only loads the joints' constraints.

  lagless.systems.planar.world.build_curved_world loads this file with mujoco.MjSpec and overwrites
  what CurvedSurfaceParams sets (timestep, surface pose, radius, friction and contact
  parameters, backlash, joint stiffness and damping, torque limits); the values below are
  placeholders matching the defaults. The rest (masses, link geometry, armature, viscous
  joint friction, solver options) is part of the scene and documented here.

  The kinematic chain, base to tip, every joint a hinge about z at its body origin:
    shoulder        actuated (torque motor, encoder)          on body shoulder_rotor
    shoulder_play   passive backlash: free in [-gap, gap]     on body shoulder_gear
    shoulder_flex   passive spring (drive and link compliance) on body upper_arm
    elbow           actuated (torque motor, encoder)          on body elbow_rotor, 0.35 m out
    elbow_flex      passive spring                            on body forearm
  The forearm body's x axis points from the elbow to the tip, 0.30 m out, so the nominal
  rigid kinematics is a two-link arm of 0.35 m and 0.30 m. Its geometry is a 0.198 m forearm
  and a 0.12 m stick held in the gripper at 40 deg to it (25 deg to the elbow-tip line), so
  that the stick meets the surface well inside its tangent over the whole arc.

  Contacts: only the tip sphere collides, and only with the surface (contype/conaffinity);
  the links, the table and the base never make contacts. Ray casting (the stereo camera)
  sees every geom.
-->
<mujoco model="lagless_curved_surface">
  <compiler angle="radian" autolimits="true"/>

  <!--
    elliptic cone with impratio and a no-slip pass, as in the wall scene: hard friction
    (no creep of a tip held below the friction limit), SI-calibrated soft normal row.
  -->
  <option timestep="0.001" gravity="0 0 -9.81" integrator="Euler" cone="elliptic"
          impratio="100" noslip_iterations="5" solver="Newton" iterations="50"
          tolerance="1e-10"/>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <default>
    <geom contype="0" conaffinity="0"/>
    <joint type="hinge" axis="0 0 1"/>
  </default>

  <worldbody>
    <light name="sun" pos="0.3 -0.5 1.5" dir="-0.2 0.3 -1" directional="true"/>
    <!-- the table the object stands on: top face at z = 0 -->
    <geom name="table" type="box" pos="0.5 0 -0.02" size="0.9 0.9 0.02" rgba="0.8 0.8 0.8 1"/>
    <!-- the shoulder housing, fixed to the world -->
    <geom name="base" type="cylinder" pos="0 0 0.1" size="0.05 0.04" rgba="0.3 0.3 0.3 1"/>
    <!-- the rigid curved surface: a vertical cylinder on the table, axis through (x, y) -->
    <!-- in a body of its own: MuJoCo's ray casts cull a body's geoms by the bounding box of
         its colliding geoms, which would hide the table from the camera -->
    <body name="surface_body">
      <geom name="surface" type="cylinder" pos="0.64 0 0.1" size="0.12 0.1" rgba="0.6 0.5 0.4 1"
            contype="0" conaffinity="1" priority="1" condim="3" friction="0.3 0.005 0.0001"
            solref="-42497.5 -106.24" solimp="0.1 0.1 0.001 0.5 2"/>
    </body>

    <body name="shoulder_rotor" pos="0 0 0.1">
      <!-- armature: reflected rotor inertia [kg m^2]; damping: viscous drive friction [N m s/rad] -->
      <joint name="shoulder" range="-2 2" damping="0.5" armature="0.02"/>
      <inertial pos="0 0 0" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>
      <body name="shoulder_gear">
        <!-- the gear's output between its backlash stops: light damping, no stiffness -->
        <joint name="shoulder_play" range="-0.0087 0.0087" damping="0.05" armature="0.002"
               solreflimit="0.005 1"/>
        <inertial pos="0 0 0" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>
        <body name="upper_arm">
          <joint name="shoulder_flex" stiffness="80" damping="2" armature="0.001"/>
          <geom name="upper_arm" type="capsule" fromto="0 0 0 0.35 0 0" size="0.025" mass="1.2"
                rgba="0.85 0.85 0.9 1"/>
          <body name="elbow_rotor" pos="0.35 0 0">
            <joint name="elbow" range="-2.6 0" damping="0.3" armature="0.01"/>
            <inertial pos="0 0 0" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>
            <body name="forearm">
              <joint name="elbow_flex" stiffness="12" damping="0.5" armature="0.001"/>
              <geom name="forearm" type="capsule" fromto="0 0 0 0.19124 -0.05071 0" size="0.02"
                    mass="0.8" rgba="0.85 0.85 0.9 1"/>
              <geom name="stick" type="capsule" fromto="0.19124 -0.05071 0 0.3 0 0" size="0.0025"
                    mass="0.02" rgba="0.9 0.7 0.2 1"/>
              <body name="tip" pos="0.3 0 0">
                <geom name="tip" type="sphere" size="0.003" mass="0.005" contype="1"
                      conaffinity="0" rgba="0.9 0.2 0.2 1"/>
                <site name="tip" size="0.002"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="shoulder" joint="shoulder" gear="1" ctrllimited="true" ctrlrange="-20 20"
           forcelimited="true" forcerange="-20 20"/>
    <motor name="elbow" joint="elbow" gear="1" ctrllimited="true" ctrlrange="-10 10"
           forcelimited="true" forcerange="-10 10"/>
  </actuator>

  <sensor>
    <force name="tip_force" site="tip"/>
    <torque name="tip_torque" site="tip"/>
  </sensor>
</mujoco>
