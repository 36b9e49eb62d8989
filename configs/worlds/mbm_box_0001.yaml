# A MotionBenchMaker problem's MoveIt planning scene (family box, problem 1), shipped in mbm/
# (`ccgp mbm fetch` brings the other 699). Its start and goal are in mbm/box_request0001.yaml:
# `ccgp plan configs/plan/panda.yaml ... --request configs/worlds/mbm/box_request0001.yaml`.
format_version: 1
kind: moveit
scene: mbm/box_scene0001.yaml
