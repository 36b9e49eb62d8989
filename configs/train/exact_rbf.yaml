# Exact GP, ScaleKernel(RBF-ARD), hyperparameters by maximising the marginal likelihood.
format_version: 1
seed: 0
world: ../worlds/demo.yaml
model: exact
prior_mean: geometric    # the GP models d - d_geom (the paper: --set prior_mean=constant)
calibration: conformal   # split-conformal quantiles from the held-out pairs (or: none)
kernel: rbf
iterations: 100
learning_rate: 0.1
holdout_fraction: 0.2
train_rows: 1600          # at most 1600 pairs fit the GP; the others calibrate (conformal)
device: auto
dtype: float64
