# Obstacles around the 7-DoF arm (base at the origin, shoulder at z = 0.4, reach about 1.1 m):
# a table top below the shoulder, a post, a shelf board and loose spheres.
kind: scene
obstacles:
  - {type: box, center: [0.6, 0.0, 0.15], size: [0.6, 1.2, 0.1]}     # table top
  - {type: box, center: [-0.5, 0.45, 0.6], size: [0.15, 0.15, 1.2]}  # post
  - {type: box, center: [0.0, -0.7, 0.9], size: [0.8, 0.3, 0.05]}    # shelf board
  - {type: sphere, center: [0.5, 0.5, 0.9], radius: 0.15}
  - {type: sphere, center: [-0.6, -0.3, 1.1], radius: 0.2}
  - {type: sphere, center: [0.3, -0.2, 1.5], radius: 0.12}
