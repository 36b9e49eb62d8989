# A MotionBenchMaker problem's MoveIt planning scene (family box, problem 1), from the cache
# that `ccgp mbm fetch` fills (with CCGP_CACHE set, edit the path). Its start and goal are in
# request0001.yaml beside it: `ccgp plan configs/plan/panda.yaml ... --request <that file>`.
format_version: 1
kind: moveit
scene: ~/.cache/ccgp_torch/mbm/vamp-planner-0.6.4/problems/box_panda/scene0001.yaml
