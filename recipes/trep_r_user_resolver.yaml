# A resolver written outside trep-pin (examples/transpose_resolver.py), named by file path.
name: trep_r_user_resolver
description: >-
  TREP-R circle with a user-defined resolver: J^+ v_ref plus the transpose
  suppression term beta P H_bm^T g_b dxi, loaded from examples/.
robot:
  urdf: ../robots/trep_r.urdf
  base:
    joints: [base_x]
  task:
    frame: tip
    axes: [x, y]
initial:
  q_deg: [139, -53, -60]
path:
  type: arc
  radius: 0.08
  start_angle_deg: 0
  sweep_deg: 360
  direction: ccw
  duration: 6.0
  timing: linear
gains:
  K: 10.0
  g_b: 10.0
resolver:
  name: ../examples/transpose_resolver.py:TransposeSuppression
  params:
    beta: 3.0e4
simulation:
  duration: 8.0
  control_period: 0.001
