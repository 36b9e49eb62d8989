# The paper's Fig. 3: success rate and path length vs delta for the linear robot,
# CCGP-MP (RRT) and CCGP-MP* (RRT*) against RRT, RRT* and LQG-MP.
format_version: 1
seed: 0
world: ../worlds/random10.yaml
collect: ../collect/random10.yaml
train: ../train/random10.yaml
planners:
  - {name: CCGP-MP, planner: RRT, validator: {kind: certified}, time: 5.0}
  - {name: CCGP-MP*, planner: RRTstar, validator: {kind: certified}, time: 2.0}
  - {name: RRT, planner: RRT, validator: {kind: geometric}, time: 5.0}
  - {name: RRT*, planner: RRTstar, validator: {kind: geometric}, time: 2.0}
  - {name: LQG-MP, method: lqg_mp, planner: RRT, candidates: 100, time: 1.0}
full: {pairs: 200, trials: 100, deltas: [0.01, 0.05, 0.1, 0.2]}
quick: {pairs: 2, trials: 10, deltas: [0.05], candidates: 3}
pair_sampling: {min_clearance: 0.5, min_separation: 5.0}   # uniform over the bounds
workers: 2
