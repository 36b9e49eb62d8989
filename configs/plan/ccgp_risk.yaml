# CCGP-MP to a path budget: RRT with the certified validator, planned so that the whole
# execution's collision probability is at most `risk` (risk allocation over the per-state
# delta). The path risk is estimated by executions in the world (risk_model: auto is
# monte_carlo for the linear robot: 1000 to 4000 compiled executions, their upper bound at
# 95 %, Bonferroni-corrected over the looks); then up to 1000 fresh executions verify the
# chosen path, and a path whose verification fails is not returned (required). RRT finds this
# world's paths in well under a second, so a round that finds none stops after 1 s.
format_version: 1
seed: 0
world: ../worlds/demo.yaml
start: [0.5, 0.5]
goal: [9.5, 9.5]
risk: 0.05
planner: RRT
time: 1.0
goal_threshold: 0.05
validator: {kind: certified}
verify: {trials: 1000, confidence: 0.95, required: true}
trials: 1000
field_resolution: 120
