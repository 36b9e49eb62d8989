# The planar 3-link arm in joint space: CCGP-MP with the forward-kinematics kernel against the
# RBF on joint angles (two setups, the same data), and RRT with a plain collision check, over
# random start/goal configurations.
format_version: 1
seed: 0
world: ../worlds/arm3_shelf.yaml
collect: ../collect/arm3.yaml
train: ../train/arm3_fk.yaml
robot:
  kind: arm
  urdf: planar_arm_3.urdf
  motion_noise: 0.001
  observation_noise: 0.0001
  control_limit: 0.1
  goal_tolerance: 0.05
setups:
  - {name: fk}
  - {name: rbf, train_set: [kernel=rbf]}
planners:
  - {name: CCGP-MP, planner: RRT, validator: {kind: certified}, time: 20.0}
  - {name: RRT, planner: RRT, validator: {kind: geometric}, time: 20.0}
waypoint_spacing: 0.1
pair_sampling: {min_clearance: 0.1, min_separation: 2.0}
full: {pairs: 30, trials: 100, deltas: [0.05, 0.01]}
quick: {pairs: 1, trials: 10, deltas: [0.05]}
workers: 2
