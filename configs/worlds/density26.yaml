# The paper's density study (Table I): 26 obstacles (13 boxes 1 x 1 m, 13 circles r = 0.5 m),
# centres uniform in [0.5, 9.5]^2, bounds [-2, 12]^2, drawn from seed 26.
format_version: 1
bounds: [[-2.0, 12.0], [-2.0, 12.0]]
robot_radius: 0.0
random: {boxes: 13, circles: 13, seed: 26}
