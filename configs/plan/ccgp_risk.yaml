# CCGP-MP to a path budget: RRT with the certified validator, planned so that the model's bound
# on the whole execution's collision probability is at most `risk` (risk allocation over the
# per-state delta), then verified by up to 1000 executions in the true world; a path whose
# verification fails is not returned (required), the bound's target shrinks and it replans.
# The bound uses the GP's Gaussian per-step probabilities: with the calibrated ones (the
# default) no path in this world is bounded by 5 % (docs/results.md, 10.3); the Gaussian ones
# can be optimistic, which the verification catches. The model should label the event an
# execution counts: collect with `--set label=swept` (make demo does).
format_version: 1
seed: 0
world: ../worlds/demo.yaml
start: [0.5, 0.5]
goal: [9.5, 9.5]
risk: 0.05
risk_model: gaussian
planner: RRT
time: 10.0
goal_threshold: 0.05
validator: {kind: certified}
verify: {trials: 1000, confidence: 0.95, required: true}
trials: 100
field_resolution: 120
