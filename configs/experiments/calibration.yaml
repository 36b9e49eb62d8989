# Calibration: predicted P(d < 0) at the waypoints of planned paths against the collision
# frequency seen in executions, with the distance labelled at the estimate (the paper) or at
# the true state. RRT's paths (no chance constraint) reach higher predicted probabilities
# than CCGP-MP's, so the diagram spans more of [0, 1].
format_version: 1
seed: 0
world: ../worlds/random10.yaml
collect: ../collect/random10.yaml
train: ../train/random10.yaml
setups:
  - {name: label-estimate, collect_set: [label_state=estimate]}
  - {name: label-true, collect_set: [label_state=true]}
planners:
  - {name: CCGP-MP, planner: RRT, validator: {kind: certified}, time: 5.0}
  - {name: RRT, planner: RRT, validator: {kind: geometric}, time: 5.0}
calibration: true
pair_sampling: {min_clearance: 0.5, min_separation: 5.0}
full: {pairs: 50, trials: 100, deltas: [0.05, 0.2]}
quick: {pairs: 2, trials: 10, deltas: [0.2]}
workers: 2
