<!--
  mj-teleop test data: a user's follower (slave) arm for arms.model = "mjcf", one arm
  in a file of its own (tests/test_arms_mjcf.py; its leader is leader.xml).

  Three links in a vertical plane (z up), hinges about -y (positive angles raise a link
  toward +z; at 0 the arm points along +x), each link a uniform rod of the stated mass
  (I_yy = m l^2 / 12 about its centre), joint damping 0.05 N m s/rad:
    upper  0.25 m, 0.8 kg      fore  0.20 m, 0.5 kg      hand  0.15 m, 0.3 kg
  The hand ends in a 3 cm cube tool, a mesh (meshes/tool.obj) that is what touches a
  wall. Its actuators are position servos, as a robot's file often has: the testbed
  replaces each with a torque motor of the same name.
-->
<mujoco model="arm3_follower">
  <compiler angle="radian" autolimits="true" meshdir="meshes"/>
  <option timestep="0.002"/>

  <asset>
    <mesh name="tool" file="tool.obj"/>
  </asset>

  <default>
    <joint type="hinge" axis="0 -1 0" damping="0.05"/>
    <geom contype="0" conaffinity="0" type="capsule" size="0.02" rgba="0.85 0.40 0.15 1"/>
    <position kp="50"/>
  </default>

  <worldbody>
    <light name="follower_light" pos="0 -1.5 1.5" dir="0 1 -1" directional="true"/>
    <body name="base">
      <geom name="base_geom" type="cylinder" size="0.04 0.03" euler="1.5708 0 0"/>
      <body name="upper">
        <joint name="shoulder"/>
        <inertial pos="0.125 0 0" mass="0.8" diaginertia="0.0001 0.004167 0.004167"/>
        <geom name="upper_geom" fromto="0 0 0 0.25 0 0"/>
        <body name="fore" pos="0.25 0 0">
          <joint name="elbow"/>
          <inertial pos="0.1 0 0" mass="0.5" diaginertia="0.00005 0.001667 0.001667"/>
          <geom name="fore_geom" fromto="0 0 0 0.2 0 0"/>
          <body name="hand" pos="0.2 0 0">
            <joint name="wrist"/>
            <inertial pos="0.075 0 0" mass="0.3" diaginertia="0.00002 0.0005625 0.0005625"/>
            <geom name="hand_geom" fromto="0 0 0 0.15 0 0" size="0.015"/>
            <geom name="tool_geom" type="mesh" mesh="tool" pos="0.15 0 0"/>
            <site name="tip" pos="0.15 0 0" size="0.01"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="shoulder_servo" joint="shoulder"/>
    <position name="elbow_servo" joint="elbow"/>
    <position name="wrist_servo" joint="wrist"/>
  </actuator>
</mujoco>
