# Obstacles around the planar 3-link arm (reach 2.4 m, base at the origin, moving in z = 0).
kind: scene
obstacles:
  - {type: box, center: [1.4, 1.0, 0.0], size: [0.4, 0.4, 0.4]}
  - {type: box, center: [-1.2, 1.3, 0.0], size: [0.5, 0.3, 0.4]}
  - {type: sphere, center: [0.2, -1.6, 0.0], radius: 0.3}
  - {type: sphere, center: [-1.5, -0.9, 0.0], radius: 0.25}
  - {type: box, center: [1.9, -0.6, 0.0], size: [0.3, 0.6, 0.4]}
