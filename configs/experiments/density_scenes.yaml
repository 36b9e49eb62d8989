# The density study with one model for all six worlds: the scene-independent model of
# configs/collect/scenes.yaml + configs/train/scenes.yaml (fitted in 10 other random worlds,
# no collection in these), against density_shipped.yaml's model per world (the same pairs,
# seeds and planners). Make the model first:
#   ccgp collect configs/collect/scenes.yaml --out runs/scenes/data
#   ccgp train configs/train/scenes.yaml --data runs/scenes/data --out runs/scenes/model
format_version: 1
seed: 0
world: ../worlds/density10.yaml
collect: ../collect/linear.yaml   # unused: every setup names its model
train: ../train/exact_rbf.yaml
setups:
  - {name: scenes-10, world: ../worlds/density10.yaml, model: ../../runs/scenes/model}
  - {name: scenes-14, world: ../worlds/density14.yaml, model: ../../runs/scenes/model}
  - {name: scenes-18, world: ../worlds/density18.yaml, model: ../../runs/scenes/model}
  - {name: scenes-22, world: ../worlds/density22.yaml, model: ../../runs/scenes/model}
  - {name: scenes-26, world: ../worlds/density26.yaml, model: ../../runs/scenes/model}
  - {name: scenes-30, world: ../worlds/density30.yaml, model: ../../runs/scenes/model}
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
