<?xml version="1.0"?>
<!-- synthetic: a wrist joint named like a gripper jaw, then a real two-finger gripper -->
<robot name="jaw_wrist">
  <link name="base"><inertial><origin xyz="0 0 0.05"/><mass value="5"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial><visual><geometry><mesh filename="package://absent/meshes/base.dae"/></geometry></visual></link>
  <link name="shoulder_pan_link"><inertial><origin xyz="0 0 0.05"/><mass value="2"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial><visual><geometry><mesh filename="package://absent/meshes/shoulder_pan_link.dae"/></geometry></visual></link>
  <link name="shoulder_lift_link"><inertial><origin xyz="0 0 0.05"/><mass value="2"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial><visual><geometry><mesh filename="package://absent/meshes/shoulder_lift_link.dae"/></geometry></visual></link>
  <link name="elbow_link"><inertial><origin xyz="0 0 0.05"/><mass value="2"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial><visual><geometry><mesh filename="package://absent/meshes/elbow_link.dae"/></geometry></visual></link>
  <link name="wrist_1_link"><inertial><origin xyz="0 0 0.05"/><mass value="2"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial><visual><geometry><mesh filename="package://absent/meshes/wrist_1_link.dae"/></geometry></visual></link>
  <link name="wrist_2_link"><inertial><origin xyz="0 0 0.05"/><mass value="2"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial><visual><geometry><mesh filename="package://absent/meshes/wrist_2_link.dae"/></geometry></visual></link>
  <link name="jaw_wrist_link"><inertial><origin xyz="0 0 0.05"/><mass value="2"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial><visual><geometry><mesh filename="package://absent/meshes/jaw_wrist_link.dae"/></geometry></visual></link>
  <link name="gripper_base"><inertial><origin xyz="0 0 0.05"/><mass value="0.5"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial><visual><geometry><mesh filename="package://absent/meshes/gripper_base.dae"/></geometry></visual></link>
  <link name="finger_left"><inertial><origin xyz="0 0 0.05"/><mass value="0.05"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial><visual><geometry><mesh filename="package://absent/meshes/finger_left.dae"/></geometry></visual></link>
  <link name="finger_right"><inertial><origin xyz="0 0 0.05"/><mass value="0.05"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial><visual><geometry><mesh filename="package://absent/meshes/finger_right.dae"/></geometry></visual></link>
  <link name="tcp"/>
  <joint name="shoulder_pan_joint" type="revolute"><parent link="base"/><child link="shoulder_pan_link"/><origin xyz="0 0 0.4" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-2.9" upper="2.9" effort="10" velocity="1"/></joint>
  <joint name="shoulder_lift_joint" type="revolute"><parent link="shoulder_pan_link"/><child link="shoulder_lift_link"/><origin xyz="0.1 0 0.2" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-2.9" upper="2.9" effort="10" velocity="1"/></joint>
  <joint name="elbow_joint" type="revolute"><parent link="shoulder_lift_link"/><child link="elbow_link"/><origin xyz="0 0 0.6" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-2.9" upper="2.9" effort="10" velocity="1"/></joint>
  <joint name="wrist_1_joint" type="revolute"><parent link="elbow_link"/><child link="wrist_1_link"/><origin xyz="0.5 0 0.1" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-2.9" upper="2.9" effort="10" velocity="1"/></joint>
  <joint name="wrist_2_joint" type="revolute"><parent link="wrist_1_link"/><child link="wrist_2_link"/><origin xyz="0.1 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-2.9" upper="2.9" effort="10" velocity="1"/></joint>
  <joint name="jaw_wrist_joint" type="revolute"><parent link="wrist_2_link"/><child link="jaw_wrist_link"/><origin xyz="0.08 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-2.9" upper="2.9" effort="10" velocity="1"/></joint>
  <joint name="gripper_mount" type="fixed"><parent link="jaw_wrist_link"/><child link="gripper_base"/><origin xyz="0.05 0 0" rpy="0 0 0"/></joint>
  <joint name="finger_left_joint" type="prismatic"><parent link="gripper_base"/><child link="finger_left"/><origin xyz="0.06 0.01 0" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="0" upper="0.04" effort="10" velocity="1"/></joint>
  <joint name="finger_right_joint" type="prismatic"><parent link="gripper_base"/><child link="finger_right"/><origin xyz="0.06 -0.01 0" rpy="0 0 0"/><axis xyz="0 -1 0"/><limit lower="0" upper="0.04" effort="10" velocity="1"/><mimic joint="finger_left_joint"/></joint>
  <joint name="tcp_joint" type="fixed"><parent link="gripper_base"/><child link="tcp"/><origin xyz="0.12 0 0" rpy="0 0 0"/></joint>
</robot>
