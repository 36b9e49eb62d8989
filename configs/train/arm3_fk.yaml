# The forward-kinematics kernel (Das & Yip): an isotropic RBF on the arm's link-frame origins.
format_version: 1
seed: 0
world: ../worlds/arm3_shelf.yaml
model: exact
kernel: fk
optimizer: lbfgs
iterations: 100
learning_rate: 0.1
holdout_fraction: 0.2
train_rows: 1600          # at most 1600 pairs fit the GP; the others calibrate (conformal)
