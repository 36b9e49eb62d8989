# CCGP-MP* for the Dubins car in the indoor floor plan (bedroom -> kitchen), delta = 5 %.
# Use the model that `ccgp evaluate configs/experiments/indoor.yaml` trains (DIR/main/model).
format_version: 1
seed: 0
world: ../worlds/indoor.yaml
robot: {kind: dubins}
start: [2.0, 7.0, -1.5708]
goal: [9.5, 4.5, 0.0]
delta: 0.05
planner: RRTstar
time: 30.0
goal_threshold: 0.3
trials: 100
