# The indoor flat with the random-world recipe: 2000 pairs and an exact GP. With the paper's
# constant mean the GP smooths its 1 m doorways shut (configs/experiments/indoor.yaml needs
# 10,000 pairs and SGPR); with the geometric prior mean it only models what the noise adds to
# the map. The bedroom -> kitchen query of indoor.yaml, CCGP-MP* (delta = 5 %) and RRT* for 30 s,
# 500 executions per path.
format_version: 1
seed: 0
world: ../worlds/indoor.yaml
collect: ../collect/dubins.yaml
train: ../train/dubins.yaml
robot: {kind: dubins}
setups:
  - {name: constant, train_set: [prior_mean=constant, calibration=none]}
  - name: geometric
    collect_set: [label=state]
    train_set: [prior_mean=geometric, calibration=conformal]
  - name: geometric-swept
    collect_set: [label=swept]
    train_set: [prior_mean=geometric, calibration=conformal]
  - name: geometric-swept-noise
    collect_set: [label=swept_noise]
    train_set: [prior_mean=geometric, calibration=conformal]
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
