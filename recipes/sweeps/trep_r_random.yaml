# 10 000 random variations of Exp. 2 (Fig. 7): gains, base stiffness, start perturbation and sensor noise.
name: trep_r_sweep_random
description: >-
  TREP-R circle with eq. (22), pinv_sc with the sign-consistent damped b_b, 10 000 runs with the feedback gain K, the suppression gain g_b, the base stiffness, the base's start deflection and the deflection sensor's noise drawn at random. Run it with trep-pin sweep (lockstep batches of up to 64 runs per worker); trep-pin run runs the base point.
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
resolver:
  name: pinv_sc
  params:
    mode: damped
    lam: 3.0e-5               # [kg m^3]; |det J_vs| is up to ~4e-4 on this path
simulation:
  duration: 8.0               # 6 s circle + 2 s holding the end point
  control_period: 0.001       # [s], as in the paper
  start_tolerance: 0.005      # [m]: the tip starts up to 3 mm off the path (initial.xi_offset)
sweep:
  mode: random
  samples: 10000
  seed: 0
  max_points: 10000
  metric: rms_xi_last_2s      # [m] base deflection, RMS over the last 2 s
  colour_scale: log
  parameters:
    gains.g_b: {range: [0, 40]}                       # [N s/m]
    robot.base.stiffness: {range: [100, 400], scale: log}   # [N/m]
    gains.K: {range: [5, 20]}                          # [1/s]
    initial.xi_offset: {values: [[-0.003], [-0.0015], [0.0], [0.0015], [0.003]]}  # [m]
    simulation.sensor_noise.deflection: {range: [0, 2.0e-4]}  # [m], standard deviation
    simulation.sensor_noise.seed: {values: [0, 1, 2, 3, 4, 5, 6, 7]}
