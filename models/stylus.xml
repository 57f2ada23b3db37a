<!--
  mj-teleop: a desktop haptic stylus (leader), in the layout of the common
  3-actuated-joint devices: a base turret yawing about world z, then a shoulder
  pitch and an elbow pitch, the two arm links lying in the turret's vertical plane.
  The passive 3-axis gimbal (the pen) is LEFT OUT: the tool point, site
  "stylus_tip", is the end of the second link. Written with z up, gravity 0 0 -9.81.

  Joints (angles in radians; at q = 0 both links point along the turret's +x):
    stylus_yaw      hinge about z  (turret on the fixed base, stylus_base at the origin)
    stylus_shoulder hinge about -y (positive raises link 1 toward +z), at the turret's
                    top, 0.05 m above the base
    stylus_elbow    hinge about -y (positive raises link 2 toward +z), at link 1's end
  Each joint: damping 0.002 N m s/rad, armature 1e-4 kg m^2 (the reflected inertia of
  the motor rotor seen through the cable capstan reduction). No joint limits.

  Masses and inertias are stated (the capsules' own are not used):
    stylus_turret: 0.1 kg, centre of mass 0.025 m above the base (on the yaw axis),
                   diagonal inertia about it (Ixx, Iyy, Izz) = (1e-4, 1e-4, 1e-4) kg m^2
    stylus_link1:  0.13 m, 0.05 kg (light aluminium), centre of mass at 0.065 m,
                   I about it: 1e-6 about its own axis (x), m l^2/12 = 7.0417e-5 kg m^2
                   about each of the two perpendicular axes (y, z)
    stylus_link2:  0.13 m, 0.04 kg, centre of mass at 0.065 m,
                   I about it: 1e-6 about its own axis (x), m l^2/12 = 5.6333e-5 kg m^2
                   about y and z

  Motors are pure torque motors (gear 1, no bias, no ctrl limit), one per joint,
  named <joint>_motor: ctrl is the joint torque. All geoms have contype=0
  conaffinity=0: the leader never touches anything.

  Tip at q = (0, 0.4, -0.8) (yaw, shoulder, elbow), MuJoCo mj_forward:
    stylus_tip = (0.2395, 0.0000, 0.0500)
-->
<mujoco model="mj_teleop_stylus">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" gravity="0 0 -9.81"/>

  <default>
    <joint type="hinge" damping="0.002" armature="1e-4"/>
    <geom contype="0" conaffinity="0" type="capsule" size="0.006"/>
    <motor gear="1" ctrllimited="false"/>
  </default>

  <worldbody>
    <light name="key_light" pos="0 -0.6 0.6" dir="0 1 -1" directional="true"/>

    <body name="stylus_base" pos="0 0 0">
      <geom name="stylus_base_geom" type="cylinder" size="0.05 0.005" pos="0 0 -0.005" mass="0"
            rgba="0.25 0.25 0.28 1"/>
      <body name="stylus_turret">
        <joint name="stylus_yaw" axis="0 0 1"/>
        <inertial pos="0 0 0.025" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>
        <geom name="stylus_turret_geom" type="cylinder" size="0.02 0.025" pos="0 0 0.025"
              rgba="0.35 0.35 0.40 1"/>
        <body name="stylus_link1" pos="0 0 0.05">
          <joint name="stylus_shoulder" axis="0 -1 0"/>
          <inertial pos="0.065 0 0" mass="0.05" diaginertia="1e-6 7.0416667e-5 7.0416667e-5"/>
          <geom name="stylus_link1_geom" fromto="0 0 0 0.13 0 0" rgba="0.75 0.75 0.80 1"/>
          <body name="stylus_link2" pos="0.13 0 0">
            <joint name="stylus_elbow" axis="0 -1 0"/>
            <inertial pos="0.065 0 0" mass="0.04" diaginertia="1e-6 5.6333333e-5 5.6333333e-5"/>
            <geom name="stylus_link2_geom" fromto="0 0 0 0.13 0 0" rgba="0.75 0.75 0.80 1"/>
            <site name="stylus_tip" pos="0.13 0 0" size="0.005"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="stylus_yaw_motor" joint="stylus_yaw"/>
    <motor name="stylus_shoulder_motor" joint="stylus_shoulder"/>
    <motor name="stylus_elbow_motor" joint="stylus_elbow"/>
  </actuator>
</mujoco>
