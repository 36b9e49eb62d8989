# Planning to a path budget with verification (docs/results.md, section 10.2): CCGP-MP (RRT,
# certified) plans to risk 5 % by risk allocation to the calibrated Boole bound (10.2's
# estimator; the default, executions, verifies as it estimates), then 1000 executions in the
# true world verify each path; a path whose 95 % Clopper-Pearson upper bound exceeds 5 % is
# replanned tighter (verify.required). Its planning time counts every round and every verification. Then 1000
# further executions (their own seed) measure the returned path.
# Run: ccgp evaluate configs/experiments/linear_verify.yaml --out runs/linear_verify
format_version: 1
seed: 0
world: ../worlds/random10.yaml
collect: ../collect/linear.yaml
train: ../train/exact_rbf.yaml
setups:
  - {name: random10, collect_set: [label=swept]}
  - {name: obstacles-18, world: ../worlds/density18.yaml, collect_set: [label=swept]}
  - {name: obstacles-30, world: ../worlds/density30.yaml, collect_set: [label=swept]}
planners:
  - {name: "CCGP-MP (risk, verified)", planner: RRT, validator: {kind: certified}, time: 5.0,
     budgeted: true, risk_tightness: 0.3, risk_model: calibrated,
     verify: {trials: 1000, required: true}}
full: {pairs: 50, trials: 1000, deltas: [], risks: [0.05]}
quick: {pairs: 2, trials: 20, deltas: [], risks: [0.05]}
pair_sampling: {min_clearance: 1.25, min_separation: 5.0}   # uniform over the bounds
workers: 2
