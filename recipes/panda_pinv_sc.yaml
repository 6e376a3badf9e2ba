# Franka Emika Panda (example-robot-data, `pip install 'trep-pin[robots]'`) on a base that
# deflects along x, like a stiff mobile platform: n = 7 joints, the full 6-D pose of the hand
# (m = 6), k = 1 base coordinate, so J_vs = [J; H_bm] is square (7 x 7).  The fingers are
# locked.  The hand draws a circle in the x-z plane that reaches out to 8 mm short of
# full stretch (kinematic singularity), holding its orientation; eq. (22) with the
# sign-consistent damped b_b.
name: panda_pinv_sc
description: >-
  Franka Panda on a compliant base (x), 6-D pose, circle near full stretch, pinv_sc with b_b = det/(det^2 + lam^2).
robot:
  urdf: package://example-robot-data/robots/panda_description/urdf/panda.urdf
  locked_joints:
    panda_finger_joint1: 0.02      # [m] (panda_finger_joint2 mimics it)
  mount:
    axes: [x]
    stiffness: 2.0e+4              # [N/m]: 29.8 rad/s (4.7 Hz) with the 22.5 kg it carries
    damping: 13.0                  # [N s/m]: 1 % of critical
    mass: 5.0                      # [kg] base plate
    inertia: [0.05, 0.05, 0.05]    # [kg m^2]
    plate: [0.5, 0.5, 0.04]        # [m] drawn under the arm (visual only)
  task:
    frame: panda_hand_tcp
    axes: [x, y, z, rx, ry, rz]
initial:
  q: [0.785, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785]   # [rad]; arm turned 45 deg, hand pointing down
path:
  type: arc                        # horizontal circle through the start, centre 0.14 m out
  radius: 0.14                     # [m]; farthest point 0.28 m out, 1.2 cm short of full reach
  start_angle_deg: 225             # the start seen from the centre: back along the arm (45 deg)
  sweep_deg: 360
  direction: ccw
  plane: [x, y]
  duration: 5.0                    # [s]
  timing: smooth
  orientation: {type: hold}
gains:
  K: 10.0                          # [1/s], eq. (23)
  g_b: 400.0                       # [N s/m], eq. (7): 30 % of critical damping
resolver:
  name: pinv_sc
  params:
    mode: damped                   # lam: the default, 0.2 of the start's coupling (lam_rel)
simulation:
  duration: 7.0                    # 5 s circle + 2 s holding the end point
  control_period: 0.001            # [s]
compare:                           # trep-pin compare recipes/panda_pinv_sc.yaml runs these
  resolvers:
    - pinv                         # eq. (22) without vibration suppression (Exp. 1)
    - pinv_sc                      # this recipe's resolver, as above
    - exact                        # eq. (17): J_vs^-1 (unbounded at algorithmic singularities)
    - qp                           # the default weights, from the arm's scales
