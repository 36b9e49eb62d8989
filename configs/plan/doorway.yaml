# CCGP-MP through the 2 m door of configs/worlds/doorway.yaml at delta = 1 % (train with
# configs/train/exact_rbf.yaml --set world=../worlds/doorway.yaml: the geometric prior mean).
format_version: 1
seed: 0
world: ../worlds/doorway.yaml
start: [3.0, 2.0]
goal: [7.0, 8.0]
delta: 0.01
planner: RRT
time: 20.0
goal_threshold: 0.05
validator: {kind: certified}
device: cpu
field_resolution: 120
