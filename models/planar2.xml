<!--
  mj-teleop: a two-link planar master and slave (issue 19), in a vertical plane, so
  gravity loads both joints of each arm.

  Each arm: a shoulder and an elbow hinge about -y (positive angles raise the link
  toward +z; at 0 the link points along +x). Links are capsules with their mass and
  inertia stated (the capsules' own are not used):
    link 1: 0.30 m, 1.0 kg, centre of mass at 0.15 m, I_yy about it 0.0075 kg m^2
    link 2: 0.25 m, 0.6 kg, centre of mass at 0.125 m, I_yy about it 0.003125 kg m^2
  (a uniform rod, m l^2 / 12), and joint damping 0.05 N m s/rad on every joint.
  Motors are pure torque motors (gear 1, no bias): ctrl is the joint torque.

  The wall faces the slave: a plate whose normal is -x, on a slide joint along x
  with a spring of 2000 N/m and a damper of 20 N s/m at the contact (the plate's
  own mass 0.05 kg). Only the slave's second link and the plate collide (one
  explicit pair, frictionless), so qfrc_constraint on the slave's joints is the
  wall's contact torque J^T f and nothing else. No joint limits.

  For gravity to act in the arms' plane the model is written with z up; a
  horizontal variant sets gravity to 0 (`MjSpec`, `spec.option.gravity`).
-->
<mujoco model="mj_teleop_planar2">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>

  <default>
    <joint type="hinge" axis="0 -1 0" damping="0.05"/>
    <geom contype="0" conaffinity="0" type="capsule" size="0.02"/>
    <motor gear="1" ctrllimited="false"/>
  </default>

  <worldbody>
    <light name="key_light" pos="0 -1.5 1.5" dir="0 1 -1" directional="true"/>

    <body name="master_base" pos="-0.8 0 0">
      <body name="master_link1">
        <joint name="master_shoulder"/>
        <inertial pos="0.15 0 0" mass="1.0" diaginertia="0.0001 0.0075 0.0075"/>
        <geom name="master_link1_geom" fromto="0 0 0 0.3 0 0" rgba="0.20 0.45 0.80 1"/>
        <body name="master_link2" pos="0.3 0 0">
          <joint name="master_elbow"/>
          <inertial pos="0.125 0 0" mass="0.6" diaginertia="0.00005 0.003125 0.003125"/>
          <geom name="master_link2_geom" fromto="0 0 0 0.25 0 0" rgba="0.20 0.45 0.80 1"/>
          <site name="master_tip" pos="0.25 0 0" size="0.01"/>
        </body>
      </body>
    </body>

    <body name="slave_base" pos="0 0 0">
      <body name="slave_link1">
        <joint name="slave_shoulder"/>
        <inertial pos="0.15 0 0" mass="1.0" diaginertia="0.0001 0.0075 0.0075"/>
        <geom name="slave_link1_geom" fromto="0 0 0 0.3 0 0" rgba="0.85 0.40 0.15 1"/>
        <body name="slave_link2" pos="0.3 0 0">
          <joint name="slave_elbow"/>
          <inertial pos="0.125 0 0" mass="0.6" diaginertia="0.00005 0.003125 0.003125"/>
          <geom name="slave_link2_geom" fromto="0 0 0 0.25 0 0" rgba="0.85 0.40 0.15 1"/>
          <site name="slave_tip" pos="0.25 0 0" size="0.01"/>
        </body>
      </body>
    </body>

    <body name="wall" pos="0.47 0 0.1">
      <joint name="wall_slide" type="slide" axis="1 0 0" stiffness="2000" damping="20"/>
      <inertial pos="0 0 0" mass="0.05" diaginertia="1e-4 1e-4 1e-4"/>
      <geom name="wall_plate" type="box" size="0.01 0.1 0.3" rgba="0.45 0.70 0.45 1"/>
    </body>
  </worldbody>

  <contact>
    <pair name="slave_wall" geom1="slave_link2_geom" geom2="wall_plate" condim="1"/>
  </contact>

  <actuator>
    <motor name="master_shoulder_motor" joint="master_shoulder"/>
    <motor name="master_elbow_motor" joint="master_elbow"/>
    <motor name="slave_shoulder_motor" joint="slave_shoulder"/>
    <motor name="slave_elbow_motor" joint="slave_elbow"/>
  </actuator>
</mujoco>
