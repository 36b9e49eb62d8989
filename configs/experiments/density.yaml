# The paper's density study (Table I): CCGP-MP (RRT, delta = 1 %) in 6 worlds of 10-30
# obstacles, 10 start/goal pairs each, start ~ N([-0.25, 10], 0.5^2), goal ~ N([11, 0], 0.5^2).
# Each world is a setup with its own 2000-pair dataset and exact GP.
format_version: 1
seed: 0
world: ../worlds/density10.yaml
collect: ../collect/random10.yaml
train: ../train/random10.yaml
setups:
  - {name: obstacles-10, world: ../worlds/density10.yaml}
  - {name: obstacles-14, world: ../worlds/density14.yaml}
  - {name: obstacles-18, world: ../worlds/density18.yaml}
  - {name: obstacles-22, world: ../worlds/density22.yaml}
  - {name: obstacles-26, world: ../worlds/density26.yaml}
  - {name: obstacles-30, world: ../worlds/density30.yaml}
planners:
  - {name: CCGP-MP, planner: RRT, validator: {kind: certified}, time: 60.0}
pair_sampling:
  start_mean: [-0.25, 10.0]
  start_std: 0.5
  goal_mean: [11.0, 0.0]
  goal_std: 0.5
  min_clearance: 0.5
  min_separation: 5.0
full: {pairs: 10, trials: 100, deltas: [0.01]}
quick: {pairs: 1, trials: 10, deltas: [0.01]}
workers: 2
