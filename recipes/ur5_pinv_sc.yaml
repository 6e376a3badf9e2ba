# Universal Robots UR5 (example-robot-data, `pip install 'trep-pin[robots]'`) on a base that
# deflects in two horizontal directions (x, y), like a mobile platform on soft wheels:
# n = 6 joints, position-only task (m = 3), k = 2 base coordinates.  k < n - m, so
# J_vs = [J; H_bm] is 5 x 6 and the resolvers use the projector forms (docs/method.md,
# §3.6).  The tool draws a horizontal circle that reaches out to near full
# stretch (kinematic singularity); eq. (22) with the damped projector form.
name: ur5_pinv_sc
description: >-
  UR5 on a compliant base (x, y), position task, circle near full stretch, pinv_sc damped projector form.
robot:
  urdf: package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf
  mount:
    axes: [x, y]
    stiffness: [2.0e+4, 2.0e+4]    # [N/m]
    damping: [13.0, 13.0]          # [N s/m]: about 1 % of critical
    mass: 5.0                      # [kg] base plate
    inertia: [0.05, 0.05, 0.05]    # [kg m^2]
    plate: [0.5, 0.5, 0.04]        # [m] drawn under the arm (visual only)
  task:
    frame: tool0
    axes: [x, y, z]
initial:
  q: [0.0, -1.2, 1.6, -1.97, -1.57, 0.0]   # [rad]; tool at (0.61, 0.11, 0.25) m
path:
  type: arc                        # horizontal circle through the start, centre 0.15 m out
  radius: 0.15                     # [m]
  start_angle_deg: 190.1           # the start seen from the centre: back towards the base
  sweep_deg: 360
  direction: ccw
  plane: [x, y]
  duration: 5.0                    # [s]
  timing: smooth
gains:
  K: 10.0                          # [1/s], eq. (23)
  g_b: 400.0                       # [N s/m], eq. (7), on each base coordinate
resolver:
  name: pinv_sc
  params:
    mode: damped                   # lam: the default, 0.2 of the start's coupling (lam_rel)
simulation:
  duration: 7.0                    # 5 s circle + 2 s holding the end point
  control_period: 0.001            # [s]
compare:                           # trep-pin compare recipes/ur5_pinv_sc.yaml runs these
  resolvers:
    - pinv                         # eq. (22) without vibration suppression (Exp. 1)
    - pinv_sc                      # this recipe's resolver, as above
    - exact                        # eq. (17): J_vs^-1 (unbounded at algorithmic singularities)
    - qp                           # the default weights, from the arm's scales
