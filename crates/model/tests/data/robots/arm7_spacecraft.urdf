<?xml version="1.0"?>
<!-- A 7-joint arm (lengths and masses after a common 7-DOF lightweight arm) on a
     500 kg spacecraft bus, mounted on the bus's +x face; a fixed tool frame and a fixed
     camera on the bus. -->
<robot name="arm7_spacecraft">
  <link name="bus">
    <inertial>
      <origin xyz="0.01 0.0 -0.02" rpy="0 0 0"/>
      <mass value="500.0"/>
      <inertia ixx="120.0" ixy="1.5" ixz="-0.8" iyy="110.0" iyz="0.6" izz="95.0"/>
    </inertial>
  </link>
  <joint name="arm_joint1" type="revolute">
    <parent link="bus"/>
    <child link="link1"/>
    <origin xyz="0.6 0.0 0.4" rpy="0 1.5707963267948966 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96" upper="2.96" effort="320" velocity="1.48"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 -0.03 0.12" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.05" ixy="0.0" ixz="0.0" iyy="0.045" iyz="0.002" izz="0.01"/>
    </inertial>
  </link>
  <joint name="arm_joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.1575" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.09" upper="2.09" effort="320" velocity="1.48"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.0003 0.059 0.042" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.03" ixy="0.0" ixz="0.0" iyy="0.03" iyz="0.001" izz="0.005"/>
    </inertial>
  </link>
  <joint name="arm_joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0 0.2025" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96" upper="2.96" effort="176" velocity="1.75"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0 0.03 0.13" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.025" ixy="0.0" ixz="0.0" iyy="0.024" iyz="-0.001" izz="0.0075"/>
    </inertial>
  </link>
  <joint name="arm_joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0 0 0.2045" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.09" upper="2.09" effort="176" velocity="1.31"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0 0.067 0.034" rpy="0 0 0"/>
      <mass value="2.7"/>
      <inertia ixx="0.017" ixy="0.0" ixz="0.0" iyy="0.016" iyz="0.0008" izz="0.004"/>
    </inertial>
  </link>
  <joint name="arm_joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0.1845" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96" upper="2.96" effort="110" velocity="2.27"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0.0001 0.021 0.076" rpy="0 0 0"/>
      <mass value="1.7"/>
      <inertia ixx="0.01" ixy="0.0" ixz="0.0" iyy="0.0087" iyz="0.0005" izz="0.0045"/>
    </inertial>
  </link>
  <joint name="arm_joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0.2155" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.09" upper="2.09" effort="40" velocity="2.36"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0 0.0006 0.0004" rpy="0 0 0"/>
      <mass value="1.8"/>
      <inertia ixx="0.0049" ixy="0.0" ixz="0.0" iyy="0.0047" iyz="0.0" izz="0.0036"/>
    </inertial>
  </link>
  <joint name="arm_joint7" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="0 0.081 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.05" upper="3.05" effort="40" velocity="2.36"/>
  </joint>
  <link name="link7">
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.001" ixy="0.0" ixz="0.0" iyy="0.001" iyz="0.0" izz="0.001"/>
    </inertial>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link7"/>
    <child link="tool0"/>
    <origin xyz="0 0 0.126" rpy="0 0 0"/>
  </joint>
  <link name="tool0"/>
  <joint name="camera_joint" type="fixed">
    <parent link="bus"/>
    <child link="camera"/>
    <origin xyz="0.6 0.3 0.5" rpy="0 0.4 -0.3"/>
  </joint>
  <link name="camera">
    <inertial>
      <mass value="2.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
</robot>
