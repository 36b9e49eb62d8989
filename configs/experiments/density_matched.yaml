# Table I's worlds planned by CCGP-MP with each world's own shipped model (density_shipped.yaml)
# and with the one scene model (density_scenes.yaml), at delta = 1 % and at 0.3 %: near
# obstacles, the own models put 0.14 % of test pairs below their 1 % bound and the scene model
# 0.12 % below its 0.3 % bound (docs/results.md 12.2), so 0.3 % compares the two at the risk
# the own models take. Make the scene model first:
#   ccgp collect configs/collect/scenes.yaml --out runs/scenes/data
#   ccgp train configs/train/scenes.yaml --data runs/scenes/data --out runs/scenes/model
format_version: 1
seed: 0
world: ../worlds/density10.yaml
collect: ../collect/linear.yaml
train: ../train/exact_rbf.yaml
setups:
  - {name: own-10, world: ../worlds/density10.yaml}
  - {name: own-14, world: ../worlds/density14.yaml}
  - {name: own-18, world: ../worlds/density18.yaml}
  - {name: own-22, world: ../worlds/density22.yaml}
  - {name: own-26, world: ../worlds/density26.yaml}
  - {name: own-30, world: ../worlds/density30.yaml}
  - {name: scenes-10, world: ../worlds/density10.yaml, model: ../../runs/scenes/model}
  - {name: scenes-14, world: ../worlds/density14.yaml, model: ../../runs/scenes/model}
  - {name: scenes-18, world: ../worlds/density18.yaml, model: ../../runs/scenes/model}
  - {name: scenes-22, world: ../worlds/density22.yaml, model: ../../runs/scenes/model}
  - {name: scenes-26, world: ../worlds/density26.yaml, model: ../../runs/scenes/model}
  - {name: scenes-30, world: ../worlds/density30.yaml, model: ../../runs/scenes/model}
planners:
  - {name: CCGP-MP, planner: RRT, validator: {kind: certified}, time: 60.0}
pair_sampling:
  start_mean: [-0.25, 10.0]
  start_std: 0.5
  goal_mean: [11.0, 0.0]
  goal_std: 0.5
  min_clearance: 0.5
  min_separation: 5.0
full: {pairs: 30, trials: 100, deltas: [0.01, 0.003]}
quick: {pairs: 1, trials: 10, deltas: [0.01]}
workers: 2
