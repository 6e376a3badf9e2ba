# Kinova Jaco2 j2s6s200 (example-robot-data, `pip install 'trep-pin[robots]'`), a 6-joint arm
# whose joints 1, 4 and 6 are continuous (no position limits), on a light platform that
# deflects in two horizontal directions (x, y): n = 6 joints, position-only task (m = 3),
# k = 2.  k < n - m, so J_vs is 5 x 6 and the resolvers use the projector forms
# (docs/method.md, §3.6).  The end effector lies on joint 6's axis: that joint spins the
# hand without moving the end point or the base, the redundancy left after suppression
# (the rest posture weighs only joints with limits, so nothing turns it).  The joints are slow (0.63 rad/s for joints 1-3):
# the circle is small and reaches out to near full stretch, where the elbow reaches 93 % of
# its speed limit.
#
# On a base that also yaws (x, y, rz) no resolver suppresses the vibration: of the three
# self-motions only two reach the base (joint 6's spin does not), the yaw is left to the
# feedback's negative damping (docs/method.md, §2.4), and pinv, pinv_sc and qp all diverge.
name: kinova_pinv_sc
description: >-
  Kinova Jaco2 (continuous joints) on a compliant base (x, y), position task, circle near full stretch, pinv_sc damped projector form.
robot:
  urdf: package://example-robot-data/robots/kinova_description/robots/kinova.urdf
  mount:
    axes: [x, y]
    stiffness: [4000.0, 4000.0]    # [N/m]: 25.1 rad/s (4.0 Hz) with the 6.3 kg it carries
    damping: [3.2, 3.2]            # [N s/m]: 1 % of critical
    mass: 1.5                      # [kg] base plate
    inertia: [0.02, 0.02, 0.02]    # [kg m^2]
    plate: [0.3, 0.3, 0.03]        # [m] drawn under the arm (visual only)
  task:
    frame: j2s6s200_end_effector
    axes: [x, y, z]
initial:
  q: [-1.557, 4.221, 1.949, 0.009, 2.125, 0.0]   # [rad]; end effector at (0.85, 0, 0.35) m
path:
  type: arc                        # horizontal circle through the start, centre 0.045 m out
  radius: 0.045                    # [m]
  start_angle_deg: 180             # the start seen from the centre: back towards the base
  sweep_deg: 360
  direction: ccw
  plane: [x, y]
  duration: 5.0                    # [s]
  timing: smooth
gains:
  K: 10.0                          # [1/s], eq. (23)
  g_b: 95.0                        # [N s/m], eq. (7), on each base coordinate: 30 % of critical
resolver:
  name: pinv_sc
  params:
    mode: damped                   # lam: the default, 0.2 of the start's coupling (lam_rel)
simulation:
  duration: 7.0                    # 5 s circle + 2 s holding the end point
  control_period: 0.001            # [s]
compare:                           # trep-pin compare recipes/kinova_pinv_sc.yaml runs these
  resolvers:
    - pinv                         # eq. (22) without vibration suppression (Exp. 1)
    - pinv_sc                      # this recipe's resolver, as above
    - exact                        # the projector form of eq. (17) (unbounded near singularities)
    - qp                           # the default weights, from the arm's scales
