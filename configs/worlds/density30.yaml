# The paper's density study (Table I): 30 obstacles (15 boxes 1 x 1 m, 15 circles r = 0.5 m),
# centres uniform in [0.5, 9.5]^2, bounds [-2, 12]^2, drawn from seed 30.
format_version: 1
bounds: [[-2.0, 12.0], [-2.0, 12.0]]
robot_radius: 0.0
random: {boxes: 15, circles: 15, seed: 30}
