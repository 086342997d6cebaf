<?xml version="1.0"?>
<!-- synthetic: the ROS-Industrial base_link -> tool0 convention (a `base` frame and a flange beside) -->
<robot name="rosi_six">
  <link name="world"/>
  <link name="base_link"><inertial><origin xyz="0 0 0.05"/><mass value="5"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial><visual><geometry><mesh filename="package://absent/meshes/base_link.dae"/></geometry></visual></link>
  <link name="base"/>
  <link name="link_1"><inertial><origin xyz="0 0 0.05"/><mass value="2"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial><visual><geometry><mesh filename="package://absent/meshes/link_1.dae"/></geometry></visual></link>
  <link name="link_2"><inertial><origin xyz="0 0 0.05"/><mass value="2"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial><visual><geometry><mesh filename="package://absent/meshes/link_2.dae"/></geometry></visual></link>
  <link name="link_3"><inertial><origin xyz="0 0 0.05"/><mass value="2"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial><visual><geometry><mesh filename="package://absent/meshes/link_3.dae"/></geometry></visual></link>
  <link name="link_4"><inertial><origin xyz="0 0 0.05"/><mass value="2"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial><visual><geometry><mesh filename="package://absent/meshes/link_4.dae"/></geometry></visual></link>
  <link name="link_5"><inertial><origin xyz="0 0 0.05"/><mass value="2"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial><visual><geometry><mesh filename="package://absent/meshes/link_5.dae"/></geometry></visual></link>
  <link name="link_6"><inertial><origin xyz="0 0 0.05"/><mass value="2"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial><visual><geometry><mesh filename="package://absent/meshes/link_6.dae"/></geometry></visual></link>
  <link name="flange"/>
  <link name="tool0"/>
  <joint name="world_joint" type="fixed"><parent link="world"/><child link="base_link"/><origin xyz="0.5 0 0" rpy="0 0 0"/></joint>
  <joint name="base_link-base" type="fixed"><parent link="base_link"/><child link="base"/><origin xyz="0 0 0" rpy="0 0 0"/></joint>
  <joint name="joint_1" type="revolute"><parent link="base_link"/><child link="link_1"/><origin xyz="0 0 0.4" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-2.9" upper="2.9" effort="10" velocity="1"/></joint>
  <joint name="joint_2" type="revolute"><parent link="link_1"/><child link="link_2"/><origin xyz="0.1 0 0.2" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-2.9" upper="2.9" effort="10" velocity="1"/></joint>
  <joint name="joint_3" type="revolute"><parent link="link_2"/><child link="link_3"/><origin xyz="0 0 0.6" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-2.9" upper="2.9" effort="10" velocity="1"/></joint>
  <joint name="joint_4" type="revolute"><parent link="link_3"/><child link="link_4"/><origin xyz="0.5 0 0.1" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-2.9" upper="2.9" effort="10" velocity="1"/></joint>
  <joint name="joint_5" type="revolute"><parent link="link_4"/><child link="link_5"/><origin xyz="0.1 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-2.9" upper="2.9" effort="10" velocity="1"/></joint>
  <joint name="joint_6" type="revolute"><parent link="link_5"/><child link="link_6"/><origin xyz="0.08 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-2.9" upper="2.9" effort="10" velocity="1"/></joint>
  <joint name="joint_6-flange" type="fixed"><parent link="link_6"/><child link="flange"/><origin xyz="0.02 0 0" rpy="0 0 0"/></joint>
  <joint name="flange-tool0" type="fixed"><parent link="flange"/><child link="tool0"/><origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/></joint>
</robot>
