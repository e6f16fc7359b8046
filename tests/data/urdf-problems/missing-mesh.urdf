<?xml version="1.0"?>
<!-- The test arm with a collision mesh that does not exist. A small test robot for motionuq's problem-file tests: a shoulder (about z) and an
     elbow (about y) carry two 0.5 m links; a continuous wrist, a fixed tool frame, and a
     side branch off the first link whose joint has no effort limit. Primitive collision
     shapes only (a cylinder, a box, a sphere), so the derived sphere cover is known. -->
<robot name="test_arm">
  <link name="base"/>
  <link name="upper">
    <inertial>
      <origin xyz="0 0 0.25"/>
      <mass value="2.0"/>
      <inertia ixx="0.04" ixy="0" ixz="0" iyy="0.04" iyz="0" izz="0.005"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.25"/>
      <geometry><cylinder radius="0.05" length="0.5"/></geometry>
    </collision>
  </link>
  <link name="fore">
    <inertial>
      <origin xyz="0 0 0.25"/>
      <mass value="1.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.002"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.25"/>
      <geometry><box size="0.08 0.08 0.5"/></geometry>
    </collision>
  </link>
  <link name="hand">
    <inertial>
      <mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
    <collision>
      <geometry><mesh filename="meshes/no-such-hand.stl"/></geometry>
    </collision>
  </link>
  <link name="tool"/>
  <link name="side">
    <inertial>
      <mass value="0.2"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="upper"/>
    <origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="40" velocity="2.0"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/>
    <child link="fore"/>
    <origin xyz="0 0 0.5"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="20" velocity="2.5"/>
  </joint>
  <joint name="wrist" type="continuous">
    <parent link="fore"/>
    <child link="hand"/>
    <origin xyz="0 0 0.5"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="hand"/>
    <child link="tool"/>
    <origin xyz="0 0 0.05"/>
  </joint>
  <joint name="side_joint" type="revolute">
    <parent link="upper"/>
    <child link="side"/>
    <origin xyz="0 0.1 0.2"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.0" upper="1.0" effort="0" velocity="1.0"/>
  </joint>
</robot>
