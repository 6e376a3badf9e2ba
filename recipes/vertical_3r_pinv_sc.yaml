# TREP-R turned upright (robots/vertical_3r.urdf): the arm moves in the vertical x-z plane,
# on a base that deflects along x, and its servos hold it against gravity (feed-forward).
# The paper's circle, drawn in the x-z plane, with eq. (22) and the sign-consistent b_b.
name: vertical_3r_pinv_sc
description: >-
  Vertical 3R arm on a compliant base (x), circle in the x-z plane under gravity, pinv_sc with b_b = det/(det^2 + lam^2).
robot:
  urdf: ../robots/vertical_3r.urdf
  base:
    joints: [base_x]          # stiffness 191 N/m, damping 0.33 N s/m from the URDF
  task:
    frame: tip
    axes: [x, z]
initial:
  q_deg: [139, -53, -60]      # the TREP-R start, in the x-z plane (arm above the base)
path:
  type: arc                   # full circle through the start point, centre 0.08 m to -x
  radius: 0.08                # [m]
  start_angle_deg: 0
  sweep_deg: 360
  direction: ccw              # counter-clockwise seen from -y (x right, z up)
  plane: [x, z]
  duration: 6.0               # [s]
  timing: linear
gains:
  K: 10.0                     # [1/s], eq. (23)
  g_b: 10.0                   # [N s/m], eq. (7)
resolver:
  name: pinv_sc
  params:
    mode: damped                   # lam: the default, 0.2 of the start's coupling (lam_rel)
simulation:
  duration: 8.0               # 6 s circle + 2 s holding the end point
  control_period: 0.001       # [s]
