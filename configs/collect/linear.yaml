# Collection for the paper's 2D linear robot (KF + LQR): 1600 pairs for the GP, 8000 to calibrate.
format_version: 1
seed: 0
world: ../worlds/demo.yaml
robot:
  kind: linear
  motion_noise: 0.1        # m ~ N(0, 0.1 I)
  observation_noise: 0.01  # n ~ N(0, 0.01 I)
  state_weight: 10.0       # LQR C = 10 I
  control_weight: 0.1      # LQR D = 0.1 I
  control_limit: 0.75
  goal_tolerance: 0.5
  max_steps: 1500
samples: 9600             # 1600 fit the GP (train_rows), 8000 calibrate its quantiles
label_state: true          # the paper labels at the estimate: --set label_state=estimate
label: swept_noise         # what the noise sweeps beyond the nominal step (docs/results.md, 9.3)
line_margin: 2.0
waypoint_spacing: 0.5
robots_per_batch: 100
shard_size: 1000
workers: 1
