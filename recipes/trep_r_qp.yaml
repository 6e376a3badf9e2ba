# Quadratic program (quadprog): weighted tracking and vibration suppression under joint limits.
name: trep_r_qp
description: >-
  TREP-R circle with the QP resolver.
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
  name: qp
  params:
    w_track: 1.0
    w_vs: 1.0
    epsilon: 1.0e-6
    suppression: total        # eq. (7) on the whole motion (the default, added: on top of J+ v_ref)
simulation:
  duration: 8.0               # 6 s circle + 2 s holding the end point
  control_period: 0.001       # [s], as in the paper
