# The forward-kinematics kernel on the 7-DoF arm's link-frame origins.
format_version: 1
seed: 0
world: ../worlds/arm7_table.yaml
model: exact
kernel: fk
optimizer: lbfgs
iterations: 100
learning_rate: 0.1
holdout_fraction: 0.2
train_rows: 2400          # at most 2400 pairs fit the GP; the others calibrate (conformal)
noise: geometric          # the noise variance follows d_geom (docs/results.md 12.5: all five seeds' paths succeed)
noise_floor: 1.0e-6       # the geometric noise's own floor (1e-4 would hold it at 1 cm everywhere)
