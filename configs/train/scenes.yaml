# One model of the linear robot for any world: an exact GP of what the noise adds to the map,
# on the distances to the two nearest obstacles (feature_map: clearances), fitted to a scene
# set (configs/collect/scenes.yaml); 20 whole scenes held out calibrate its quantiles.
format_version: 1
seed: 0
world: ../worlds/scenes.yaml  # unused by a scene set (each scene's world is in its data)
model: exact
prior_mean: geometric
calibration: conformal
feature_map: clearances
noise: geometric          # the noise variance follows d_geom (results 12.4: nominal coverage near contact)
kernel: rbf
iterations: 100
learning_rate: 0.1
holdout_fraction: 0.667   # of the scenes: 20 of 30 (19,200 pairs) calibrate
train_rows: 1600          # drawn from the other 10 scenes' 9600 pairs
device: auto
dtype: float64
