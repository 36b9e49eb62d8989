# The paper's indoor study: one start/goal pair in the floor plan (bedroom -> kitchen, through
# two doorways), 500 executions per planner: RRT* against CCGP-MP* at delta = 5 %, with the
# histogram of every execution's minimum distance.
format_version: 1
seed: 0
world: ../worlds/indoor.yaml
collect: ../collect/dubins.yaml
train: ../train/dubins.yaml
robot: {kind: dubins}
planners:
  - {name: CCGP-MP*, planner: RRTstar, validator: {kind: certified}, time: 30.0}
  - {name: RRT*, planner: RRTstar, validator: {kind: geometric}, time: 30.0}
goal_threshold: 0.3
record_min_distances: true
pair_sampling:
  start_mean: [2.0, 7.0, -1.5708]
  start_std: 0.0
  goal_mean: [9.5, 4.5, 0.0]
  goal_std: 0.0
  min_clearance: 0.3
  min_separation: 2.0
full: {pairs: 1, trials: 500, deltas: [0.05]}
quick: {pairs: 1, trials: 20, deltas: [0.05]}
workers: 1
