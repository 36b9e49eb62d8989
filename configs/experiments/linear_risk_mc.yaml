# Path-level risk with the default estimator (docs/results.md, section 10.7): linear_risk's
# world, data, model and pairs, with every path's risk estimated by executions in the world
# (risk_model: auto is monte_carlo for the linear robot). The budgeted planner allocates its
# per-state delta to Δ = 1 % from that estimate, each path it estimates verified by its own
# up to 20,000 fresh executions (budget.py: 95 % over the rounds' paths); LQG-MP and the per-state CCGP-MP* at two deltas give the other paths
# whose estimates are checked against 1000 observed executions each.
# Run: ccgp evaluate configs/experiments/linear_risk_mc.yaml --out runs/linear_risk_mc
format_version: 1
seed: 0
world: ../worlds/random10.yaml
collect: ../collect/linear.yaml
train: ../train/exact_rbf.yaml
setups:
  - {name: swept, collect_set: [label=swept]}
planners:
  - {name: "CCGP-MP* (risk)", planner: RRTstar, validator: {kind: certified}, edges: 500,
     time: 20.0, budgeted: true, risk_rounds: 4,
     verify: {trials: 20000, confidence: 0.95, required: true}}
  - {name: CCGP-MP*, planner: RRTstar, validator: {kind: certified}, edges: 500, time: 20.0}
  - {name: LQG-MP, method: lqg_mp, planner: RRT, candidates: 100, time: 1.0}
full: {pairs: 200, trials: 1000, deltas: [0.01, 0.05], risks: [0.01]}
quick: {pairs: 2, trials: 20, deltas: [0.05], risks: [0.01], candidates: 3}
# linear_risk's pairs: 1.25 m from obstacles, >= 5 m apart (configs/experiments/linear_risk.yaml).
pair_sampling: {min_clearance: 1.25, min_separation: 5.0}
workers: 1
