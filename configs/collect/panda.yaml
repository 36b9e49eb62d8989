# The MotionBenchMaker Panda (spherized URDF and SRDF shipped in ccgp_torch/robots/urdf/panda),
# with self-collision, under the 7-DoF arm's joint noise (configs/collect/arm7.yaml), in a
# MoveIt scene. benchmarks/mbm.py runs these settings on each problem's scene.
format_version: 1
seed: 0
world: ../worlds/mbm_box_0001.yaml
robot:
  kind: arm
  urdf: panda/panda_spherized.urdf
  srdf: panda/panda.srdf
  group: panda_arm            # the chain panda_link0 -> panda_link8; the hand rides on link 8
  self_collision: true        # the SRDF's disable_collisions pairs are skipped
  motion_noise: 0.001         # per joint and step, rad^2 (arm7's)
  observation_noise: 0.0001
  control_limit: 0.1          # rad per step
  goal_tolerance: 0.05
samples: 1500
label_state: true
label: swept
# Every robot's first steps, not whole rollouts: 1500 pairs of whole rollouts are few lines,
# and at 3 mrad CCGP-MP's paths of MotionBenchMaker problems 1-10 a family failed in more than
# 5 % of 1000 executions on 10 of 30 problems, against 3 of 30 (docs/results.md 9.2).
pair_order: time
waypoint_spacing: 0.1         # rad
robots_per_batch: 100
shard_size: 500
