"""The Panda's edge checks on one MotionBenchMaker problem: the plain collision check, the
certified chance-constraint check, and the forward kinematics both start from.

    ccgp mbm fetch                       # once: the problems and the Panda into the cache
    python benchmarks/arm_edges.py [--family box] [--problem 1] [--edges 300]
                                   [--out runs/arm_edges]

The problem's model is fitted as benchmarks/mbm.py fits it (configs/collect/panda.yaml: 1500
pairs at the arm7 noise; configs/train/panda_fk.yaml: FK kernel, geometric mean, conformal),
once into `--out`. Edges: a start uniform within the joint limits and an end a uniform
fraction of OMPL's default range away (a fifth of the joint space's diagonal) in a random
direction, clipped to the limits; the same edges for both checks. Each edge is timed alone
through `check_edge` with one thread, as OMPL calls it. FK: one call on 10 configurations,
pytorch_kinematics' own and `ArmRobot.frames` (what the checks use).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch
from common import markdown_table
from mbm import CONFIGS, REPO, fit_problem

from ccgp_torch.config import PlanConfig, load_config
from ccgp_torch.gp.loading import load_predictor
from ccgp_torch.mbm import problems
from ccgp_torch.parallel import intra_op_threads
from ccgp_torch.planning.certified import CertifiedValidator
from ccgp_torch.planning.validators import GeometricValidator
from ccgp_torch.robots import make_robot
from ccgp_torch.stages import load_world_for


def per_call_ms(function, calls: int) -> float:
    function()  # compiled code and caches warm
    began = time.perf_counter()
    for _ in range(calls):
        function()
    return 1e3 * (time.perf_counter() - began) / calls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--family", default="box")
    parser.add_argument("--problem", type=int, default=1)
    parser.add_argument("--edges", type=int, default=300)
    parser.add_argument("--out", type=Path, default=REPO / "runs" / "arm_edges")
    args = parser.parse_args()
    problem = problems(args.family, args.problem)[-1]
    out = args.out / f"{problem.family}_{problem.index:04d}"
    if not (out / "model").is_dir():
        fit_problem(problem, out, 1500, {})
    plan = load_config(PlanConfig, CONFIGS / "plan" / "panda.yaml", [f"world={out / 'world.yaml'}"])
    arm, scene = make_robot(plan.robot), load_world_for("arm", out / "world.yaml")
    rng = np.random.default_rng(0)
    low, high = arm.state_bounds(scene).T
    reach = 0.2 * np.linalg.norm(high - low)  # OMPL's default range
    starts = rng.uniform(low, high, (args.edges, arm.state_dim))
    direction = rng.normal(size=starts.shape)
    direction *= rng.uniform(0, reach, (args.edges, 1)) / np.linalg.norm(direction, axis=1)[:, None]
    ends = np.clip(starts + direction, low, high)
    q = torch.as_tensor(starts[:10])
    pk_ms = per_call_ms(lambda: arm.chain.forward_kinematics(q, end_only=False), 200)
    rows = [
        {"what": "FK, pytorch_kinematics", "ms": pk_ms},
        {"what": "FK, ArmRobot.frames", "ms": per_call_ms(lambda: arm.frames(q), 200)},
    ]
    with intra_op_threads(1):
        predictor = load_predictor(out / "model", plan, scene, arm)
        for name, validator in (
            ("plain check, an edge", GeometricValidator(scene, arm)),
            ("certified check (delta 5 %), an edge", CertifiedValidator(predictor, plan.delta)),
        ):
            validator.check_edge(starts[0], ends[0])
            began = time.perf_counter()
            valid = [validator.check_edge(a, b) for a, b in zip(starts, ends, strict=True)]
            ms = 1e3 * (time.perf_counter() - began) / args.edges
            rows.append({"what": name, "ms": ms, "valid": f"{100 * np.mean(valid):.1f} %"})
    print(f"{problem.family} problem {problem.index}, {args.edges} edges up to {reach:.2f} rad")
    print(markdown_table(rows, ["what", "ms", "valid"]))


if __name__ == "__main__":
    main()
