# Calibrating a state model to the step's event: the calibration experiment (calibration.yaml)
# with 8000 held-out pairs and conformal quantiles, the geometric mean and labels at the true
# state, scored three ways: the GP of the state label with conformal scores of the state label
# (the planar default), the same GP with conformal scores of the step's swept minimum
# (`record_swept`, `calibration_label: swept`), and the GP of the swept label.
format_version: 1
seed: 0
world: ../worlds/random10.yaml
collect: ../collect/random10.yaml
train: ../train/random10.yaml
setups:
  - name: state
    collect_set: [label_state=true, label=state, record_swept=true, samples=9600]
    train_set: [prior_mean=geometric, calibration=conformal, train_rows=1600]
  - name: state-swept-scores
    collect_set: [label_state=true, label=state, record_swept=true, samples=9600]
    train_set: [prior_mean=geometric, calibration=conformal, train_rows=1600, calibration_label=swept]
  - name: swept
    collect_set: [label_state=true, label=swept, samples=9600]
    train_set: [prior_mean=geometric, calibration=conformal, train_rows=1600]
  - name: swept-noise
    collect_set: [label_state=true, label=swept_noise, samples=9600]
    train_set: [prior_mean=geometric, calibration=conformal, train_rows=1600]
planners:
  - {name: CCGP-MP, planner: RRT, validator: {kind: certified}, time: 5.0}
  - {name: RRT, planner: RRT, validator: {kind: geometric}, time: 5.0}
calibration: true
pair_sampling: {min_clearance: 0.5, min_separation: 5.0}
full: {pairs: 50, trials: 100, deltas: [0.05, 0.2]}
quick: {pairs: 2, trials: 10, deltas: [0.2]}
workers: 2
