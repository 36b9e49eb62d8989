# CCGP-MP to a path budget: RRT with the certified validator, planned so that the model's bound
# on the whole execution's collision probability is at most `risk` (risk allocation over the
# per-state delta), then verified by 1000 executions in the true world. The model should label
# the event an execution counts: collect with `--set label=swept` (make demo does).
format_version: 1
seed: 0
world: ../worlds/demo.yaml
start: [0.5, 0.5]
goal: [9.5, 9.5]
risk: 0.15                 # the demo world allows no path the model bounds by 5 % (docs/results.md, 10)
planner: RRT
time: 10.0
goal_threshold: 0.05
validator: {kind: certified}
verify: {trials: 1000, confidence: 0.95}
trials: 100
field_resolution: 120
