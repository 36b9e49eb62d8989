# CCGP-MP for the 7-DoF arm: RRT in joint space with the certified validator.
format_version: 1
seed: 0
world: ../worlds/arm7_table.yaml
start: [-2.5, 0.9, 0.0, 0.9, 0.0, 0.3, 0.0]   # joint angles, rad (the tip low, behind)
goal: [1.5, 0.3, 0.0, 0.9, 0.0, 0.3, 0.0]    # the tip high on the left; the straight line hits the post
delta: 0.05                 # with the geometric mean and swept labels (docs/results.md, section 9)
planner: RRT
time: 30.0
goal_threshold: 0.05
validator: {kind: certified}
robot:
  kind: arm
  urdf: arm_7dof.urdf
  motion_noise: 0.001
  observation_noise: 0.0001
  control_limit: 0.1
  goal_tolerance: 0.05
waypoint_spacing: 0.1
trials: 100
