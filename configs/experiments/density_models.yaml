# The density study (Table I's worlds, CCGP-MP at delta = 1 %) with the paper's constant-mean
# GP against the geometric prior mean (labels at the true state, conformal quantiles),
# each world with its own 2000-pair dataset and exact GP. CCGP-MP* and RRT* with the plain
# collision check (5 s each) give the path lengths an asymptotically optimal planner reaches
# with and without the chance constraint.
format_version: 1
seed: 0
world: ../worlds/density10.yaml
collect: ../collect/random10.yaml
train: ../train/random10.yaml
setups:
  - {name: constant-10, world: ../worlds/density10.yaml, train_set: [prior_mean=constant]}
  - name: geometric-10
    world: ../worlds/density10.yaml
    collect_set: [label_state=true, label=state]
    train_set: [prior_mean=geometric, calibration=conformal]
  - {name: constant-14, world: ../worlds/density14.yaml, train_set: [prior_mean=constant]}
  - name: geometric-14
    world: ../worlds/density14.yaml
    collect_set: [label_state=true, label=state]
    train_set: [prior_mean=geometric, calibration=conformal]
  - {name: constant-18, world: ../worlds/density18.yaml, train_set: [prior_mean=constant]}
  - name: geometric-18
    world: ../worlds/density18.yaml
    collect_set: [label_state=true, label=state]
    train_set: [prior_mean=geometric, calibration=conformal]
  - {name: constant-22, world: ../worlds/density22.yaml, train_set: [prior_mean=constant]}
  - name: geometric-22
    world: ../worlds/density22.yaml
    collect_set: [label_state=true, label=state]
    train_set: [prior_mean=geometric, calibration=conformal]
  - {name: constant-26, world: ../worlds/density26.yaml, train_set: [prior_mean=constant]}
  - name: geometric-26
    world: ../worlds/density26.yaml
    collect_set: [label_state=true, label=state]
    train_set: [prior_mean=geometric, calibration=conformal]
  - {name: constant-30, world: ../worlds/density30.yaml, train_set: [prior_mean=constant]}
  - name: geometric-30
    world: ../worlds/density30.yaml
    collect_set: [label_state=true, label=state]
    train_set: [prior_mean=geometric, calibration=conformal]
planners:
  - {name: CCGP-MP, planner: RRT, validator: {kind: certified}, time: 60.0}
  - {name: CCGP-MP*, planner: RRTstar, validator: {kind: certified}, time: 5.0}
  - {name: RRT*, planner: RRTstar, validator: {kind: geometric}, time: 5.0}
pair_sampling:
  start_mean: [-0.25, 10.0]
  start_std: 0.5
  goal_mean: [11.0, 0.0]
  goal_std: 0.5
  min_clearance: 0.5
  min_separation: 5.0
full: {pairs: 10, trials: 100, deltas: [0.01]}
quick: {pairs: 1, trials: 10, deltas: [0.01]}
workers: 2
