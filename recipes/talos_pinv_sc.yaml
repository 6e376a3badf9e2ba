# PAL Robotics TALOS (example-robot-data, `pip install 'trep-pin[robots]'`), a humanoid whose
# left arm works from a compliant torso: the URDF's own torso joints, yaw (torso_1_joint) and
# pitch (torso_2_joint), are the compliant coordinates (robot.base, no mount), carrying the
# upper body of 41.6 kg; the pitch is loaded by gravity.  The other 23 joints (legs, right
# arm, head, grippers) are locked.  n = 7 joints, position-only task (m = 3), k = 2: J_vs
# is 5 x 7 and the resolvers use the projector forms (docs/method.md, §3.6); the redundancy
# left after tracking and suppression holds a rest posture.  The run starts at the static
# pitch under the upper body's weight.  The gripper draws a horizontal circle at the side of
# the torso that reaches out to near full stretch, where the shoulder (arm_left_2_joint)
# holds the arm at 98 % of its effort limit (trep-pin preview): farther out it saturates.
name: talos_pinv_sc
description: >-
  TALOS left arm on its compliant torso (yaw, pitch), other joints locked, position task, circle near full stretch, pinv_sc damped projector form.
robot:
  urdf: package://example-robot-data/robots/talos_data/robots/talos_reduced.urdf
  base:
    joints: [torso_1_joint, torso_2_joint]
    stiffness: [1000.0, 4000.0]    # [N m/rad]: 17.8 and 42.3 rad/s (2.8, 6.7 Hz) at the start
    damping: [1.1, 1.9]            # [N m s/rad]: 1 % of critical
  locked_joints:                   # [rad]: standing, the right arm hanging, head ahead
    leg_left_1_joint: 0.0
    leg_left_2_joint: 0.0
    leg_left_3_joint: 0.0
    leg_left_4_joint: 0.0
    leg_left_5_joint: 0.0
    leg_left_6_joint: 0.0
    leg_right_1_joint: 0.0
    leg_right_2_joint: 0.0
    leg_right_3_joint: 0.0
    leg_right_4_joint: 0.0
    leg_right_5_joint: 0.0
    leg_right_6_joint: 0.0
    arm_right_1_joint: 0.0
    arm_right_2_joint: -0.2
    arm_right_3_joint: 0.0
    arm_right_4_joint: -0.5
    arm_right_5_joint: 0.0
    arm_right_6_joint: 0.0
    arm_right_7_joint: 0.0
    gripper_right_joint: 0.0
    gripper_left_joint: 0.0
    head_1_joint: 0.0
    head_2_joint: 0.0
  task:
    frame: gripper_left_base_link
    axes: [x, y, z]
initial:
  q: [0.0, 0.3, 0.0, -1.5, 0.0, 0.0, 0.0]   # [rad]; forearm ahead, gripper at (0.38, 0.39, 0.05) m
path:
  type: arc                        # horizontal circle through the start, centre 0.124 m ahead
  radius: 0.124                    # [m]
  start_angle_deg: 180             # the start seen from the centre: back towards the torso
  sweep_deg: 360
  direction: ccw
  plane: [x, y]
  duration: 5.0                    # [s]
  timing: smooth
gains:
  K: 10.0                          # [1/s], eq. (23)
  g_b: [35.0, 65.0]                # [N m s/rad], eq. (7): 31 and 34 % of critical damping
resolver:
  name: pinv_sc
  params:
    mode: damped                   # lam: the default, 0.2 of the start's coupling (lam_rel)
simulation:
  duration: 7.0                    # 5 s circle + 2 s holding the end point
  control_period: 0.001            # [s]
compare:                           # trep-pin compare recipes/talos_pinv_sc.yaml runs these
  resolvers:
    - pinv                         # eq. (22) without vibration suppression (Exp. 1)
    - pinv_sc                      # this recipe's resolver, as above
    - exact                        # the projector form of eq. (17) (unbounded near singularities)
    - qp                           # the default weights, from the arm's scales
