# The density study (configs/experiments/density_models.yaml: Table I's worlds, CCGP-MP at
# delta = 1 %, the same start/goal pairs and seeds) with the linear robot's shipped model:
# configs/collect/linear.yaml (9600 pairs, labels swept_noise at the true state) and
# configs/train/exact_rbf.yaml (geometric mean, 1600 pairs fit the exact GP, the other 8000
# calibrate its conformal quantiles). Compare with density_models.yaml's constant-mean setups.
format_version: 1
seed: 0
world: ../worlds/density10.yaml
collect: ../collect/linear.yaml
train: ../train/exact_rbf.yaml
setups:
  - {name: shipped-10, world: ../worlds/density10.yaml}
  - {name: shipped-14, world: ../worlds/density14.yaml}
  - {name: shipped-18, world: ../worlds/density18.yaml}
  - {name: shipped-22, world: ../worlds/density22.yaml}
  - {name: shipped-26, world: ../worlds/density26.yaml}
  - {name: shipped-30, world: ../worlds/density30.yaml}
planners:
  - {name: CCGP-MP, planner: RRT, validator: {kind: certified}, time: 60.0}
  - {name: CCGP-MP*, planner: RRTstar, validator: {kind: certified}, time: 5.0}
  - {name: RRT*, planner: RRTstar, validator: {kind: geometric}, time: 5.0}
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
