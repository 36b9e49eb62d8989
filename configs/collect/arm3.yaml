# Collection for the planar 3-link arm (URDF shipped in ccgp_torch/robots/urdf), in joint space:
# noisy joints (KF + LQR per joint) along random straight joint-space lines; distances are
# python-fcl's between the links' capsules and the scene's boxes and spheres.
format_version: 1
seed: 0
world: ../worlds/arm3_shelf.yaml
robot:
  kind: arm
  urdf: planar_arm_3.urdf
  motion_noise: 0.001       # per joint and step, rad^2 (std 1.8 deg)
  observation_noise: 0.0001 # encoders, rad^2
  control_limit: 0.1        # rad per step
  goal_tolerance: 0.05
samples: 9600             # 1600 fit the GP (train_rows), 8000 calibrate its quantiles
label_state: true         # the paper's setting: estimate, state
label: swept              # a 0.1 rad step sweeps the links several cm: label the sweep
waypoint_spacing: 0.1       # rad
robots_per_batch: 100
shard_size: 1000
