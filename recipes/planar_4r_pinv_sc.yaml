# A planar 4R arm (robots/planar_4r.urdf, no base of its own) mounted on a base that
# deflects along x and y: n = 4 joints, m = 2 task coordinates, k = 2 base coordinates,
# so J_vs = [J; H_bm] is square (4 x 4).  Eq. (22) with the sign-consistent damped b_b.
name: planar_4r_pinv_sc
description: >-
  Planar 4R on a two-direction compliant base, circle passing near full reach (kinematic singularity), pinv_sc with b_b = det/(det^2 + lam^2).
robot:
  urdf: ../robots/planar_4r.urdf   # the arm alone
  mount:                           # the compliant base it stands on (trep_pin.mount)
    axes: [x, y]                   # joints base_x, base_y; Δξ in this order
    stiffness: [200.0, 300.0]      # [N/m], or a 2 x 2 symmetric matrix
    damping: [0.4, 0.5]            # [N s/m]
    mass: 0.5                      # [kg] base mass (the arm's motor 1 is in link0: 0.25 kg)
    inertia: [1.0e-3, 1.0e-3, 1.0e-3]   # [kg m^2] about the base's centre of mass
    com: [0.0, 0.0, 0.0]           # [m] in the base frame
    pose: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}   # arm root (link0) in the base frame
    # max_deflection: [0.1, 0.1]   # [m] joint limits of base_x, base_y (default 0.1 m)
  task:
    frame: tip
    axes: [x, y]
initial:
  q_deg: [117, -40, -35, -25]      # tip at (0.085, 0.275) m, 0.288 m from joint 1
path:
  type: arc                        # full circle through the start, centre 0.08 m to -x:
  radius: 0.08                     # [m]; farthest point 0.355 m from joint 1 (reach 0.36 m)
  start_angle_deg: 0               # at about 1.5 s
  sweep_deg: 360
  direction: ccw
  duration: 6.0                    # [s]
  timing: linear
gains:
  K: 10.0                          # [1/s], eq. (23)
  g_b: 10.0                        # [N s/m] on each base coordinate, eq. (7)
resolver:
  name: pinv_sc
  params:
    mode: damped                   # lam: the default, 0.2 of the start's coupling (lam_rel)
simulation:
  duration: 8.0                    # 6 s circle + 2 s holding the end point
  control_period: 0.001            # [s]
compare:                           # trep-pin compare recipes/planar_4r_pinv_sc.yaml runs these
  resolvers:
    - pinv                         # eq. (22) without vibration suppression (Exp. 1)
    - pinv_sc                      # this recipe's resolver, as above
    - exact                        # eq. (17): J_vs^-1 (unbounded at algorithmic singularities)
    - qp                           # the default weights, from the arm's scales
