# Exact GP for the Dubins car: ScaleKernel(RBF-ARD) on (x, y, cos theta, sin theta) features.
format_version: 1
seed: 0
world: ../worlds/random10.yaml
model: exact
prior_mean: constant     # the paper's setting (a learned constant; its code: zero) and
calibration: none        # Gaussian quantiles, for the paper-reproduction experiments
feature_map: auto   # se2 for the car
iterations: 100
learning_rate: 0.1
holdout_fraction: 0.2
device: auto
dtype: float64
