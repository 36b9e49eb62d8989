# The Dubins car in the random 10-obstacle world: random Dubins curves (turning radius 0.5 m)
# tracked at 0.5 m/s with the EKF and the path-frame LQR; the paper's noise (dt = 1/20).
format_version: 1
seed: 0
world: ../worlds/random10.yaml
robot: {kind: dubins}
samples: 2000
label_state: true       # the car's estimate hugs the reference, so label at the true state
label: state
line_margin: 0.0
robots_per_batch: 50
shard_size: 1000
