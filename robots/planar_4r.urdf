<?xml version="1.0"?>
<!--
  planar_4r: a planar 4R arm that moves in a horizontal plane, WITHOUT a base.

  It is meant to be mounted on a compliant base by trep-pin (recipe key
  robot.mount, see trep_pin/mount.py), e.g. a base that deflects along x and
  y (recipes/planar_4r_pinv_sc.yaml).  On its own it is an ordinary URDF
  whose root link, link0, is fixed.

  * link0: the housing of joint 1's motor, 0.25 kg (a cylinder of radius
    0.02 m and height 0.04 m below the arm plane).  The arm's root link.
  * joint1..joint4 (revolute, axis z): the arm moves in the horizontal x-y
    plane, so gravity (along -z) does no work on any joint.  At q = 0 the arm
    is stretched along +x.
  * Links (thin rods, centre of mass at mid-link, I_zz = m l^2 / 12):
      link1  l1 = 0.12 m  0.030 kg
      link2  l2 = 0.10 m  0.025 kg
      link3  l3 = 0.08 m  0.020 kg
      link4  l4 = 0.06 m  0.015 kg
    Full reach 0.36 m.
  * Motors of joints 2, 3, 4 at the distal ends of links 1, 2, 3 (solid
    cylinders of height 0.03 m and radius 0.014, 0.014 and 0.012 m):
    0.20, 0.15 and 0.10 kg.
  * tip: the end-tip frame (task frame) at the distal end of link 4, with a
    0.05 kg end-tip mass (point mass).
  Arm mass 0.84 kg, link0 included; 0.59 kg moving with the joints.

  Joint limits (those of small servo motors): +-170 deg,
  6 rad/s, 2 N m.  Visual geometry: boxes for the links, cylinders for the
  motors, a sphere for the tip; each link is drawn a little higher than the
  one before so that folded links do not overlap.  No collision geometry.
-->
<robot name="planar_4r">
  <material name="housing"><color rgba="0.3 0.3 0.35 1"/></material>
  <material name="link"><color rgba="0.1 0.55 0.85 1"/></material>
  <material name="motor"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="tip"><color rgba="0.85 0.1 0.1 1"/></material>

  <link name="link0">
    <inertial>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <mass value="0.25"/>
      <inertia ixx="5.833e-5" ixy="0" ixz="0" iyy="5.833e-5" iyz="0" izz="5e-5"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.04"/></geometry>
      <material name="housing"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="link0"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="2.0" velocity="6.0"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.06 0 0" rpy="0 0 0"/>
      <mass value="0.03"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="3.6e-5" iyz="0" izz="3.6e-5"/>
    </inertial>
    <visual>
      <origin xyz="0.06 0 0" rpy="0 0 0"/>
      <geometry><box size="0.12 0.014 0.006"/></geometry>
      <material name="link"/>
    </visual>
  </link>

  <joint name="motor2_mount" type="fixed">
    <parent link="link1"/>
    <child link="motor2"/>
    <origin xyz="0.12 0 0" rpy="0 0 0"/>
  </joint>

  <link name="motor2">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="2.48e-5" ixy="0" ixz="0" iyy="2.48e-5" iyz="0" izz="1.96e-5"/>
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
    <origin xyz="0.12 0 0" rpy="0 0 0"/>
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
      <mass value="0.15"/>
      <inertia ixx="1.86e-5" ixy="0" ixz="0" iyy="1.86e-5" iyz="0" izz="1.47e-5"/>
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
      <origin xyz="0.04 0 0" rpy="0 0 0"/>
      <mass value="0.02"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1.067e-5" iyz="0" izz="1.067e-5"/>
    </inertial>
    <visual>
      <origin xyz="0.04 0 0.016" rpy="0 0 0"/>
      <geometry><box size="0.08 0.011 0.006"/></geometry>
      <material name="link"/>
    </visual>
  </link>

  <joint name="motor4_mount" type="fixed">
    <parent link="link3"/>
    <child link="motor4"/>
    <origin xyz="0.08 0 0" rpy="0 0 0"/>
  </joint>

  <link name="motor4">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1.11e-5" ixy="0" ixz="0" iyy="1.11e-5" iyz="0" izz="7.2e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.001" rpy="0 0 0"/>
      <geometry><cylinder radius="0.012" length="0.03"/></geometry>
      <material name="motor"/>
    </visual>
  </link>

  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.08 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="2.0" velocity="6.0"/>
  </joint>

  <link name="link4">
    <inertial>
      <origin xyz="0.03 0 0" rpy="0 0 0"/>
      <mass value="0.015"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="4.5e-6" iyz="0" izz="4.5e-6"/>
    </inertial>
    <visual>
      <origin xyz="0.03 0 0.024" rpy="0 0 0"/>
      <geometry><box size="0.06 0.01 0.006"/></geometry>
      <material name="link"/>
    </visual>
  </link>

  <joint name="tip_mount" type="fixed">
    <parent link="link4"/>
    <child link="tip"/>
    <origin xyz="0.06 0 0" rpy="0 0 0"/>
  </joint>

  <link name="tip">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.024" rpy="0 0 0"/>
      <geometry><sphere radius="0.009"/></geometry>
      <material name="tip"/>
    </visual>
  </link>
</robot>
