# The paper's indoor study: one start/goal pair in the floor plan (bedroom -> kitchen, through
# two doorways), 500 executions per planner: RRT* against CCGP-MP* at delta = 5 %, with the
# histogram of every execution's minimum distance. The flat needs more data than the random
# worlds: 10,000 pairs and SGPR with 800 inducing points resolve its 1 m doorways.
format_version: 1
seed: 0
world: ../worlds/indoor.yaml
collect: ../collect/dubins.yaml
train: ../train/dubins.yaml
robot: {kind: dubins}
setups:
  - name: main
    collect_set: [samples=10000, shard_size=2500, workers=2]
    train_set: [model=sgpr, inducing_points=800, learning_rate=0.05]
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
