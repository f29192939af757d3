<?xml version="1.0"?>
<!-- A test robot for the URDF path: a hub with four branches whose joint names sort in
     another order than the file's (Pinocchio orders a link's children by joint name),
     prismatic, continuous and fixed joints, unaligned and negative axes, rotated joint and
     inertial frames, full inertia tensors, a massless link with massive children, a fixed
     joint in the middle of a chain, and a fixed branch with a moving joint beyond it. -->
<robot name="tree_mixed">
  <link name="hub">
    <inertial>
      <origin xyz="0.02 -0.01 0.03" rpy="0.1 -0.2 0.3"/>
      <mass value="50.0"/>
      <inertia ixx="4.2" ixy="0.12" ixz="-0.05" iyy="3.9" iyz="0.08" izz="4.5"/>
    </inertial>
    <visual><geometry><mesh filename="package://tree_mixed/meshes/hub.stl"/></geometry></visual>
  </link>

  <joint name="z_mast" type="prismatic">
    <parent link="hub"/>
    <child link="mast"/>
    <origin xyz="0 0 0.5" rpy="0 0 0.3"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.2" upper="0.4" effort="200" velocity="0.5"/>
  </joint>
  <link name="mast">
    <inertial>
      <origin xyz="0.01 0.02 0.15" rpy="0.3 0.1 -0.4"/>
      <mass value="3.0"/>
      <inertia ixx="0.03" ixy="0.002" ixz="-0.001" iyy="0.028" iyz="0.0015" izz="0.01"/>
    </inertial>
  </link>
  <joint name="b_turret" type="continuous">
    <parent link="mast"/>
    <child link="turret"/>
    <origin xyz="0.0 0.05 0.3" rpy="0.1 0.2 0.3"/>
    <axis xyz="0 0 1"/>
    <limit effort="30" velocity="2"/>
  </joint>
  <link name="turret">
    <inertial>
      <origin xyz="0.05 0 0.02" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.004" ixy="0.0003" ixz="0.0002" iyy="0.005" iyz="-0.0001" izz="0.006"/>
    </inertial>
  </link>
  <joint name="a_tool" type="fixed">
    <parent link="turret"/>
    <child link="tool"/>
    <origin xyz="0.15 0.0 0.05" rpy="0 0.7 0"/>
  </joint>
  <link name="tool">
    <inertial>
      <origin xyz="0.02 0.01 0" rpy="0 0 0.5"/>
      <mass value="0.5"/>
      <inertia ixx="0.001" ixy="0.0001" ixz="0" iyy="0.0012" iyz="0.00005" izz="0.0009"/>
    </inertial>
  </link>
  <joint name="c_probe" type="revolute">
    <parent link="tool"/>
    <child link="probe"/>
    <origin xyz="0.08 0 0" rpy="0.2 0 0"/>
    <axis xyz="1 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="5" velocity="3"/>
  </joint>
  <link name="probe">
    <inertial>
      <origin xyz="0.06 0.0 0.0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0011" iyz="0" izz="0.0011"/>
    </inertial>
  </link>

  <joint name="a_left" type="revolute">
    <parent link="hub"/>
    <child link="left_upper"/>
    <origin xyz="0.4 0.3 0.0" rpy="0.5 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="50" velocity="2"/>
  </joint>
  <!-- A massless link (its child carries the mass). -->
  <link name="left_upper"/>
  <joint name="left_elbow" type="revolute">
    <parent link="left_upper"/>
    <child link="left_fore"/>
    <origin xyz="0.35 0 0" rpy="0 0 -0.4"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-2.0" upper="2.0" effort="40" velocity="2.5"/>
  </joint>
  <link name="left_fore">
    <inertial>
      <origin xyz="0.15 0.01 -0.02" rpy="0 0.3 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.002" ixy="0.0002" ixz="0.0001" iyy="0.011" iyz="0.0" izz="0.012"/>
    </inertial>
  </link>
  <joint name="left_wrist_fixed" type="fixed">
    <parent link="left_fore"/>
    <child link="left_ee"/>
    <origin xyz="0.3 0 0" rpy="0 0 1.0"/>
  </joint>
  <link name="left_ee"/>

  <joint name="M_right" type="revolute">
    <parent link="hub"/>
    <child link="right_upper"/>
    <origin xyz="-0.4 -0.3 0.1" rpy="0 0 3.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="50" velocity="2"/>
  </joint>
  <link name="right_upper">
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.003" ixy="0.0" ixz="0.0" iyy="0.03" iyz="0.0" izz="0.03"/>
    </inertial>
  </link>
  <joint name="right_slide" type="prismatic">
    <parent link="right_upper"/>
    <child link="right_fore"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
    <axis xyz="0.6 0.8 0"/>
    <limit lower="0" upper="0.3" effort="100" velocity="0.2"/>
  </joint>
  <link name="right_fore">
    <inertial>
      <origin xyz="0.1 0 0.01" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0.0001" ixz="0.0" iyy="0.004" iyz="0.0" izz="0.0045"/>
    </inertial>
  </link>
  <joint name="right_ee_joint" type="fixed">
    <parent link="right_fore"/>
    <child link="right_ee"/>
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
  </joint>
  <link name="right_ee">
    <inertial>
      <mass value="0.2"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/>
    </inertial>
  </link>

  <joint name="fixed_panel" type="fixed">
    <parent link="hub"/>
    <child link="panel"/>
    <origin xyz="0 -0.6 0" rpy="0 0.2 -0.3"/>
  </joint>
  <link name="panel">
    <inertial>
      <origin xyz="0 -0.3 0" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.2" ixy="0.01" ixz="0" iyy="0.05" iyz="0" izz="0.24"/>
    </inertial>
  </link>
  <joint name="panel_hinge" type="revolute">
    <parent link="panel"/>
    <child link="flap"/>
    <origin xyz="0 -0.6 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.0" upper="1.0" effort="10" velocity="1"/>
  </joint>
  <link name="flap">
    <inertial>
      <origin xyz="0 -0.2 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.014" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.017"/>
    </inertial>
  </link>
  <gazebo reference="hub"><material>Gazebo/Grey</material></gazebo>
  <transmission name="t1"><type>transmission_interface/SimpleTransmission</type></transmission>
</robot>
