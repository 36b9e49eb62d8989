# CCGP-MP for the Dubins car: RRT in OMPL's DubinsStateSpace (turning radius = the robot's),
# the certified validator along each Dubins curve, delta = 5 %.
format_version: 1
seed: 0
world: ../worlds/random10.yaml
robot: {kind: dubins}
start: [0.5, 0.5, 0.0]
goal: [9.5, 9.5, 1.5708]
delta: 0.05
planner: RRT
time: 30.0
goal_threshold: 0.3
trials: 100
