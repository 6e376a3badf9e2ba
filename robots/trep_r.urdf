<?xml version="1.0"?>
<!--
  TREP-R: a planar 3R arm on the free end of an elastic double beam.

  Parameters from Tables 1 and 2 of "Pseudoinverse-Based Motion Control of a
  Redundant Manipulator on a Flexible Base with Vibration Suppression".

  * base_x (prismatic, x): longitudinal deflection of the elastic base.  The
    link it carries, base_tip, holds the base tip mass m0 = 0.45 kg (which
    includes the motor of joint 1).  The base stiffness and damping are given
    once, by the <compliance> element inside the joint: k_b = 191 N/m,
    d_b = 0.33 N s/m.  trep-pin reads it; other URDF tools ignore it.  A recipe
    may override both (key base.stiffness / base.damping).
  * joint1..joint3 (revolute, z): the arm, moving in the horizontal x-y plane
    (gravity along -z does no work on any joint).  Links l1 = l2 = l3 = 0.1 m,
    link masses m1 = m3 = m5 = 0.025 kg at mid-link (thin rods), point masses
    m2 = m4 = 0.285 kg (the motors of joints 2 and 3) and m6 = 0.095 kg (the
    end tip) at the distal ends.  Arm mass 0.74 kg, total moving mass 1.19 kg.
  * tip: the end-tip frame (task frame), at the distal end of link 3.

  Joint position and velocity limits are not in the paper: they are those of
  small hobby servo motors (+-170 deg, 6 rad/s).  Without the joint-limit
  guard (trep_pin/limits.py) pinv_sc drives joint 1 to 217 deg on the paper's
  circle; with it, joint 1 stops at 170 deg.  Visual geometry only; no collision geometry is needed.
-->
<robot name="trep_r">
  <material name="frame"><color rgba="0.45 0.45 0.5 1"/></material>
  <material name="beam"><color rgba="0.75 0.75 0.8 1"/></material>
  <material name="link"><color rgba="0.95 0.6 0.1 1"/></material>
  <material name="motor"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="tip"><color rgba="0.85 0.1 0.1 1"/></material>

  <link name="world">
    <!-- the clamp that holds the foot of the elastic beams -->
    <visual>
      <origin xyz="0 0 -0.43" rpy="0 0 0"/>
      <geometry><box size="0.14 0.12 0.03"/></geometry>
      <material name="frame"/>
    </visual>
  </link>

  <joint name="base_x" type="prismatic">
    <parent link="world"/>
    <child link="base_tip"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.05" upper="0.05" effort="0" velocity="10"/>
    <compliance stiffness="191.0" damping="0.33"/>
  </joint>

  <link name="base_tip">
    <inertial>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <mass value="0.45"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/>
    </inertial>
    <!-- tip block with the motor of joint 1 -->
    <visual>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><box size="0.11 0.1 0.03"/></geometry>
      <material name="frame"/>
    </visual>
    <!-- the two elastic plates (0.4 m long, 0.09 m wide, 1 mm thick, 0.1 m apart) -->
    <visual>
      <origin xyz="-0.05 0 -0.235" rpy="0 0 0"/>
      <geometry><box size="0.001 0.09 0.4"/></geometry>
      <material name="beam"/>
    </visual>
    <visual>
      <origin xyz="0.05 0 -0.235" rpy="0 0 0"/>
      <geometry><box size="0.001 0.09 0.4"/></geometry>
      <material name="beam"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_tip"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="2.0" velocity="6.0"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <mass value="0.025"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="2.083e-5" iyz="0" izz="2.083e-5"/>
    </inertial>
    <visual>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <geometry><box size="0.1 0.012 0.006"/></geometry>
      <material name="link"/>
    </visual>
  </link>

  <joint name="motor2_mount" type="fixed">
    <parent link="link1"/>
    <child link="motor2"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
  </joint>

  <link name="motor2">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.285"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.015" rpy="0 0 0"/>
      <geometry><cylinder radius="0.014" length="0.03"/></geometry>
      <material name="motor"/>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="2.0" velocity="6.0"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <mass value="0.025"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="2.083e-5" iyz="0" izz="2.083e-5"/>
    </inertial>
    <visual>
      <origin xyz="0.05 0 0.008" rpy="0 0 0"/>
      <geometry><box size="0.1 0.012 0.006"/></geometry>
      <material name="link"/>
    </visual>
  </link>

  <joint name="motor3_mount" type="fixed">
    <parent link="link2"/>
    <child link="motor3"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
  </joint>

  <link name="motor3">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.285"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.007" rpy="0 0 0"/>
      <geometry><cylinder radius="0.014" length="0.03"/></geometry>
      <material name="motor"/>
    </visual>
  </link>

  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="2.0" velocity="6.0"/>
  </joint>

  <link name="link3">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <mass value="0.025"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="2.083e-5" iyz="0" izz="2.083e-5"/>
    </inertial>
    <visual>
      <origin xyz="0.05 0 0.016" rpy="0 0 0"/>
      <geometry><box size="0.1 0.012 0.006"/></geometry>
      <material name="link"/>
    </visual>
  </link>

  <joint name="tip_mount" type="fixed">
    <parent link="link3"/>
    <child link="tip"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
  </joint>

  <link name="tip">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.095"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.016" rpy="0 0 0"/>
      <geometry><sphere radius="0.01"/></geometry>
      <material name="tip"/>
    </visual>
  </link>
</robot>
