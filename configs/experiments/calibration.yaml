# Calibration: the predicted P(d < 0) of each step of planned paths (the largest along its
# nominal segment) against the frequency of steps that collide in executions (anywhere on the
# segment the robot moved along: the event an execution counts). The paper's model (constant
# mean, distances labelled at the estimate) against the geometric prior mean with four labels:
# the distance at the estimate, at the true state, the minimum over the step's swept segment
# (label: swept), and that minimum less the nominal step's (label: swept_noise). RRT's paths (no
# chance constraint) reach higher predicted probabilities than CCGP-MP's, so the diagram spans
# more of [0, 1].
format_version: 1
seed: 0
world: ../worlds/random10.yaml
collect: ../collect/random10.yaml
train: ../train/random10.yaml
setups:
  - {name: paper, collect_set: [label_state=estimate], train_set: [prior_mean=constant]}
  - name: geometric-estimate
    collect_set: [label_state=estimate, label=state]
    train_set: [prior_mean=geometric]
  - name: geometric-true
    collect_set: [label_state=true, label=state]
    train_set: [prior_mean=geometric]
  - name: geometric-swept
    collect_set: [label_state=true, label=swept]
    train_set: [prior_mean=geometric]
  - name: geometric-swept-noise
    collect_set: [label_state=true, label=swept_noise]
    train_set: [prior_mean=geometric]
planners:
  - {name: CCGP-MP, planner: RRT, validator: {kind: certified}, time: 5.0}
  - {name: RRT, planner: RRT, validator: {kind: geometric}, time: 5.0}
calibration: true
pair_sampling: {min_clearance: 0.5, min_separation: 5.0}
full: {pairs: 50, trials: 100, deltas: [0.05, 0.2]}
quick: {pairs: 2, trials: 10, deltas: [0.2]}
workers: 2
