# The forward-kinematics kernel on the Panda's link-frame origins (as configs/train/arm7_fk.yaml).
format_version: 1
seed: 0
world: ../worlds/mbm_box_0001.yaml
model: exact
kernel: fk
optimizer: lbfgs
iterations: 100
learning_rate: 0.1
holdout_fraction: 0.2
