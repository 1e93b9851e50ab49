<!--
  The book-and-plank scene (the point-cloud MMT paper's Fig. 11): a 3-DOF Cartesian robot
  (a carriage on three slide joints carrying a tool sphere on a rod, with a 6-axis
  force/torque sensor and a ToF camera) above two objects on a table. SI units throughout
  [m, kg, s, N].

  Object 1, a hardcover book, lies flat on a hard base; object 2, a plank with a rougher top,
  slopes down away from the book and rests on foam blocks. The two tops meet at the book's
  far edge (x = book_x + book_length / 2), at the same height. Each object's contact
  stiffness, damping and friction are set by lagless.systems.pointcloud.world.build_book_plank_world
  from BookPlankParams (the values below are placeholders); the geometry below is the scene.

  Contacts: only the tool sphere collides, and only with the two tops (contype/conaffinity).
  The rod, carriage, bases and foam never make contacts. Ray casting (the ToF camera) sees
  every geom, the robot's own included. Each colliding geom has a body of its own: MuJoCo's
  ray casts cull a body's geoms by the bounding box of its colliding geoms, so a visual geom
  sharing a body with a colliding one is missed by rays that pass that box.
-->
<mujoco model="lagless_book_and_plank">
  <compiler angle="radian" autolimits="true"/>

  <!-- As in the wall scene: elliptic cone, hard friction rows, SI-calibrated soft normal row. -->
  <option timestep="0.001" gravity="0 0 -9.81" integrator="Euler" cone="elliptic"
          impratio="100" noslip_iterations="5" solver="Newton" iterations="50"
          tolerance="1e-10"/>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <default>
    <geom contype="0" conaffinity="0"/>
  </default>

  <worldbody>
    <light name="sun" pos="0.3 -0.5 1.5" dir="-0.2 0.3 -1" directional="true"/>
    <geom name="table" type="box" pos="0.1 0 -0.02" size="0.6 0.5 0.02" rgba="0.8 0.8 0.8 1"/>
    <!-- object 1: the book on its hard base (top face at z = 0.06) -->
    <geom name="book_base" type="box" pos="0 0 0.005" size="0.11 0.14 0.005" rgba="0.4 0.4 0.4 1"/>
    <body name="book_body">
      <!-- the book and the hard base under it, as one box: deep enough that no push goes through -->
      <geom name="book" type="box" pos="0 0 0.03" size="0.1 0.13 0.03" rgba="0.2 0.3 0.6 1"
            contype="0" conaffinity="1" priority="1" condim="3" friction="0.11 0.005 0.0001"/>
    </body>
    <!-- object 2: the plank on foam, placed by the builder (its top meets the book's far edge) -->
    <body name="plank_frame" pos="0.1 0 0.06" euler="0 0.1396 0">
      <geom name="plank" type="box" pos="0.1 0 -0.006" size="0.1 0.13 0.006" rgba="0.7 0.55 0.3 1"
            contype="0" conaffinity="1" priority="1" condim="3" friction="0.21 0.005 0.0001"/>
    </body>
    <geom name="foam_near" type="box" pos="0.23 0 0.025" size="0.02 0.12 0.025" rgba="0.9 0.9 0.5 1"/>
    <geom name="foam_far" type="box" pos="0.37 0 0.02" size="0.02 0.12 0.02" rgba="0.9 0.9 0.5 1"/>

    <!-- The Cartesian stage; its origin is the tool's home position. -->
    <body name="carriage" pos="0 0 0.15">
      <!-- armature: reflected inertia of each axis drive [kg]; damping: drive friction [N·s/m] -->
      <joint name="x" type="slide" axis="1 0 0" range="-0.25 0.45" damping="0.5" armature="0.01"/>
      <joint name="y" type="slide" axis="0 1 0" range="-0.2 0.2" damping="0.5" armature="0.01"/>
      <joint name="z" type="slide" axis="0 0 1" range="-0.12 0.2" damping="0.5" armature="0.01"/>
      <!-- The ToF camera's mount on the carriage, behind and above the tool; its pose is set
           by the camera model, the site only marks it. -->
      <site name="tof_mount" pos="-0.05 -0.15 0.25" size="0.01"/>
      <!-- the arm holding the camera runs above it, out of its view; the rod holds the tool -->
      <geom name="camera_arm" type="capsule" fromto="-0.05 -0.15 0.27 0 0 0.27" size="0.008" mass="0.0"
            rgba="0.3 0.3 0.3 1"/>
      <geom name="rod" type="capsule" fromto="0 0 0.27 0 0 0.03" size="0.006" mass="0.0"
            rgba="0.5 0.5 0.5 1"/>
      <!-- The tool, welded to the carriage (no joint), beyond the force/torque site. -->
      <body name="tool">
        <geom name="tool" type="sphere" size="0.01" mass="0.5" rgba="0.2 0.4 0.9 1"
              contype="1" conaffinity="0"/>
        <site name="ft_site" pos="0 0 0.02" size="0.002"/>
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
