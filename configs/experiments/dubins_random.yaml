# The paper's Fig. 4: the Dubins car, CCGP-MP* (RRT* + certified validator along Dubins curves)
# against RRT* with a plain collision check, over random start/goal poses in a random world.
format_version: 1
seed: 0
world: ../worlds/random10.yaml
collect: ../collect/dubins.yaml
train: ../train/dubins.yaml
robot: {kind: dubins}
planners:
  - {name: CCGP-MP*, planner: RRTstar, validator: {kind: certified}, time: 10.0}
  - {name: RRT*, planner: RRTstar, validator: {kind: geometric}, time: 10.0}
goal_threshold: 0.3
pair_sampling: {min_clearance: 0.5, min_separation: 5.0}
full: {pairs: 40, trials: 100, deltas: [0.05]}
quick: {pairs: 1, trials: 10, deltas: [0.05]}
workers: 2
