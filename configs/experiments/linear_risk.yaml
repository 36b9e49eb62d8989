# Path-level risk (docs/results.md, section 10): plan to a collision budget Δ for the whole
# execution and check it with 1000 executions per path. The budgeted planners allocate a
# per-state δ from the model's Boole bound (ccgp_torch/budget.py); the per-state CCGP-MP*
# sweep finds the δ whose observed path failure is Δ, and LQG-MP scores whole paths. The
# model labels the event an execution counts (label: swept), so its bound can hold. RRT*
# stops after 500 edge checks (about 2 s here), so the paths do not depend on the machine's load.
# Every path's bound takes its per-step probabilities from the GP's Gaussian (risk_model);
# docs/results.md 10.1 has the run with the calibrated ones too.
# Run: ccgp evaluate configs/experiments/linear_risk.yaml --out runs/linear_risk
format_version: 1
seed: 0
world: ../worlds/random10.yaml
collect: ../collect/linear.yaml
train: ../train/exact_rbf.yaml
setups:
  - {name: swept, collect_set: [label=swept]}
planners:
  - {name: "CCGP-MP* (risk)", planner: RRTstar, validator: {kind: certified}, edges: 500,
     time: 20.0, budgeted: true, risk_rounds: 4, risk_model: gaussian}
  - {name: CCGP-MP*, planner: RRTstar, validator: {kind: certified}, edges: 500, time: 20.0,
     risk_model: gaussian}
  - {name: LQG-MP, method: lqg_mp, planner: RRT, candidates: 100, time: 1.0,
     risk_model: gaussian}
full: {pairs: 200, trials: 1000, deltas: [0.0025, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2],
       risks: [0.01, 0.05, 0.1]}
quick: {pairs: 2, trials: 20, deltas: [0.01, 0.05], risks: [0.05], candidates: 3}
# Starts and goals 1.25 m from obstacles: at the paper's 0.5 m, with the robot's 0.32 m of
# motion noise per step, a start alone can fail the constraint at delta = 5 %.
pair_sampling: {min_clearance: 1.25, min_separation: 5.0}   # uniform over the bounds
workers: 2
