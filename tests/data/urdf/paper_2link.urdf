<?xml version="1.0"?>
<!-- The paper's 2-link planar arm (configs/paper/deterministic.yaml) as a URDF, for
     tests/test_planar_as_urdf.py: two links of length 1 m and mass 1 kg, each a uniform
     rod (centre of mass at 0.5 m, inertia m l^2 / 12 = 1/12 kg m^2 about it); the 1 kg
     payload is not part of the file (the problem's system.payload, at the frame "tip").

     The arm is drawn in the planar kind's own coordinates (links along x, joint axes z,
     angles from +x towards +y, relative) in the frame "plane", which a fixed joint turns
     by +90 degrees about x into the vertical x-z plane of the world (z up): planar x is
     world x, planar y is world z, the joint axes are world -y. With gravity (0, 0, -g)
     that is the planar kind's gravity along -y.

     Each rod's inertia in its link frame: izz (about the joint axis) and iyy (the other
     transverse axis) are 1/12; ixx (about the rod's own axis) is 1e-6, a thin rod's,
     which planar motion never excites (every angular velocity is along z).

     Limits: wide enough never to bind on the paper's task (|q| <= 2 pi, 100 rad/s); the
     effort limit is the paper's torque bound, 10 N m. -->
<robot name="paper_2link">
  <link name="base"/>
  <link name="plane"/>
  <joint name="vertical_plane" type="fixed">
    <parent link="base"/>
    <child link="plane"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="0.08333333333333333" iyz="0"
               izz="0.08333333333333333"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="plane"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="10" velocity="100"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="0.08333333333333333" iyz="0"
               izz="0.08333333333333333"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="10" velocity="100"/>
  </joint>
  <link name="tip"/>
  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
  </joint>
</robot>
