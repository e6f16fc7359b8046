<?xml version="1.0"?>
<!-- A two-link arm moving in the vertical x-z plane (gravity along -z), written as a URDF
     to compare Pinocchio with motionuq's planar closed form (tests/test_urdf_dynamics.py).
     Both joints turn about -y, so a positive angle turns the +x axis towards +z: the
     planar convention (angles from the horizontal, counterclockwise) with planar y = z.
     Link i: length l, mass m, centre of mass at distance com along the link, inertia I
     about its centre of mass around the joint axis (iyy); ixx, izz make it a valid body.
       upper: l = 0.8, m = 2.0, com = 0.35, I = 0.09
       fore:  l = 0.6, m = 1.5, com = 0.25, I = 0.05 -->
<robot name="planar_2link">
  <link name="base"/>
  <link name="upper">
    <inertial>
      <origin xyz="0.35 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.09" iyz="0" izz="0.09"/>
    </inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="upper"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.0" upper="3.0" effort="40" velocity="4"/>
  </joint>
  <link name="fore">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.005" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/>
    </inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper"/>
    <child link="fore"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.5" upper="2.5" effort="20" velocity="6"/>
  </joint>
  <link name="tip"/>
  <joint name="tip_joint" type="fixed">
    <parent link="fore"/>
    <child link="tip"/>
    <origin xyz="0.6 0 0" rpy="0 0 0"/>
  </joint>
</robot>
