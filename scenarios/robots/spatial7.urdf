<?xml version="1.0"?>
<!--
  spatial7: a 7-joint arm on a free-floating satellite (an example model for FreeFloatingPlant
  and FreeFloatingModel; mode="spatial").

  Base: a 1.6 x 1.4 x 1.5 m box of 1200 kg (uniform: Ixx = 421, Iyy = 481, Izz = 452 kg m^2),
  its frame at its CM. The arm is mounted on the base's top (+z) face: joint 1 at z = 0.75 m.
  Joint axes alternate z, y, z, y, z, y, z in each link's frame (roll, pitch, roll, elbow pitch,
  roll, wrist pitch, tool roll, the layout of a typical 7-dof arm); at q = 0 the arm stands
  straight up along the base's z (a singular configuration: start elsewhere).
  Links 1-7: lengths 0.3, 0.4, 0.6, 0.4, 0.6, 0.3, 0.3 m (shoulder to elbow 1.0 m, elbow to
  wrist 1.0 m), masses 15, 12, 18, 10, 12, 6, 5 kg, each a solid cylinder along its z axis
  (radii 0.08, 0.07, 0.07, 0.06, 0.06, 0.05, 0.05 m: Izz = m r^2 / 2,
  Ixx = Iyy = m (3 r^2 + L^2) / 12 about its CM at z = L / 2). Each link frame sits on its
  inboard joint. Joints: continuous (revolute without limits). The end-effector is the
  massless link "end_effector", fixed at the tip of link 7 (z = 0.3 m):
  end_effector=("end_effector", [0, 0, 0]). No world joint. Units: m, kg, kg m^2.
-->
<robot name="spatial7">
  <material name="gold"><color rgba="0.93 0.78 0.20 1"/></material>
  <material name="white"><color rgba="0.92 0.92 0.92 1"/></material>
  <material name="red"><color rgba="0.85 0.20 0.15 1"/></material>

  <link name="base">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="1200"/>
      <inertia ixx="421" iyy="481" izz="452" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><geometry><box size="1.6 1.4 1.5"/></geometry><material name="gold"/></visual>
  </link>

  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.15"/>
      <mass value="15"/>
      <inertia ixx="0.1365" iyy="0.1365" izz="0.048" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><origin xyz="0 0 0.15"/>
      <geometry><cylinder radius="0.08" length="0.3"/></geometry><material name="white"/></visual>
  </link>

  <link name="link2">
    <inertial>
      <origin xyz="0 0 0.2"/>
      <mass value="12"/>
      <inertia ixx="0.1747" iyy="0.1747" izz="0.0294" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><origin xyz="0 0 0.2"/>
      <geometry><cylinder radius="0.07" length="0.4"/></geometry><material name="white"/></visual>
  </link>

  <link name="link3">
    <inertial>
      <origin xyz="0 0 0.3"/>
      <mass value="18"/>
      <inertia ixx="0.56205" iyy="0.56205" izz="0.0441" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><origin xyz="0 0 0.3"/>
      <geometry><cylinder radius="0.07" length="0.6"/></geometry><material name="white"/></visual>
  </link>

  <link name="link4">
    <inertial>
      <origin xyz="0 0 0.2"/>
      <mass value="10"/>
      <inertia ixx="0.142333333333" iyy="0.142333333333" izz="0.018" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><origin xyz="0 0 0.2"/>
      <geometry><cylinder radius="0.06" length="0.4"/></geometry><material name="white"/></visual>
  </link>

  <link name="link5">
    <inertial>
      <origin xyz="0 0 0.3"/>
      <mass value="12"/>
      <inertia ixx="0.3708" iyy="0.3708" izz="0.0216" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><origin xyz="0 0 0.3"/>
      <geometry><cylinder radius="0.06" length="0.6"/></geometry><material name="white"/></visual>
  </link>

  <link name="link6">
    <inertial>
      <origin xyz="0 0 0.15"/>
      <mass value="6"/>
      <inertia ixx="0.04875" iyy="0.04875" izz="0.0075" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><origin xyz="0 0 0.15"/>
      <geometry><cylinder radius="0.05" length="0.3"/></geometry><material name="white"/></visual>
  </link>

  <link name="link7">
    <inertial>
      <origin xyz="0 0 0.15"/>
      <mass value="5"/>
      <inertia ixx="0.040625" iyy="0.040625" izz="0.00625" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><origin xyz="0 0 0.15"/>
      <geometry><cylinder radius="0.05" length="0.3"/></geometry><material name="white"/></visual>
  </link>

  <link name="end_effector">
    <visual><geometry><sphere radius="0.05"/></geometry><material name="red"/></visual>
  </link>

  <joint name="q1" type="continuous">
    <parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0.75"/><axis xyz="0 0 1"/>
  </joint>
  <joint name="q2" type="continuous">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>
  </joint>
  <joint name="q3" type="continuous">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0 0 0.4"/><axis xyz="0 0 1"/>
  </joint>
  <joint name="q4" type="continuous">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0 0 0.6"/><axis xyz="0 1 0"/>
  </joint>
  <joint name="q5" type="continuous">
    <parent link="link4"/><child link="link5"/>
    <origin xyz="0 0 0.4"/><axis xyz="0 0 1"/>
  </joint>
  <joint name="q6" type="continuous">
    <parent link="link5"/><child link="link6"/>
    <origin xyz="0 0 0.6"/><axis xyz="0 1 0"/>
  </joint>
  <joint name="q7" type="continuous">
    <parent link="link6"/><child link="link7"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/>
  </joint>
  <joint name="end_effector_mount" type="fixed">
    <parent link="link7"/><child link="end_effector"/>
    <origin xyz="0 0 0.3"/>
  </joint>
</robot>
