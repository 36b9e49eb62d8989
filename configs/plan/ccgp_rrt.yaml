# CCGP-MP: RRT with the chance-constrained validator, delta = 5 %.
format_version: 1
seed: 0
world: ../worlds/demo.yaml
start: [0.5, 0.5]
goal: [9.5, 9.5]
delta: 0.05
planner: RRT
time: 10.0
goal_threshold: 0.05
validator: {kind: certified, tol: 1.0e-6}   # or {kind: dense, spacing: 0.02}, {kind: shgo}
variance: predictive       # latent + noise, as the paper's GPy code
device: cpu
field_resolution: 120
