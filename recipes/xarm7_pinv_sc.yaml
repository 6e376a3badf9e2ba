# UFactory xArm7 (example-robot-data, `pip install 'trep-pin[robots]'`) on a pedestal that
# tilts about y (one rotational compliant coordinate, loaded by gravity): n = 7 joints, the
# full 6-D pose of the end effector (m = 6), k = 1, so J_vs is square (7 x 7).  The run
# starts at the static tilt under the arm's weight.  The end effector draws a horizontal
# circle that reaches out to near full stretch, holding its orientation.
name: xarm7_pinv_sc
description: >-
  xArm7 on a tilting compliant pedestal (ry), 6-D pose, circle near full stretch, pinv_sc with b_b = det/(det^2 + lam^2).
robot:
  urdf: package://example-robot-data/robots/xarm_description/urdf/xarm7.urdf
  mount:
    axes: [ry]
    stiffness: 5000.0              # [N m/rad]
    damping: 2.0                   # [N m s/rad]
    mass: 5.0                      # [kg] pedestal top
    inertia: [0.05, 0.05, 0.05]    # [kg m^2]
    plate: [0.3, 0.3, 0.04]        # [m] drawn under the arm (visual only)
  task:
    frame: link_eef
    axes: [x, y, z, rx, ry, rz]
initial:
  q: [0.785, -0.3, 0.0, 1.6, 0.0, 1.9, 0.0]   # [rad]; end effector pointing down
path:
  type: arc                        # horizontal circle through the start, centre 0.08 m out
  radius: 0.08                     # [m]
  start_angle_deg: 225             # the start seen from the centre: back along the arm
  sweep_deg: 360
  direction: ccw
  plane: [x, y]
  duration: 5.0                    # [s]
  timing: smooth
  orientation: {type: hold}
gains:
  K: 10.0                          # [1/s], eq. (23)
  g_b: 100.0                       # [N m s/rad], eq. (7)
resolver:
  name: pinv_sc
  params:
    mode: damped                   # lam: the default, 0.2 of the start's coupling (lam_rel)
simulation:
  duration: 7.0                    # 5 s circle + 2 s holding the end point
  control_period: 0.001            # [s]
compare:                           # trep-pin compare recipes/xarm7_pinv_sc.yaml runs these
  resolvers:
    - pinv                         # eq. (22) without vibration suppression (Exp. 1)
    - pinv_sc                      # this recipe's resolver, as above
    - exact                        # eq. (17): J_vs^-1 (unbounded at algorithmic singularities)
    - qp                           # the default weights, from the arm's scales
