# The demo world: a 10 x 10 m room with boxes (1 x 1 m) and circles (r = 0.5 m), as in the paper.
format_version: 1
bounds: [[0.0, 10.0], [0.0, 10.0]]
robot_radius: 0.1
obstacles:
  - {type: box, center: [3.0, 3.0], size: [1.0, 1.0]}
  - {type: box, center: [6.5, 2.0], size: [1.0, 1.0]}
  - {type: box, center: [5.0, 6.0], size: [1.0, 1.0]}
  - {type: box, center: [8.0, 7.5], size: [1.0, 1.0]}
  - {type: box, center: [2.0, 7.0], size: [1.0, 1.0]}
  - {type: circle, center: [5.0, 4.0], radius: 0.5}
  - {type: circle, center: [7.5, 5.0], radius: 0.5}
  - {type: circle, center: [2.5, 5.0], radius: 0.5}
  - {type: circle, center: [4.0, 8.5], radius: 0.5}
  - {type: circle, center: [8.5, 3.0], radius: 0.5}
