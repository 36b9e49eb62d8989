# The paper's kernel on joint angles: ScaleKernel(RBF-ARD), for comparison with arm3_fk.yaml.
format_version: 1
seed: 0
world: ../worlds/arm3_shelf.yaml
model: exact
kernel: rbf
optimizer: lbfgs
iterations: 100
learning_rate: 0.1
holdout_fraction: 0.2
train_rows: 1600          # at most 1600 pairs fit the GP; the others calibrate (conformal)
