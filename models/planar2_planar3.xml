<!--
  mj-teleop: a two-link planar master and a redundant three-link planar slave, both
  in the vertical x-z plane, so gravity loads every joint of each arm.

  Every joint is a hinge about -y (positive angles raise the link toward +z; at 0 the
  link points along +x). Links are capsules with their mass and inertia stated (the
  capsules' own are not used); each link is a uniform rod, centre of mass at
  mid-length, I_yy about it m l^2 / 12, and joint damping 0.05 N m s/rad on every
  joint. Motors are pure torque motors (gear 1, no bias, no ctrl limit): ctrl is the
  joint torque, one motor per joint, named <joint>_motor.

  Master (base "master_base" at x = -0.8), identical to planar2.xml's master:
    master_link1: 0.30 m, 1.0 kg, centre of mass at 0.15 m,  I_yy about it 0.0075 kg m^2
    master_link2: 0.25 m, 0.6 kg, centre of mass at 0.125 m, I_yy about it 0.003125 kg m^2
    joints master_shoulder, master_elbow; site master_tip at the end of link 2.

  Slave (base "slave_base" at the origin), redundant (3 joints for a 2-D task):
    slave_link1: 0.25 m, 0.8 kg, centre of mass at 0.125 m, I_yy about it 0.0041667 kg m^2
    slave_link2: 0.20 m, 0.5 kg, centre of mass at 0.10 m,  I_yy about it 0.0016667 kg m^2
    slave_link3: 0.15 m, 0.3 kg, centre of mass at 0.075 m, I_yy about it 0.0005625 kg m^2
    joints slave_shoulder, slave_elbow, slave_wrist; site slave_tip at the end of link 3.
  (I_zz equals I_yy; the small I_xx about each link's own axis does not act in the
  plane.)

  Start poses and the tips' world positions there (MuJoCo, mj_forward):
    master q = (0.6, 0.6)        -> master_tip = (-0.4618, 0.0000, 0.4024)
    slave  q = (0.5, 0.7, 0.5)   -> slave_tip  = ( 0.2725, 0.0000, 0.4550)

  No joint limits and no wall here: every geom has contype=0 conaffinity=0, and the
  testbed adds the plate and sets the slave's collision bits itself.
-->
<mujoco model="mj_teleop_planar2_planar3">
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
        <inertial pos="0.125 0 0" mass="0.8" diaginertia="0.00008 0.0041666667 0.0041666667"/>
        <geom name="slave_link1_geom" fromto="0 0 0 0.25 0 0" rgba="0.85 0.40 0.15 1"/>
        <body name="slave_link2" pos="0.25 0 0">
          <joint name="slave_elbow"/>
          <inertial pos="0.1 0 0" mass="0.5" diaginertia="0.00005 0.0016666667 0.0016666667"/>
          <geom name="slave_link2_geom" fromto="0 0 0 0.2 0 0" rgba="0.85 0.40 0.15 1"/>
          <body name="slave_link3" pos="0.2 0 0">
            <joint name="slave_wrist"/>
            <inertial pos="0.075 0 0" mass="0.3" diaginertia="0.00003 0.0005625 0.0005625"/>
            <geom name="slave_link3_geom" fromto="0 0 0 0.15 0 0" rgba="0.85 0.40 0.15 1"/>
            <site name="slave_tip" pos="0.15 0 0" size="0.01"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="master_shoulder_motor" joint="master_shoulder"/>
    <motor name="master_elbow_motor" joint="master_elbow"/>
    <motor name="slave_shoulder_motor" joint="slave_shoulder"/>
    <motor name="slave_elbow_motor" joint="slave_elbow"/>
    <motor name="slave_wrist_motor" joint="slave_wrist"/>
  </actuator>
</mujoco>
