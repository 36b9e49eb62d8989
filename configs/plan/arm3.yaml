# CCGP-MP for the planar 3-link arm: RRT in joint space with the certified validator.
format_version: 1
seed: 0
world: ../worlds/arm3_shelf.yaml
start: [0.0, 0.3, 0.3]      # joint angles, rad
goal: [3.0, 0.3, 0.3]
delta: 0.05
planner: RRT
time: 20.0
goal_threshold: 0.05
validator: {kind: certified}
robot:
  kind: arm
  urdf: planar_arm_3.urdf
  motion_noise: 0.001
  observation_noise: 0.0001
  control_limit: 0.1
  goal_tolerance: 0.05
waypoint_spacing: 0.1
trials: 100
