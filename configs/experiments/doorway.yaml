# The doorway world: can CCGP-MP (RRT, delta = 1 %) pass a 2 m door with 2000 pairs and an
# exact GP? The paper's constant-mean GP (labels at the estimate) against the geometric prior
# mean (the GP models what the noise adds to the known map), then with labels at the true state
# and conformal quantiles (the shipped defaults), with swept labels, and with swept labels less
# the nominal step's own sweep (swept_noise). Start in the lower
# half, goal in the upper half.
format_version: 1
seed: 0
world: ../worlds/doorway.yaml
collect: ../collect/linear.yaml
train: ../train/exact_rbf.yaml
setups:
  - name: mean-constant
    collect_set: [label_state=estimate, label=state]
    train_set: [prior_mean=constant, calibration=none]
  - name: mean-geometric
    collect_set: [label_state=estimate, label=state]
    train_set: [prior_mean=geometric, calibration=none]
  - name: geometric-true-conformal    # the defaults before docs/results.md 9.3's rerun
    collect_set: [label_state=true, label=state]
    train_set: [prior_mean=geometric, calibration=conformal]
  - name: geometric-swept-conformal
    collect_set: [label_state=true, label=swept]
    train_set: [prior_mean=geometric, calibration=conformal]
  - name: geometric-swept-noise-conformal    # the defaults of collect/linear.yaml, exact_rbf.yaml
    collect_set: [label_state=true, label=swept_noise]
    train_set: [prior_mean=geometric, calibration=conformal]
planners:
  - {name: CCGP-MP, planner: RRT, validator: {kind: certified}, time: 20.0}
  - {name: RRT, planner: RRT, validator: {kind: geometric}, time: 20.0}
pair_sampling:
  start_mean: [3.0, 2.0]
  start_std: 0.7
  goal_mean: [7.0, 8.0]
  goal_std: 0.7
  min_clearance: 0.5
  min_separation: 4.0
full: {pairs: 10, trials: 100, deltas: [0.01, 0.05]}
quick: {pairs: 1, trials: 10, deltas: [0.01]}
workers: 2
