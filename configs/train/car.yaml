# The Dubins car's shipped model (configs/train/dubins.yaml is the paper's): an exact GP,
# ScaleKernel(RBF-ARD) on (x, y, cos theta, sin theta), of what the noise adds to the map.
format_version: 1
seed: 0
world: ../worlds/random10.yaml
model: exact
prior_mean: geometric    # the GP models d - d_geom (the paper: --set prior_mean=constant)
calibration: conformal   # split-conformal quantiles from the held-out pairs (or: none)
feature_map: auto   # se2 for the car
iterations: 100
learning_rate: 0.1
holdout_fraction: 0.2
train_rows: 1600          # at most 1600 pairs fit the GP; the others calibrate (conformal)
device: auto
dtype: float64
