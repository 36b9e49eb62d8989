# The generator of the planar scene set (configs/collect/scenes.yaml): random worlds of 5 boxes
# (1 x 1 m) and 5 circles (r = 0.5 m) in [0, 10]^2, the density study's kind; collect's
# `scenes: N` draws seeds 1000 ... 1000 + N - 1 (other seeds than every shipped world's).
format_version: 1
bounds: [[0.0, 10.0], [0.0, 10.0]]
robot_radius: 0.0
random: {boxes: 5, circles: 5, seed: 1000}
