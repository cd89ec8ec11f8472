<?xml version="1.0"?>
<!-- Prismatic joints (one along x, one along the non-principal 0.6 0 -0.8), a revolute
     joint with a non-unit axis (normalised), and a branch: two chains from the carriage,
     the side one behind a fixed joint straight from the root link. -->
<robot name="gantry">
  <link name="frame">
    <inertial>
      <mass value="5.0"/>
      <inertia ixx="0.2" ixy="0" ixz="0" iyy="0.3" iyz="0" izz="0.4"/>
    </inertial>
  </link>
  <link name="carriage">
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0.5"/>
      <mass value="2.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.012" iyz="0" izz="0.015"/>
    </inertial>
  </link>
  <link name="slider">
    <inertial>
      <origin xyz="0 0.01 -0.1" rpy="0.2 0.1 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.005" ixy="0.0001" ixz="0" iyy="0.005" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <link name="arm">
    <inertial>
      <origin xyz="0.1 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/>
    </inertial>
  </link>
  <link name="side_mount">
    <inertial>
      <mass value="0.3"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/>
    </inertial>
  </link>
  <link name="side_arm">
    <inertial>
      <origin xyz="0 0.05 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.00005" iyz="0" izz="0.0001"/>
    </inertial>
  </link>
  <joint name="x_carriage" type="prismatic">
    <origin xyz="0 0 0.5"/>
    <parent link="frame"/><child link="carriage"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="100" velocity="1"/>
  </joint>
  <joint name="s_slide" type="prismatic">
    <origin xyz="0.05 0 -0.05" rpy="0 0 0.3"/>
    <parent link="carriage"/><child link="slider"/>
    <axis xyz="0.6 0 -0.8"/>
    <limit lower="-0.5" upper="0.5" effort="100" velocity="1"/>
  </joint>
  <joint name="r_arm" type="revolute">
    <origin xyz="0 0 -0.2" rpy="0.1 0 0"/>
    <parent link="slider"/><child link="arm"/>
    <axis xyz="0 2 1"/>
    <limit lower="-3" upper="3" effort="20" velocity="3"/>
  </joint>
  <joint name="frame_side" type="fixed">
    <origin xyz="0.2 0.1 0.3" rpy="0.2 0 0"/>
    <parent link="frame"/><child link="side_mount"/>
  </joint>
  <joint name="r_side" type="revolute">
    <origin xyz="0 0 0.05"/>
    <parent link="side_mount"/><child link="side_arm"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3" upper="3" effort="20" velocity="3"/>
  </joint>
</robot>
