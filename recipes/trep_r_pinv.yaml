# Exp. 1 of the paper (Fig. 6): pseudoinverse tracking only, b_b = 0.
name: trep_r_pinv
description: >-
  TREP-R circle with J^+ v_ref and no vibration suppression.
robot:
  urdf: ../robots/trep_r.urdf
  base:
    joints: [base_x]          # stiffness 191 N/m, damping 0.33 N s/m from the URDF
  task:
    frame: tip
    axes: [x, y]
initial:
  q_deg: [139, -53, -60]      # the paper's start
path:
  type: arc                   # full circle through the start point, centre 0.08 m to -x
  radius: 0.08                # [m]
  start_angle_deg: 0
  sweep_deg: 360
  direction: ccw
  duration: 6.0               # [s]
  timing: linear              # constant arc rate q*_dot
gains:
  K: 10.0                     # [1/s], eq. (23)
  g_b: 10.0                   # [N s/m], eq. (7)
resolver:
  name: pinv
simulation:
  duration: 8.0               # 6 s circle + 2 s holding the end point
  control_period: 0.001       # [s], as in the paper
