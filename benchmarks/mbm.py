"""The Panda on MotionBenchMaker problems: CCGP-MP against RRTConnect with the plain check.

    ccgp mbm fetch                       # once: the problems and the Panda into the cache
    python benchmarks/mbm.py [--families table_pick box bookshelf_small] [--problems 20]
                             [--samples 1500] [--delta 0.05] [--time 30] [--trials 100]
                             [--planner RRT] [--risk 0.05] [--motion-noise 0.001]
                             [--observation-noise 1e-4] [--label swept_noise]
                             [--pair-order rollouts]
                             [--focus 0.5] [--calibration-bins 3] [--noise-floor 1e-9]
                             [--out runs/mbm] [--replan]

Per problem (its MoveIt scene and request): collect `--samples` (state, swept distance) pairs
of the spherized Panda with self-collision (the SRDF's pairs) under the 7-DoF arm's joint
noise (configs/collect/panda.yaml; with `--focus`, that share of its lines from or to the
problem's start or goal, where executions begin and hover), fit the exact FK-kernel GP of
configs/train/panda_fk.yaml (geometric mean, conformal quantiles), plan CCGP-MP
(configs/plan/panda.yaml: RRTConnect, certified validator, per-state delta, range 0.5 rad;
`--planner RRT` for the paper's planner) and the
baseline RRTConnect with the plain collision check and OMPL's default range, and execute each
path `--trials` times with the noisy arm and its tracker. Per family: solve rate, median
planning time, median path length (rad) and median execution success of the solved paths.
Problems already finished in `--out` are read back, not redone; `--replan` plans and executes
them again with the models fitted there (for a planner's timings after a change).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
from common import markdown_table

from ccgp_torch import stages
from ccgp_torch.config import (
    ArmRobotConfig,
    CollectConfig,
    GeometricValidatorConfig,
    PlanConfig,
    TrainConfig,
    load_config,
    replace_fields,
)
from ccgp_torch.errors import CcgpError
from ccgp_torch.files import atomic_write_json, atomic_write_text
from ccgp_torch.gp.loading import load_predictor
from ccgp_torch.mbm import cache_dir, problems
from ccgp_torch.parallel import intra_op_threads
from ccgp_torch.planning.workflow import plan_and_execute
from ccgp_torch.robots import make_robot
from ccgp_torch.stages import load_world_for
from ccgp_torch.worlds.moveit import motion_plan_request

REPO = Path(__file__).resolve().parents[1]
CONFIGS = REPO / "configs"


def write_world(problem, path: Path) -> Path:
    """A world YAML at `path` that names the problem's MoveIt scene."""
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, f"format_version: 1\nkind: moveit\nscene: {problem.scene}\n")
    return path


def given(**fields: Any) -> dict[str, Any]:
    """The fields a command line set (not None): what replaces a config's own."""
    return {k: v for k, v in fields.items() if v is not None}


def noisy_panda(noise: dict) -> ArmRobotConfig:
    """configs/collect/panda.yaml's robot with the `noise` fields that are not None."""
    collect = load_config(CollectConfig, CONFIGS / "collect" / "panda.yaml")
    return replace_fields(collect.robot, "--motion-noise/--observation-noise", **given(**noise))


def fit_problem(
    problem,
    out: Path,
    samples: int,
    noise: dict,
    collect_changes: dict | None = None,
    focus_fraction: float = 0.0,
    train_changes: dict | None = None,
):
    """Collect and fit one problem's model into `out` (data, model, world.yaml); returns the
    collect config, the noisy arm's robot config and the seconds it took. `collect_changes`:
    collect fields other than configs/collect/panda.yaml's (label, pair_order). With
    `focus_fraction`, that share of the collection's lines starts or ends at the problem's
    start or goal (collect's `focus`); `train_changes`: train fields other than
    configs/train/panda_fk.yaml's (calibration_bins, noise_floor)."""
    began = time.perf_counter()
    collect, robot = collect_problem(problem, out, samples, noise, collect_changes, focus_fraction)
    train = load_config(TrainConfig, CONFIGS / "train" / "panda_fk.yaml")
    common = {"world": collect.world, "seed": problem.index}
    train = replace_fields(train, "mbm.py", **common, **(train_changes or {}))
    stages.run_train(train, out / "data", out / "model")
    return collect, robot, time.perf_counter() - began


def collect_problem(
    problem,
    out: Path,
    samples: int,
    noise: dict,
    collect_changes: dict | None = None,
    focus_fraction: float = 0.0,
):
    """Collect one problem's pairs into `out` (data, world.yaml), as fit_problem does; returns
    the collect config and the noisy arm's robot config."""
    world = write_world(problem, out / "world.yaml")
    common = {"world": world, "seed": problem.index}
    collect = load_config(CollectConfig, CONFIGS / "collect" / "panda.yaml")
    robot = noisy_panda(noise)
    update = {**common, "samples": samples, "robot": robot}
    if focus_fraction:
        names = make_robot(robot).chain.get_joint_parameter_names()
        focus = [list(q) for q in motion_plan_request(problem.request, names)]
        # A batch's pairs are kept in time order up to `samples`: batches of ten whole lines
        # (about 500 pairs) keep the lines' ends, where a line to the goal hovers.
        update |= {"focus": focus, "focus_fraction": focus_fraction, "robots_per_batch": 10}
    collect = replace_fields(collect, "mbm.py", **update, **(collect_changes or {}))
    stages.run_collect(collect, out / "data")
    return collect, robot


def solve(problem, args, out: Path) -> list[dict[str, Any]]:
    """Collect, fit, plan both planners and execute one problem; its row per planner. With
    `--replan` a model fitted before is kept (and its collect + fit time)."""
    noise = {"motion_noise": args.motion_noise, "observation_noise": args.observation_noise}
    earlier = out / "rows.json"
    if args.replan and earlier.exists():
        robot, model_s = noisy_panda(noise), json.loads(earlier.read_text())[0]["model_s"]
    else:
        _, robot, model_s = fit_problem(
            problem,
            out,
            args.samples,
            noise,
            given(label=args.label, pair_order=args.pair_order),
            args.focus,
            given(calibration_bins=args.calibration_bins, noise_floor=args.noise_floor),
        )
    world = out / "world.yaml"
    common = {"world": world, "seed": problem.index}
    arm = make_robot(robot)
    start, goal = motion_plan_request(problem.request, arm.chain.get_joint_parameter_names())
    scene = load_world_for("arm", world)
    rows = []
    plan = load_config(PlanConfig, CONFIGS / "plan" / "panda.yaml")
    settings = {**common, "start": tuple(start), "goal": tuple(goal), "delta": args.delta}
    settings |= {"time": args.time, "trials": args.trials, "robot": robot}
    for name, planner, validator, risk, step in (
        ("CCGP-MP", args.planner or plan.planner, plan.validator, args.risk, plan.range),
        ("RRTConnect", "RRTConnect", GeometricValidatorConfig(), None, None),  # OMPL's range
    ):
        update = {"planner": planner, "validator": validator, "risk": risk, "range": step}
        config = replace_fields(plan, "mbm.py", **settings, **update)
        row = {"family": problem.family, "problem": problem.index, "planner": name}
        try:
            with intra_op_threads(config.threads):
                predictor = load_predictor(out / "model", config, scene, arm)
                row |= plan_and_execute(config, predictor, scene, arm).row()
        except CcgpError as exc:  # e.g. a start or goal that fails the chance constraint
            row |= {"solved": False, "error": str(exc).splitlines()[0]}
        row["model_s"] = model_s
        rows.append({k: v for k, v in row.items() if k != "states"})
    atomic_write_json(out / "rows.json", rows)
    return rows


COLUMNS = [
    "family",
    "planner",
    "problems",
    "solved",
    "start or goal refused",
    "median planning time (s)",
    "median length (rad)",
    "median execution success",
    "collect + fit (s)",
]


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One table row per family and planner (medians over the solved problems)."""
    table = []
    for family in dict.fromkeys(r["family"] for r in rows):
        for planner in ("CCGP-MP", "RRTConnect"):
            group = [r for r in rows if r["family"] == family and r["planner"] == planner]
            solved = [r for r in group if r["solved"]]

            def median(key: str, solved=solved) -> float:
                return float(np.median([r[key] for r in solved])) if solved else float("nan")

            values = [
                family,
                planner,
                len(group),
                f"{100 * len(solved) / len(group):.0f} %",
                sum("error" in r for r in group),
                median("planning_time_s"),
                median("length"),
                f"{100 * median('success_rate'):.1f} %",
                float(np.median([r["model_s"] for r in group])),
            ]
            table.append(dict(zip(COLUMNS, values, strict=True)))
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--families", nargs="+", default=["table_pick", "box", "bookshelf_small"])
    parser.add_argument("--problems", type=int, default=20)
    parser.add_argument("--samples", type=int, default=1500)
    parser.add_argument("--delta", type=float, default=0.05)
    parser.add_argument("--time", type=float, default=30.0)
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--out", type=Path, default=REPO / "runs" / "mbm")
    parser.add_argument("--cache", type=Path, default=None)
    parser.add_argument("--planner", help="CCGP-MP's planner (default: panda.yaml's RRTConnect)")
    parser.add_argument("--risk", type=float, help="CCGP-MP's path budget (default: per state)")
    parser.add_argument("--motion-noise", type=float, help="rad^2 a step (default: arm7's)")
    parser.add_argument("--observation-noise", type=float, help="rad^2 (default: arm7's)")
    parser.add_argument(
        "--label", choices=["state", "swept", "swept_noise"], help="collect's (default: swept)"
    )
    parser.add_argument(
        "--pair-order", choices=["time", "rollouts"], help="collect's (default: panda.yaml's, time)"
    )
    parser.add_argument(
        "--focus",
        type=float,
        default=0.0,
        help="share of collection lines from or to the problem's start or goal (default 0)",
    )
    parser.add_argument(
        "--calibration-bins", type=int, default=1, help="train's calibration_bins (default 1)"
    )
    parser.add_argument(
        "--noise-floor", type=float, help="train's noise_floor, m^2 (default: the config's)"
    )
    parser.add_argument(
        "--replan", action="store_true", help="plan and execute again with the models in --out"
    )
    args = parser.parse_args()
    cache = args.cache or cache_dir()
    rows, began = [], time.perf_counter()
    for family in args.families:
        for problem in problems(family, args.problems, cache):
            out = args.out / family / f"{problem.index:04d}"
            done = out / "rows.json"
            done = json.loads(done.read_text()) if done.exists() and not args.replan else None
            rows += done or solve(problem, args, out)
            for r in rows[-2:]:
                outcome = r.get("error") or f"success {r.get('success_rate')}"
                print(f"{family} {problem.index} {r['planner']}: {outcome}", flush=True)
    print(markdown_table(summarise(rows), COLUMNS))
    print(f"wall time {time.perf_counter() - began:.0f} s")


if __name__ == "__main__":
    main()
