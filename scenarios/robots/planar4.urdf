<?xml version="1.0"?>
<!--
  planar4: a planar 4-joint arm on a free-floating base (an example model for FreeFloatingPlant
  and FreeFloatingModel; mode="planar" or "spatial").

  Base: a 1.5 m cube of 1000 kg (uniform box: Ixx = Iyy = Izz = m (a^2 + b^2) / 12 = 375 kg m^2),
  its frame at its CM. The arm is mounted on the base's +x face: joint 1 at x = 0.8 m.
  Links 1-4: lengths 0.8, 0.8, 0.5, 0.3 m, masses 15, 12, 8, 5 kg, each a solid cylinder along
  its x axis (radii 0.06, 0.05, 0.05, 0.04 m: Ixx = m r^2 / 2, Iyy = Izz = m (3 r^2 + L^2) / 12
  about its CM at x = L / 2). Each link frame sits on its inboard joint, x along the link.
  Joints q1-q4: continuous (revolute without limits) about z. The end-effector is the massless
  link "end_effector", fixed at the tip of link 4 (x = 0.3 m): end_effector=("end_effector", [0, 0, 0]).
  No world joint: the free-floating model adds the base's joint. Units: m, kg, kg m^2.
-->
<robot name="planar4">
  <material name="gold"><color rgba="0.93 0.78 0.20 1"/></material>
  <material name="white"><color rgba="0.92 0.92 0.92 1"/></material>
  <material name="red"><color rgba="0.85 0.20 0.15 1"/></material>

  <link name="base">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="1000"/>
      <inertia ixx="375" iyy="375" izz="375" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><geometry><box size="1.5 1.5 1.5"/></geometry><material name="gold"/></visual>
  </link>

  <link name="link1">
    <inertial>
      <origin xyz="0.4 0 0"/>
      <mass value="15"/>
      <inertia ixx="0.027" iyy="0.8135" izz="0.8135" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><origin xyz="0.4 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.06" length="0.8"/></geometry><material name="white"/></visual>
  </link>

  <link name="link2">
    <inertial>
      <origin xyz="0.4 0 0"/>
      <mass value="12"/>
      <inertia ixx="0.015" iyy="0.6475" izz="0.6475" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><origin xyz="0.4 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.05" length="0.8"/></geometry><material name="white"/></visual>
  </link>

  <link name="link3">
    <inertial>
      <origin xyz="0.25 0 0"/>
      <mass value="8"/>
      <inertia ixx="0.01" iyy="0.17166666666666666" izz="0.17166666666666666" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.05" length="0.5"/></geometry><material name="white"/></visual>
  </link>

  <link name="link4">
    <inertial>
      <origin xyz="0.15 0 0"/>
      <mass value="5"/>
      <inertia ixx="0.004" iyy="0.0395" izz="0.0395" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.3"/></geometry><material name="white"/></visual>
  </link>

  <link name="end_effector">
    <visual><geometry><sphere radius="0.05"/></geometry><material name="red"/></visual>
  </link>

  <joint name="q1" type="continuous">
    <parent link="base"/><child link="link1"/>
    <origin xyz="0.8 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <joint name="q2" type="continuous">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0.8 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <joint name="q3" type="continuous">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0.8 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <joint name="q4" type="continuous">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <joint name="end_effector_mount" type="fixed">
    <parent link="link4"/><child link="end_effector"/>
    <origin xyz="0.3 0 0"/>
  </joint>
</robot>
