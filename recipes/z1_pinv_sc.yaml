# Unitree Z1 (example-robot-data, `pip install 'trep-pin[robots]'`), a small 6-joint arm of
# 5.2 kg, on a pedestal that tilts about x and y (two rotational compliant coordinates, loaded
# by gravity): n = 6 joints, position-only task (m = 3), k = 2.  k < n - m, so J_vs is 5 x 6
# and the resolvers use the projector forms (docs/method.md, §3.6); the redundancy left after
# tracking and suppression holds a rest posture.  The gripper is locked.  The run starts at
# the static tilt under the arm's weight.  The gripper draws a horizontal circle that reaches
# out to near full stretch.
#
# The start bends the wrist down (joint4 = 1 rad): there the self-motions reach both tilts
# (singular values of H_bm N 0.064 and 0.048 kg m^2).  With the wrist straight the tilt about
# y is reached only by swinging the light wrist (0.015 kg m^2, and a quarter of that once the
# self-motion has drifted), less than the default lam takes up, and the feedback's negative
# damping (docs/method.md, §2.4) wins there.
name: z1_pinv_sc
description: >-
  Unitree Z1 on a pedestal tilting about x and y, position task, circle near full stretch, pinv_sc damped projector form.
robot:
  urdf: package://example-robot-data/robots/z1_description/urdf/z1.urdf
  locked_joints:
    jointGripper: 0.0              # [rad] closed
  mount:
    axes: [rx, ry]
    stiffness: [600.0, 1000.0]     # [N m/rad]: 40.5 and 37.5 rad/s (6.4, 6.0 Hz) at the start
    damping: [0.3, 0.53]           # [N m s/rad]: 1 % of critical
    mass: 2.0                      # [kg] pedestal top
    inertia: [0.01, 0.01, 0.01]    # [kg m^2]
    plate: [0.2, 0.2, 0.03]        # [m] drawn under the arm (visual only)
  task:
    frame: gripperStator
    axes: [x, y, z]
initial:
  q: [0.0, 1.95, -1.5, 1.0, 0.0, 0.0]   # [rad]; wrist bent down, gripper at (0.37, 0, 0.21) m
path:
  type: arc                        # horizontal circle through the start, centre 0.18 m out
  radius: 0.18                     # [m]; the far point about 1 cm short of full stretch
  start_angle_deg: 180             # the start seen from the centre: back towards the base
  sweep_deg: 360
  direction: ccw
  plane: [x, y]
  duration: 5.0                    # [s]
  timing: smooth
gains:
  K: 10.0                          # [1/s], eq. (23)
  g_b: [10.0, 18.0]                # [N m s/rad], eq. (7): 34 % of critical damping
resolver:
  name: pinv_sc
  params:
    mode: damped                   # lam: the default, 0.2 of the start's coupling (lam_rel)
simulation:
  duration: 7.0                    # 5 s circle + 2 s holding the end point
  control_period: 0.001            # [s]
compare:                           # trep-pin compare recipes/z1_pinv_sc.yaml runs these
  resolvers:
    - pinv                         # eq. (22) without vibration suppression (Exp. 1)
    - pinv_sc                      # this recipe's resolver, as above
    - exact                        # the projector form of eq. (17) (unbounded near singularities)
    - qp                           # the default weights, from the arm's scales
