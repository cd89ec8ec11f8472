<?xml version="1.0"?>
<!-- 4-DOF spatial arm: mixed axes (z, -y, the non-principal 0 0.6 0.8, x), rotated joint
     origins, inertial origins with rpy, a massless link, and a chain of two fixed joints to an
     offset tool link. -->
<robot name="spatial4">
  <link name="base_link">
    <inertial>
      <origin xyz="0.01 0 0.04" rpy="0 0 0.3"/>
      <mass value="3.0"/>
      <inertia ixx="0.03" ixy="0.001" ixz="0" iyy="0.035" iyz="0" izz="0.04"/>
    </inertial>
  </link>
  <link name="shoulder">
    <inertial>
      <origin xyz="0 0.02 0.05" rpy="0.1 -0.2 0.3"/>
      <mass value="1.2"/>
      <inertia ixx="0.004" ixy="0.0002" ixz="-0.0001" iyy="0.005" iyz="0.0003" izz="0.003"/>
    </inertial>
  </link>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.15 0 0.01" rpy="0.5 0.2 -0.4"/>
      <mass value="1.8"/>
      <inertia ixx="0.002" ixy="0" ixz="0.0001" iyy="0.015" iyz="0" izz="0.016"/>
    </inertial>
  </link>
  <link name="forearm">
    <inertial>
      <origin xyz="0.12 -0.01 0.02" rpy="-0.3 0.4 0.1"/>
      <mass value="0.9"/>
      <inertia ixx="0.001" ixy="0.0001" ixz="0" iyy="0.008" iyz="-0.0002" izz="0.0085"/>
    </inertial>
  </link>
  <link name="wrist">
    <inertial>
      <origin xyz="0.02 0 0" rpy="0.2 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0004" iyz="0" izz="0.0005"/>
    </inertial>
  </link>
  <link name="flange"/>
  <link name="tool">
    <inertial>
      <origin xyz="0 0 0.03" rpy="0 0.3 0"/>
      <mass value="0.25"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.00012" iyz="0" izz="0.00008"/>
    </inertial>
  </link>
  <joint name="j1" type="revolute">
    <origin xyz="0 0 0.12" rpy="0 0 0.2"/>
    <parent link="base_link"/><child link="shoulder"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
  <joint name="j2" type="revolute">
    <origin xyz="0 0.03 0.1" rpy="0.3 0 0"/>
    <parent link="shoulder"/><child link="upper_arm"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
  <joint name="j3" type="revolute">
    <origin xyz="0.3 0 0.02" rpy="0.1 0.2 -0.1"/>
    <parent link="upper_arm"/><child link="forearm"/>
    <axis xyz="0 0.6 0.8"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
  <joint name="j4" type="revolute">
    <origin xyz="0.25 0.01 0" rpy="0 -0.2 0"/>
    <parent link="forearm"/><child link="wrist"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
  <joint name="wrist_flange" type="fixed">
    <origin xyz="0.05 0 0" rpy="0 0.5 0.2"/>
    <parent link="wrist"/><child link="flange"/>
  </joint>
  <joint name="flange_tool" type="fixed">
    <origin xyz="0 0.01 0.04" rpy="0.3 0 -0.4"/>
    <parent link="flange"/><child link="tool"/>
  </joint>
</robot>
