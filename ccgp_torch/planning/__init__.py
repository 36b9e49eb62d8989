"""Planning: validators, OMPL, the path's risk, execution, the path budget and the workflow.

The modules import one way, each only those listed before it (tests/test_layers.py checks the
package's layers; within it the order is):

- `compiled_arm`, `compiled_h`, `compiled_known`, `compiled_walk`, `validators`, `certified`,
  `registry`: the chance constraint on states, edges and curves; `registry.build_validator`
  looks one up by its config's kind in `VALIDATORS`; the compiled walk (h at points in
  `compiled_h`, an arm's arrays and local rate in `compiled_arm`, the GP parts of the states
  it checked in `compiled_known`) is handed a frozen `WalkParameters` and sums what it spent.
- `ompl`: state spaces, planners by name, the motion validator, path extraction.
- `risk`, `records`: the model's Boole bound on a path's risk, `ObservedRisk` (what executions
  show) and `observe_until` (executions in looks against a budget); the JSON records plans
  leave (path.json, a sweep's rows) and the sweep's `Level`.
- `execution`: executing a path many times with the noisy robot.
- `compiled_executions`, `monte_carlo`: the path risk by executions in the world (the linear
  robot, the Dubins car and an arm of spheres and cylinders compiled, one execution at a
  time; torch's `execution` elsewhere), planning's default estimator where compiled.
- `lqg_mp`: the LQG-MP baseline.
- `budget`: planning to a path budget, an algorithm over the callables it is handed.
- `workflow`: plan, execute and bound one path (`plan_and_execute`), what `ccgp plan` and
  each cell of a sweep run.

Opening a checkpoint for planning is gp.loading's (`load_predictor`).
"""
