<!--
  mj-teleop test data: a user's leader (master) arm for arms.model = "mjcf", one arm in
  a file of its own (tests/test_arms_mjcf.py; its follower is follower.xml).

  The follower's kinematics (three links of 0.25, 0.20 and 0.15 m in a vertical plane,
  hinges about -y) with lighter links, as a haptic leader is lighter than the robot it
  drives: uniform rods of 0.4, 0.25 and 0.15 kg, joint damping 0.02 N m s/rad. Only its
  shoulder has a motor: the testbed adds one on each joint it pairs that has none.
-->
<mujoco model="arm3_leader">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <joint type="hinge" axis="0 -1 0" damping="0.02"/>
    <geom contype="0" conaffinity="0" type="capsule" size="0.015" rgba="0.20 0.45 0.80 1"/>
  </default>

  <worldbody>
    <body name="base">
      <geom name="base_geom" type="cylinder" size="0.03 0.02" euler="1.5708 0 0"/>
      <body name="upper">
        <joint name="shoulder"/>
        <inertial pos="0.125 0 0" mass="0.4" diaginertia="0.00005 0.002083 0.002083"/>
        <geom name="upper_geom" fromto="0 0 0 0.25 0 0"/>
        <body name="fore" pos="0.25 0 0">
          <joint name="elbow"/>
          <inertial pos="0.1 0 0" mass="0.25" diaginertia="0.00003 0.000833 0.000833"/>
          <geom name="fore_geom" fromto="0 0 0 0.2 0 0"/>
          <body name="hand" pos="0.2 0 0">
            <joint name="wrist"/>
            <inertial pos="0.075 0 0" mass="0.15" diaginertia="0.00001 0.000281 0.000281"/>
            <geom name="hand_geom" fromto="0 0 0 0.15 0 0"/>
            <site name="tip" pos="0.15 0 0" size="0.01"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="shoulder_motor" joint="shoulder" gear="1"/>
  </actuator>
</mujoco>
