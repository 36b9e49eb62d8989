# An original floor plan (ccgp_torch/worlds/floorplan.py): a 12 x 10 m flat with a living room,
# bedroom, kitchen and study, 1 m doorways and furniture, shipped as a mesh and cut at 0.25 m.
format_version: 1
bounds: [[0.0, 12.0], [0.0, 10.0]]
robot_radius: 0.15
obstacles:
  - {type: mesh, path: indoor/floorplan.stl, height: 0.25}
