<?xml version="1.0"?>
<!-- Two 4-joint arms with a sliding gripper finger each on one 200 kg hub. The right arm
     is written first; Pinocchio orders the hub's children by joint name, so the left
     arm's joints come first in q and v. -->
<robot name="two_arm_hub">
  <link name="hub">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0 0 0"/>
      <mass value="200.0"/>
      <inertia ixx="30.0" ixy="0.2" ixz="0.0" iyy="28.0" iyz="-0.1" izz="35.0"/>
    </inertial>
  </link>
  <joint name="right_shoulder_yaw" type="revolute">
    <parent link="hub"/>
    <child link="right_link1"/>
    <origin xyz="0.3 -0.5 0.2" rpy="0 0 -1.5707963267948966"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" effort="60" velocity="1.5"/>
  </joint>
  <link name="right_link1">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.008"/>
    </inertial>
  </link>
  <joint name="right_shoulder_pitch" type="revolute">
    <parent link="right_link1"/>
    <child link="right_link2"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.8" upper="2.8" effort="60" velocity="1.5"/>
  </joint>
  <link name="right_link2">
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.004" ixy="0" ixz="0.001" iyy="0.045" iyz="0" izz="0.045"/>
    </inertial>
  </link>
  <joint name="right_elbow" type="revolute">
    <parent link="right_link2"/>
    <child link="right_link3"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.8" upper="2.8" effort="60" velocity="1.5"/>
  </joint>
  <link name="right_link3">
    <inertial>
      <origin xyz="0.18 0 0.01" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.003" ixy="0.0005" ixz="0" iyy="0.03" iyz="0" izz="0.031"/>
    </inertial>
  </link>
  <joint name="right_wrist" type="revolute">
    <parent link="right_link3"/>
    <child link="right_link4"/>
    <origin xyz="0.36 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.8" upper="2.8" effort="60" velocity="1.5"/>
  </joint>
  <link name="right_link4">
    <inertial>
      <origin xyz="0.04 0 0" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.0008" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <joint name="right_finger" type="prismatic">
    <parent link="right_link4"/>
    <child link="right_finger_link"/>
    <origin xyz="0.08 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.03" upper="0.03" effort="20" velocity="0.1"/>
  </joint>
  <link name="right_finger_link">
    <inertial>
      <origin xyz="0.02 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="2e-05" ixy="0" ixz="0" iyy="4e-05" iyz="0" izz="4e-05"/>
    </inertial>
  </link>
  <joint name="right_ee_joint" type="fixed">
    <parent link="right_link4"/>
    <child link="right_ee"/>
    <origin xyz="0.12 0 0" rpy="0 0 0"/>
  </joint>
  <link name="right_ee"/>
  <joint name="left_shoulder_yaw" type="revolute">
    <parent link="hub"/>
    <child link="left_link1"/>
    <origin xyz="0.3 0.5 0.2" rpy="0 0 1.5707963267948966"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" effort="60" velocity="1.5"/>
  </joint>
  <link name="left_link1">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.008"/>
    </inertial>
  </link>
  <joint name="left_shoulder_pitch" type="revolute">
    <parent link="left_link1"/>
    <child link="left_link2"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.8" upper="2.8" effort="60" velocity="1.5"/>
  </joint>
  <link name="left_link2">
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.004" ixy="0" ixz="0.001" iyy="0.045" iyz="0" izz="0.045"/>
    </inertial>
  </link>
  <joint name="left_elbow" type="revolute">
    <parent link="left_link2"/>
    <child link="left_link3"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.8" upper="2.8" effort="60" velocity="1.5"/>
  </joint>
  <link name="left_link3">
    <inertial>
      <origin xyz="0.18 0 0.01" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.003" ixy="0.0005" ixz="0" iyy="0.03" iyz="0" izz="0.031"/>
    </inertial>
  </link>
  <joint name="left_wrist" type="revolute">
    <parent link="left_link3"/>
    <child link="left_link4"/>
    <origin xyz="0.36 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.8" upper="2.8" effort="60" velocity="1.5"/>
  </joint>
  <link name="left_link4">
    <inertial>
      <origin xyz="0.04 0 0" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.0008" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <joint name="left_finger" type="prismatic">
    <parent link="left_link4"/>
    <child link="left_finger_link"/>
    <origin xyz="0.08 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.03" upper="0.03" effort="20" velocity="0.1"/>
  </joint>
  <link name="left_finger_link">
    <inertial>
      <origin xyz="0.02 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="2e-05" ixy="0" ixz="0" iyy="4e-05" iyz="0" izz="4e-05"/>
    </inertial>
  </link>
  <joint name="left_ee_joint" type="fixed">
    <parent link="left_link4"/>
    <child link="left_ee"/>
    <origin xyz="0.12 0 0" rpy="0 0 0"/>
  </joint>
  <link name="left_ee"/>
</robot>
