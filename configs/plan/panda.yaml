# CCGP-MP for the MotionBenchMaker Panda: RRTConnect in joint space with the certified validator
# (as benchmarks/mbm.py plans MBM; RRT finds no path to MBM's grasps in 30 s). The start and goal
# here are the MBM "ready" pose and a pose above the box; a MoveIt request replaces them:
# --request ../worlds/mbm/box_request0001.yaml (the fetched problems: `ccgp mbm fetch`).
format_version: 1
seed: 0
world: ../worlds/mbm_box_0001.yaml
start: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
goal: [0.0, -0.3, 0.0, -1.8, 0.0, 1.571, 0.785]
delta: 0.05
planner: RRTConnect
# Step size (rad). OMPL's default, a fifth of the joint box's diagonal (2.7 rad), sends long edges
# into the shelves that fail whole: at 3 mrad four bookshelf problems used up 30 s with it
# (docs/results.md, section 11).
range: 0.5
time: 30.0
goal_threshold: 0.05
validator: {kind: certified}
robot:
  kind: arm
  urdf: panda/panda_spherized.urdf
  srdf: panda/panda.srdf
  group: panda_arm
  self_collision: true
  motion_noise: 0.001
  observation_noise: 0.0001
  control_limit: 0.1
  goal_tolerance: 0.05
waypoint_spacing: 0.1
trials: 100
