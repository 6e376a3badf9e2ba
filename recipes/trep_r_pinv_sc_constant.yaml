# Exp. 2 with the paper's literal choice, a constant b_b.
name: trep_r_pinv_sc_constant
description: >-
  TREP-R circle with eq. (22) and constant b_b. With the SI sign conventions of trep-pin, det J_vs is negative on most of the path, so b_b < 0 injects damping there; where det J_vs changes sign the injected damping changes sign too.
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
  b_b: -5000.0                # [1/(kg m^3)]; injected damping is b_b det(J_vs) g_b
resolver:
  name: pinv_sc
  params:
    mode: constant
simulation:
  duration: 8.0               # 6 s circle + 2 s holding the end point
  control_period: 0.001       # [s], as in the paper
