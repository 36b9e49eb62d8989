# A full-width wall across a 10 x 10 m room with one 2 m doorway (x from 4 to 6). At the door's
# centre the robot disc (r = 0.1 m) is 0.9 m from both jambs; the paper's motion noise moves it
# about 0.32 m per step. A smooth GP of d with metre lengthscales closes such a door.
format_version: 1
bounds: [[0.0, 10.0], [0.0, 10.0]]
robot_radius: 0.1
obstacles:
  - {type: box, center: [2.0, 5.0], size: [4.0, 0.2]}
  - {type: box, center: [8.0, 5.0], size: [4.0, 0.2]}
