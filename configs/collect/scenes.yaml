# A scene set for the linear robot's scene-independent model (configs/train/scenes.yaml): the
# shipped collection (configs/collect/linear.yaml) in 30 random worlds, 960 pairs each (10 fit
# the model, 20 calibrate its quantiles; a scene's collection takes a tenth of a second).
format_version: 1
seed: 0
world: ../worlds/scenes.yaml
scenes: 30                 # worlds drawn with seeds 1000-1029, one dataset each
robot:
  kind: linear
  motion_noise: 0.1        # m ~ N(0, 0.1 I)
  observation_noise: 0.01  # n ~ N(0, 0.01 I)
  state_weight: 10.0       # LQR C = 10 I
  control_weight: 0.1      # LQR D = 0.1 I
  control_limit: 0.75
  goal_tolerance: 0.5
  max_steps: 1500
samples: 960               # a scene's (10 scenes: the shipped collection's 9600 pairs)
label_state: true
label: swept_noise         # what the noise sweeps beyond the nominal step (docs/results.md, 9.3)
line_margin: 2.0
waypoint_spacing: 0.5
robots_per_batch: 100
shard_size: 1000
workers: 1
