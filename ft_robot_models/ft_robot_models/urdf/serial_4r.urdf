<?xml version="1.0"?>
<robot name="serial_4r">
  <link name="base_link"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="0.6000000000000001"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="0.050001000000000004" iyz="0" izz="0.05"/>
    </inertial>
  </link>
  <joint name="phi1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0 0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1e6" velocity="1e6"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="0.36"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="0.030001" iyz="0" izz="0.03"/>
    </inertial>
  </link>
  <joint name="phi2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1e6" velocity="1e6"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="0.24"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="0.020001" iyz="0" izz="0.02"/>
    </inertial>
  </link>
  <joint name="phi3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1e6" velocity="1e6"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="0.8999999999999999"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="0.075001" iyz="0" izz="0.075"/>
    </inertial>
  </link>
  <joint name="phi4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000.0" upper="1000.0" effort="1e6" velocity="1e6"/>
  </joint>
  <link name="tool0"/>
  <joint name="tool0_joint" type="fixed">
    <parent link="link4"/>
    <child link="tool0"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
