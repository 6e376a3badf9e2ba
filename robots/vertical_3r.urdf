<?xml version="1.0"?>
<!--
  vertical_3r: a planar 3R arm moving in the vertical x-z plane, on a compliant
  base that deflects along x: TREP-R turned upright, to test gravity.

  * base_x (prismatic, x): the horizontal deflection of an elastic base (an
    upright beam clamped at its foot); base_tip carries the base mass
    0.45 kg.  Stiffness 191 N/m and damping 0.33 N s/m in the
    <compliance> element, as on TREP-R.  Gravity (-z) does no work on this
    coordinate: the static equilibrium of the base is xi = 0 for every arm
    configuration.
  * joint1..joint3 (revolute about world -y): the arm, in the x-z plane.
    joint1's origin rolls the arm frame by +90 deg about x, so each joint
    turns about its local z = world -y and a positive angle turns the arm
    from +x towards +z (up): a joint angle here is the TREP-R angle, read in
    the x-z plane.  Links, masses and inertias are those of TREP-R (links
    0.1 m, 0.025 kg each at mid-link; motors 0.285 kg at the ends of links 1
    and 2; end tip 0.095 kg), so the mass matrix is TREP-R's; what differs
    is gravity, which loads every arm joint (up to about 1.3 N m on joint1
    with the arm stretched horizontally) and which the velocity servos hold
    with gravity feed-forward.
  * tip: the end-tip frame (task frame, task axes x and z).

  Joint limits as TREP-R's (robots/trep_r.urdf says why): joint1 +-250 deg,
  joint2 and joint3 +-150 deg, 6 rad/s; effort 5 N m, to hold the arm against
  gravity with margin for the servo's dynamic torques.  Visual geometry only.
-->
<robot name="vertical_3r">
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
    <!-- roll +90 deg: the arm's x-y plane is the world x-z plane, its z axis world -y -->
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.363" upper="4.363" effort="5.0" velocity="6.0"/>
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
    <limit lower="-2.618" upper="2.618" effort="5.0" velocity="6.0"/>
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
    <limit lower="-2.618" upper="2.618" effort="5.0" velocity="6.0"/>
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
