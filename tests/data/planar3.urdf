<?xml version="1.0"?>
<!-- 3-link planar arm, all joints about z; link 3 is "continuous" (one angle in smic). -->
<robot name="planar3">
  <link name="base">
    <inertial>
      <origin xyz="0 0 0.05"/>
      <mass value="2.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.03"/>
    </inertial>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.25 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.031"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.2 0.01 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0008" ixy="0.0001" ixz="0" iyy="0.014" iyz="0" izz="0.0145"/>
    </inertial>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="0.15 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.0042"/>
    </inertial>
  </link>
  <joint name="theta1" type="revolute">
    <origin xyz="0 0 0.1"/>
    <parent link="base"/><child link="link1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
  <joint name="theta2" type="revolute">
    <origin xyz="0.5 0 0"/>
    <parent link="link1"/><child link="link2"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
  <joint name="theta3" type="continuous">
    <origin xyz="0.4 0 0"/>
    <parent link="link2"/><child link="link3"/>
    <axis xyz="0 0 1"/>
  </joint>
</robot>
