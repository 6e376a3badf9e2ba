# Vibration suppression of eq. (22) over the gains g_b x b_b: 15 x 14 = 210 runs of the paper's circle.
name: trep_r_sweep_gains
description: >-
  TREP-R circle with eq. (22), pinv_sc in mode proportional (b_b det J_vs), swept over g_b and b_b, negative and positive. The injected damping is b_b det(J_vs)^2 g_b: it damps for b_b > 0 whatever the sign of det J_vs, pumps for b_b < 0, and too large a product destabilises the servo loop. Run it with trep-pin sweep; trep-pin run runs the base point (g_b = 10, b_b = 1e8).
robot:
  urdf: ../../robots/trep_r.urdf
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
  b_b: 1.0e+8                 # [1/(kg^2 m^6)]; injected damping b_b det(J_vs)^2 g_b
resolver:
  name: pinv_sc
  params:
    mode: proportional        # b_b of eq. (22) is b_b det J_vs: the same sign on the whole path
simulation:
  duration: 8.0               # 6 s circle + 2 s holding the end point
  control_period: 0.001       # [s], as in the paper
sweep:
  mode: grid
  metric: rms_xi_last_2s      # [m] base deflection, RMS over the last 2 s
  colour_scale: log
  parameters:
    gains.g_b: {range: [0, 35], num: 15}      # [N s/m], step 2.5
    gains.b_b:                                # [1/(kg^2 m^6)]; |det J_vs| is up to ~4e-4 kg m^3
      values: [-1.0e+8, -3.0e+7, -1.0e+7, -3.0e+6, 0, 3.0e+6, 1.0e+7, 2.0e+7, 3.0e+7, 5.0e+7, 1.0e+8, 2.0e+8, 3.0e+8, 5.0e+8]
