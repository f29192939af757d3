<?xml version="1.0"?>
<robot name="freeflyer_arm3">
  <link name="base">
    <inertial>
      <origin xyz="0.01 -0.02 0.0" rpy="0 0 0"/>
      <mass value="100.0"/>
      <inertia ixx="9.3" ixy="0.05" ixz="-0.02" iyy="9.5" iyz="0.03" izz="9.1"/>
    </inertial>
  </link>
  <joint name="shoulder_yaw" type="revolute">
    <parent link="base"/>
    <child link="upper0"/>
    <origin xyz="0.5 0.0 0.5" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="100" velocity="10"/>
  </joint>
  <link name="upper0">
    <inertial>
      <origin xyz="0.0 0.0 0.05" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.003"/>
    </inertial>
  </link>
  <joint name="shoulder_pitch" type="revolute">
    <parent link="upper0"/>
    <child link="upper"/>
    <origin xyz="0.0 0.0 0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.0" upper="3.0" effort="100" velocity="10"/>
  </joint>
  <link name="upper">
    <inertial>
      <origin xyz="0.25 0.0 0.0" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.01" ixy="0.0" ixz="0.001" iyy="0.11" iyz="0.0" izz="0.11"/>
    </inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper"/>
    
    <origin xyz="0.5 0.0 0.0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.0" upper="3.0" effort="100" velocity="10"/>
  </joint>
  <link name="fore">
    <inertial>
      <origin xyz="0.25 0.01 0.0" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.01" ixy="0.002" ixz="0.0" iyy="0.105" iyz="0.0" izz="0.108"/>
    </inertial>
  </link>
  <joint name="ee_joint" type="fixed">
    <parent link="fore"/>
    <child link="ee"/>
    <origin xyz="0.5 0.0 0.0" rpy="0 0 0"/>
  </joint>
  <link name="ee">
  </link>
</robot>
