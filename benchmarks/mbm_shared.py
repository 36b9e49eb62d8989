"""One Panda model for every MotionBenchMaker problem: fitted on problems 1-10 of each family,
calibrated on problems 11-20, planning problems 21-100 with no collection or fit of theirs.

    ccgp mbm fetch                       # once: the problems and the Panda into the cache
    python benchmarks/mbm_shared.py [--families table_pick box bookshelf_small] [--last 100]
                                    [--train-rows 2000] [--trials 100] [--baseline 5]
                                    [--motion-noise 1e-5] [--observation-noise 1e-6]
                                    [--train-set noise=geometric] [--risk 0.05]
                                    [--out runs/mbm_shared]

Problems 1-20 of each family: benchmarks/mbm.py's collection (configs/collect/panda.yaml,
1500 swept pairs at the given noise; a problem already collected in `--out` is kept). The
shared model: configs/train/panda_fk.yaml (the exact FK-kernel GP with the geometric mean)
on `--train-rows` pairs drawn from problems 1-10 of every family, its conformal quantiles from
the whole problems 11-20 (holdout_scenes: last). Each of problems 21-`--last`: its scene
loaded, the shared model frozen with that scene's geometric mean, CCGP-MP planned
(configs/plan/panda.yaml, per-state delta, or to the path budget `--risk`) and executed
`--trials` times (`--train-set`: overrides of the shared model's config); "request to path" is
that whole time. The first `--baseline` of them per family are also solved as benchmarks/mbm.py
does (collect + fit + plan of their own), for the time against the shared model's.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from common import markdown_table
from mbm import CONFIGS, fit_problem, noisy_panda, write_world

from ccgp_torch import stages
from ccgp_torch.config import PlanConfig, TrainConfig, load_config, replace_fields
from ccgp_torch.errors import CcgpError
from ccgp_torch.gp import load_checkpoint
from ccgp_torch.gp.loading import frozen_predictor
from ccgp_torch.mbm import cache_dir, problems
from ccgp_torch.parallel import intra_op_threads
from ccgp_torch.planning.workflow import plan_and_execute
from ccgp_torch.robots import make_robot
from ccgp_torch.stages import load_world_for
from ccgp_torch.worlds.moveit import motion_plan_request

FIT, CALIBRATE = range(1, 11), range(11, 21)


def plan_problem(problem, checkpoint: Path, model, meta, robot, args, out: Path) -> dict:
    """Plan and execute one problem with a fitted model; its row with the request-to-path time
    (the scene loaded, the model frozen in it, the plan; not the executions)."""
    began = time.perf_counter()
    world = write_world(problem, out / "world.yaml")
    scene = load_world_for("arm", world)
    arm = make_robot(robot)
    start, goal = motion_plan_request(problem.request, arm.chain.get_joint_parameter_names())
    plan = load_config(PlanConfig, CONFIGS / "plan" / "panda.yaml")
    settings = {"world": world, "seed": problem.index, "start": tuple(start), "goal": tuple(goal)}
    settings |= {"delta": args.delta, "trials": args.trials, "robot": robot, "risk": args.risk}
    config = replace_fields(plan, "mbm_shared.py", **settings)
    row = {"family": problem.family, "problem": problem.index}
    try:
        with intra_op_threads(config.threads):
            predictor = frozen_predictor(checkpoint, model, meta, scene, arm)
            ready_s = time.perf_counter() - began
            row |= plan_and_execute(config, predictor, scene, arm).row()
        row["request_to_path_s"] = ready_s + row["planning_time_s"]  # not the executions
    except CcgpError as exc:  # a start or goal that fails the chance constraint
        row |= {"solved": False, "error": str(exc).splitlines()[0]}
        row["request_to_path_s"] = time.perf_counter() - began
    return {k: v for k, v in row.items() if k != "states"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--families", nargs="+", default=["table_pick", "box", "bookshelf_small"])
    parser.add_argument("--last", type=int, default=100, help="the last problem planned")
    parser.add_argument("--train-rows", type=int, default=2000)
    parser.add_argument("--samples", type=int, default=1500)
    parser.add_argument("--delta", type=float, default=0.05)
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--baseline", type=int, default=5)
    parser.add_argument("--motion-noise", type=float, default=1e-5)
    parser.add_argument("--observation-noise", type=float, default=1e-6)
    parser.add_argument("--train-set", nargs="*", default=[], help="shared model overrides")
    parser.add_argument("--risk", type=float, default=None, help="plan to this path budget")
    parser.add_argument("--out", type=Path, default=Path("runs") / "mbm_shared")
    args = parser.parse_args()
    noise = {"motion_noise": args.motion_noise, "observation_noise": args.observation_noise}
    robot = noisy_panda(noise)
    cache = cache_dir()
    began = time.perf_counter()
    fit, held = [], []
    for family in args.families:
        for problem in problems(family, 20, cache):
            out = args.out / family / f"{problem.index:04d}"
            if not (out / "data" / "meta.json").exists():
                fit_problem(problem, out, args.samples, noise)
            (fit if problem.index in FIT else held).append(out / "data")
    collected_s = time.perf_counter() - began
    train = load_config(TrainConfig, CONFIGS / "train" / "panda_fk.yaml", args.train_set)
    train = replace_fields(
        train,
        "mbm_shared.py",
        holdout_fraction=len(held) / (len(fit) + len(held)),
        holdout_scenes="last",
        train_rows=args.train_rows,
    )
    t0 = time.perf_counter()
    summary = stages.run_train(train, fit + held, args.out / "shared")
    fit_s = time.perf_counter() - t0
    print(f"shared model: {summary.metrics}, fit in {fit_s:.0f} s", flush=True)
    model, meta = load_checkpoint(args.out / "shared")
    rows = []
    for family in args.families:
        for problem in problems(family, args.last, cache)[20:]:
            out = args.out / family / f"{problem.index:04d}"
            row = plan_problem(problem, args.out / "shared", model, meta, robot, args, out)
            rows.append(row | {"model": "shared"})
            if problem.index - 20 <= args.baseline:
                t1 = time.perf_counter()
                fit_problem(problem, out / "own", args.samples, noise)
                model_s = time.perf_counter() - t1
                own_model, own_meta = load_checkpoint(out / "own" / "model")
                own = plan_problem(
                    problem, out / "own" / "model", own_model, own_meta, robot, args, out
                )
                own["request_to_path_s"] += model_s
                rows.append(own | {"model": "own"})
            print(
                json.dumps(
                    {
                        k: rows[-1].get(k)
                        for k in (
                            "family",
                            "problem",
                            "model",
                            "solved",
                            "success_rate",
                            "risk_bound",
                            "request_to_path_s",
                            "error",
                        )
                    }
                ),
                flush=True,
            )
    table = []
    for family in args.families:
        for name in ("shared", "own"):
            group = [r for r in rows if r["family"] == family and r["model"] == name]
            if not group:
                continue
            solved = [r for r in group if r["solved"]]
            success = np.median([r["success_rate"] for r in solved]) if solved else np.nan
            table.append(
                {
                    "family": family,
                    "model": name,
                    "problems": len(group),
                    "solved": f"{100 * len(solved) / len(group):.0f} %",
                    "median success": f"{100 * success:.1f} %",
                    "median request to path (s)": np.median(
                        [r["request_to_path_s"] for r in group]
                    ),
                }
            )
    print(markdown_table(table, list(table[0])))
    print(
        f"collection of problems 1-20: {collected_s:.0f} s; shared fit {fit_s:.0f} s; "
        f"wall time {time.perf_counter() - began:.0f} s"
    )
    (args.out / "rows.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
