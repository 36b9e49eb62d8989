# A random world as in the paper's density study: 5 boxes (1 x 1 m) and 5 circles (r = 0.5 m),
# centres uniform in [0.5, 9.5]^2, drawn from `seed`.
format_version: 1
bounds: [[0.0, 10.0], [0.0, 10.0]]
robot_radius: 0.0
random: {boxes: 5, circles: 5, seed: 7}
