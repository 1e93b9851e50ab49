<!--
  The air-bearing pod test-bed (the space-moving-objects paper, Fig. 4 and Sec. III-C.3 to
  III-C.5): a free-floating pod on air bearings on a level-ish floor, and a remote robot (a
  3-DOF Cartesian-stage stand-in for the PHANToM Premium 1.5A) carrying an end effector, the
  gecko gripper or a foam pad. SI units throughout [m, kg, s, N]; z is up, the floor is z = 0.

  lagless.systems.space.world.build_pod_world loads this file with mujoco.MjSpec and overwrites
  the values that PodWorldParams sets (pod size, mass and inertia, air-bearing drag, robot
  and effector masses, effector orientation, actuator force limits, contact parameters) and
  deletes the end effector that is not selected (with the latch, if the pad is chosen). The
  values below are placeholders that match the defaults; the rest (geometry heights, joint
  ranges, solver options) is the scene, documented here.

  The pod: a body on slide x, slide y and hinge z (the air bearings hold it in the horizontal
  plane: two translations and one rotation, Sec. III-C.3), so gravity never acts on its
  degrees of freedom; the floor tilt and the tether are forces applied by the builder's world
  each step. Its hull (the steel tube with acrylic catching plates, Sec. III-C.5) is a box.

  The robot: a carriage on three world-aligned slide joints (the PHANToM's workspace,
  381 x 267 x 191 mm, as joint ranges), carrying the end effector at the pod's mid height.
  The end effector's origin is the centre of its contact face; its outward normal is the
  effector body's local +x axis.

  Contacts: only the pod's hull and the end effector's contact geom collide, with each other
  (contype/conaffinity); every other geom is visual. Each colliding geom has a body of its
  own: MuJoCo's ray casts cull a body's geoms by the bounding box of its colliding geoms, so a
  visual geom sharing a body with a colliding one would be missed by rays that pass that box.
-->
<mujoco model="lagless_air_bearing_pod">
  <compiler angle="radian" autolimits="true"/>

  <!-- As in the wall scene: elliptic cone, hard friction rows, SI-calibrated soft normal row. -->
  <option timestep="0.001" gravity="0 0 -9.81" integrator="Euler" cone="elliptic"
          impratio="100" noslip_iterations="5" solver="Newton" iterations="50"
          tolerance="1e-10"/>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <default>
    <geom contype="0" conaffinity="0" mass="0"/>
  </default>

  <worldbody>
    <light name="sun" pos="0.3 -0.5 1.5" dir="-0.2 0.3 -1" directional="true"/>
    <!-- the waxed test-bed floor (visual only: the air bearings carry the pod) -->
    <geom name="floor" type="plane" pos="0 0.5 0" size="1.2 1.0 0.05" rgba="0.85 0.85 0.8 1"/>
    <!-- the ceiling camera's mount, looking straight down on the test-bed (Fig. 4) -->
    <site name="overhead_camera" pos="0 0.5 2.2" size="0.02"/>

    <!-- The pod; its origin is its centre of mass, at the hull's mid height. -->
    <body name="pod" pos="0 0.3 0.06">
      <joint name="pod_x" type="slide" axis="1 0 0" damping="0.005"/>
      <joint name="pod_y" type="slide" axis="0 1 0" damping="0.005"/>
      <joint name="pod_yaw" type="hinge" axis="0 0 1" damping="1e-05"/>
      <inertial pos="0 0 0" mass="1.3" diaginertia="0.0026 0.0026 0.0026"/>
      <!-- the wood base and the three air bearings under it -->
      <geom name="pod_base" type="box" pos="0 0 -0.045" size="0.052 0.052 0.004" rgba="0.7 0.55 0.35 1"/>
      <geom name="bearing_1" type="cylinder" pos="0.03 0 -0.054" size="0.015 0.004" rgba="0.3 0.3 0.3 1"/>
      <geom name="bearing_2" type="cylinder" pos="-0.015 0.026 -0.054" size="0.015 0.004"
            rgba="0.3 0.3 0.3 1"/>
      <geom name="bearing_3" type="cylinder" pos="-0.015 -0.026 -0.054" size="0.015 0.004"
            rgba="0.3 0.3 0.3 1"/>
      <!-- the reactIVision fiducial on top: a thin marker, its site at the centre of its face -->
      <geom name="fiducial_marker" type="box" pos="0 0 0.0505" size="0.025 0.025 0.0005" rgba="0.05 0.05 0.05 1"/>
      <site name="fiducial" pos="0 0 0.051" size="0.005"/>
      <!-- the hull: the steel tube with the acrylic catching plates on its sides -->
      <body name="pod_hull">
        <geom name="pod_hull" type="box" size="0.055 0.055 0.05" rgba="0.75 0.85 0.95 1"
              contype="1" conaffinity="0" condim="3"/>
      </body>
    </body>

    <!-- The Cartesian stage; its origin is the end effector's home position. -->
    <body name="carriage" pos="0 0 0.06">
      <joint name="x" type="slide" axis="1 0 0" range="-0.19 0.19"/>
      <joint name="y" type="slide" axis="0 1 0" range="-0.133 0.133"/>
      <joint name="z" type="slide" axis="0 0 1" range="-0.095 0.095"/>
      <!-- the PHANToM's apparent moving mass, lumped in the carriage -->
      <inertial pos="0 0 0" mass="0.075" diaginertia="1e-05 1e-05 1e-05"/>
      <!-- the arm that holds the end effector, from above (visual) -->
      <geom name="arm" type="capsule" fromto="0 0 0.3 0 0 0.035" size="0.006" rgba="0.5 0.5 0.5 1"/>
      <!-- The end effector mount, turned to face the pod; the force/torque site is on it. -->
      <body name="effector" euler="0 0 1.5707963267948966">
        <site name="ft_site" pos="-0.02 0 0" size="0.004"/>
        <geom name="mount" type="box" pos="-0.03 0 0" size="0.01 0.012 0.03" rgba="0.9 0.9 0.9 1"/>
        <!-- the gecko gripper: the collapsing truss (visual) and its flat face plate -->
        <geom name="truss" type="box" pos="-0.015 0 0" size="0.005 0.03 0.02" rgba="0.6 0.6 0.7 1"/>
        <body name="gripper">
          <inertial pos="-0.005 0 0" mass="0.1" diaginertia="1e-05 1e-05 1e-05"/>
          <geom name="gripper_plate" type="box" pos="-0.005 0 0" size="0.005 0.04 0.03"
                rgba="0.9 0.5 0.2 1" contype="0" conaffinity="1" priority="1" condim="3"
                friction="0.3 0.005 0.0001"/>
        </body>
        <!-- the foam pad, for pushing -->
        <body name="pad">
          <inertial pos="-0.005 0 0" mass="0.01" diaginertia="1e-06 1e-06 1e-06"/>
          <geom name="pad" type="box" pos="-0.005 0 0" size="0.005 0.03 0.025" rgba="0.9 0.85 0.3 1"
                contype="0" conaffinity="1" priority="1" condim="3" friction="0.6 0.005 0.0001"/>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- The gripper's latch: welds the pod to the gripper once a catch is detected (off at start). -->
  <equality>
    <weld name="latch" body1="gripper" body2="pod" active="false"/>
  </equality>

  <actuator>
    <motor name="motor_x" joint="x" gear="1" ctrllimited="true" ctrlrange="-8.5 8.5"
           forcelimited="true" forcerange="-8.5 8.5"/>
    <motor name="motor_y" joint="y" gear="1" ctrllimited="true" ctrlrange="-8.5 8.5"
           forcelimited="true" forcerange="-8.5 8.5"/>
    <motor name="motor_z" joint="z" gear="1" ctrllimited="true" ctrlrange="-8.5 8.5"
           forcelimited="true" forcerange="-8.5 8.5"/>
  </actuator>

  <sensor>
    <force name="ft_force" site="ft_site"/>
    <torque name="ft_torque" site="ft_site"/>
  </sensor>
</mujoco>
