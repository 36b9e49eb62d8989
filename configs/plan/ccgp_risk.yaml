# CCGP-MP to a path budget: RRT with the certified validator, planned so that the whole
# execution's collision probability is at most `risk` (risk allocation over the per-state
# delta). The path risk is estimated by executions in the world (risk_model: auto is
# monte_carlo for the linear robot), and those executions verify it: each path a round plans
# gets up to 20,000 fresh compiled executions (four looks, stopping once the verdict is clear;
# about 4 ms a thousand here), their Clopper-Pearson upper bound at 1 - 5 % / risk_rounds,
# Bonferroni over the looks, so the shortest path within the budget holds it at 95 % over every
# path tried. RRT finds this world's paths in well under a second, so a round that finds none
# stops after 1 s.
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
verify: {trials: 20000, confidence: 0.95, required: true}
trials: 1000
field_resolution: 120
