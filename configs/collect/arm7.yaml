# Collection for the 7-DoF arm (URDF shipped in ccgp_torch/robots/urdf) in configs/worlds/arm7_table.yaml.
format_version: 1
seed: 0
world: ../worlds/arm7_table.yaml
robot:
  kind: arm
  urdf: arm_7dof.urdf
  motion_noise: 0.001       # per joint and step, rad^2
  observation_noise: 0.0001
  control_limit: 0.1        # rad per step
  goal_tolerance: 0.05
samples: 10400            # 2400 fit the GP (train_rows), 8000 calibrate its quantiles
label_state: true         # the paper's setting: estimate, state
label: swept              # a 0.1 rad step sweeps the links several cm: label the sweep
waypoint_spacing: 0.1       # rad
robots_per_batch: 100
shard_size: 1000
