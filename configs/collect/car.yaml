# The Dubins car's shipped collection (configs/collect/dubins.yaml is the paper's, for its
# experiments): random Dubins curves (turning radius 0.5 m) tracked at 0.5 m/s with the EKF and
# the path-frame LQR, the paper's noise; 1600 pairs fit the GP (train_rows), 8000 calibrate.
format_version: 1
seed: 0
world: ../worlds/random10.yaml
robot: {kind: dubins}
samples: 9600
label_state: true       # the car's estimate hugs the reference, so label at the true state
label: state            # docs/results.md 9.5
line_margin: 0.0
robots_per_batch: 50
shard_size: 1000
