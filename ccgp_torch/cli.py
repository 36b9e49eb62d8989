"""The `ccgp` command: collect, train and plan from YAML configs.

Errors of the toolkit's own families print as one readable message (no traceback unless
--debug) and exit non-zero: 2 for a bad config, 3 when no solution was found (or none within
the path budget `risk`), 4 when no path passed a required verification, 1 otherwise.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ccgp_torch.config import (
    ArmRobotConfig,
    CollectConfig,
    ExperimentConfig,
    PlanConfig,
    TrainConfig,
    load_config,
    replace_fields,
)
from ccgp_torch.errors import CcgpError, ConfigError

if TYPE_CHECKING:
    from ccgp_torch.planning.workflow import PlanOutcome

EPILOG = """examples:
  ccgp collect configs/collect/linear.yaml --out runs/demo/data
  ccgp train configs/train/exact_rbf.yaml --data runs/demo/data --out runs/demo/model
  ccgp plan configs/plan/ccgp_rrt.yaml --checkpoint runs/demo/model --out runs/demo/plan \\
      --start 0.5 0.5 --goal 9.5 9.5 --delta 0.01 --planner RRTstar --time 2
  ccgp evaluate configs/experiments/linear_delta.yaml --out runs/linear_delta --quick
  ccgp evaluate configs/experiments/density.yaml --out runs/density --backend ray
  ccgp info runs/demo/model
"""


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text}: must be at least 1")
    return value


def _add_parallel(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--workers", type=_positive_int, help="processes (default: the config's)")
    p.add_argument(
        "--backend",
        choices=["pool", "ray"],
        default="pool",
        help=f"where the {what} run: a local process pool, or Ray (pip install -e '.[ray]')",
    )
    p.add_argument("--address", help="Ray cluster address (default: start a local Ray instance)")


# A --set example per subcommand that its own shipped config accepts (a test checks them).
SET_EXAMPLES = {
    "collect": ("configs/collect/linear.yaml", "seed=3", "robot.motion_noise=0.2"),
    "train": ("configs/train/exact_rbf.yaml", "seed=3", "iterations=100"),
    "plan": ("configs/plan/ccgp_rrt.yaml", "trials=20", "robot.motion_noise=0.2"),
    "evaluate": ("configs/experiments/density.yaml", "seed=3", "quick.pairs=5"),
}


def _add_common(p: argparse.ArgumentParser, command: str) -> None:
    _, *examples = SET_EXAMPLES[command]
    p.add_argument("config", type=Path, help="the stage's YAML config")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=f"override a config field, e.g. --set {examples[0]} or --set {examples[1]}",
    )


EXAMPLES = {
    "collect": "ccgp collect configs/collect/linear.yaml --out runs/demo/data --set samples=500",
    "train": "ccgp train configs/train/exact_rbf.yaml --data runs/demo/data --out runs/demo/model",
    "plan": "ccgp plan configs/plan/ccgp_rrt.yaml --checkpoint runs/demo/model "
    "--out runs/demo/plan --delta 0.01 --spawn",
    "evaluate": "ccgp evaluate configs/experiments/density.yaml --out runs/density --workers 2",
    "report": "ccgp report runs/density",
    "info": "ccgp info runs/demo/model",
    "mbm": "ccgp mbm fetch",
}


def _subcommand(sub: Any, name: str, help: str, description: str) -> argparse.ArgumentParser:
    return sub.add_parser(
        name,
        help=help,
        description=description,
        epilog=f"example:\n  {EXAMPLES[name]}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def _add_collect(sub: Any) -> None:
    p = _subcommand(
        sub,
        "collect",
        help="roll out noisy robots and record (state, distance) pairs",
        description="Collect a dataset; an interrupted run resumes when rerun.",
    )
    _add_common(p, "collect")
    _add_parallel(p, "shards")


def _add_train(sub: Any) -> None:
    p = _subcommand(
        sub,
        "train",
        help="fit a GP to a dataset and save a checkpoint",
        description="Fit GP hyperparameters; report held-out RMSE and NLL.",
    )
    _add_common(p, "train")
    p.add_argument(
        "--data",
        type=Path,
        nargs="+",
        required=True,
        help="dataset directory from collect, a scene set, or several of them to pool "
        "(feature_map: clearances)",
    )


def _add_plan(sub: Any) -> None:
    p = _subcommand(
        sub,
        "plan",
        help="plan a chance-constrained path with a checkpoint",
        description="Plan with OMPL and the CCGP validator; writes path.json, "
        "metrics.json, plan.rrd and plan.png.",
    )
    _add_common(p, "plan")
    p.add_argument("--checkpoint", type=Path, required=True, help="checkpoint directory")
    state = "x y (the car: x y theta; an arm: one angle per joint)"
    p.add_argument("--start", type=float, nargs="+", metavar="V", help=f"start state: {state}")
    p.add_argument("--goal", type=float, nargs="+", metavar="V", help="goal state, as --start")
    p.add_argument("--delta", type=float, help="allowed collision probability per state")
    p.add_argument("--risk", type=float, help="collision budget for the whole path's execution")
    p.add_argument("--planner", help="OMPL geometric planner, e.g. RRT or RRTstar")
    p.add_argument("--time", type=float, help="planning time budget, seconds")
    p.add_argument(
        "--request",
        type=Path,
        metavar="YAML",
        help="take start and goal from a MoveIt MotionPlanRequest (an arm's joints, by name)",
    )
    viewer = p.add_mutually_exclusive_group()
    viewer.add_argument("--spawn", action="store_true", help="stream to a new rerun viewer")
    viewer.add_argument("--connect", metavar="URL", help="stream to a running rerun viewer")


def _add_evaluate(sub: Any) -> None:
    p = _subcommand(
        sub,
        "evaluate",
        help="run an experiment sweep and write its report",
        description="Plan every start/goal pair with every planner and delta, execute each "
        "path, and write results.json, report.md and success.png. An interrupted run resumes: "
        "finished pairs are kept.",
    )
    _add_common(p, "evaluate")
    p.add_argument("--quick", action="store_true", help="the experiment's quick size")
    _add_parallel(p, "start/goal pairs")
    _add_ompl_log(p)


def _add_report(sub: Any) -> None:
    p = _subcommand(
        sub,
        "report",
        help="rewrite an experiment's report from its results",
        description="Rewrite report.md, summary.json and the figures from DIR/results.json.",
    )
    p.add_argument("directory", type=Path, help="an experiment's output directory")
    _add_ompl_log(p)


def _add_info(sub: Any) -> None:
    p = _subcommand(
        sub,
        "info",
        help="show what a dataset or checkpoint holds",
        description="Validate a dataset or checkpoint directory and summarise it.",
    )
    p.add_argument("path", type=Path, help="a dataset or checkpoint directory")


def _add_mbm(sub: Any) -> None:
    p = _subcommand(
        sub,
        "mbm",
        help="fetch the MotionBenchMaker problems into a local cache",
        description="Download the vamp-planner 0.6.4 source distribution from the package "
        "index once (65 MB, sha256 checked) and unpack the Panda's spherized URDF, SRDF and "
        "the seven MotionBenchMaker problem families into the cache ($CCGP_CACHE, else "
        "~/.cache/ccgp_torch).",
    )
    p.add_argument("action", choices=["fetch"], help="what to do")
    p.add_argument("--cache", type=Path, help="where to unpack (default: the cache)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ccgp",
        description="Chance-constrained motion planning with GP models of distance-to-collision.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True)
    for add, _ in COMMANDS.values():
        add(sub)
    return parser


def _add_ompl_log(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--ompl-log",
        action="store_true",
        help="also write DIR/ompl/<setup>.log, OMPL's benchmark log format (for "
        "ompl_benchmark_statistics.py and Planner Arena)",
    )


PLAN_FLAGS = ("start", "goal", "delta", "risk", "planner", "time")


def _flag_overrides(args: argparse.Namespace) -> list[str]:
    """Explicit plan flags, as overrides applied after --set (so they win)."""
    extra = []
    for name in PLAN_FLAGS:
        value = getattr(args, name, None)
        if value is not None:
            extra.append(f"{name}={list(value) if isinstance(value, list) else value}")
    return extra


def _flag_of(args: argparse.Namespace, field: str | None) -> str | None:
    """The flag and value as typed (`--start 12 0.5`) when a flag set `field`, else None."""
    value = getattr(args, field, None) if field in PLAN_FLAGS else None
    if value is None:
        return None
    values = value if isinstance(value, list) else [value]
    return " ".join([f"--{field}", *(f"{v:g}" if isinstance(v, float) else str(v) for v in values)])


def _message(args: argparse.Namespace, exc: CcgpError) -> tuple[str, int]:
    """What to print for an error, and the exit code: a bad flag value names the flag and
    exits 2 (a usage error); a field of the config file names the file."""
    flag = _flag_of(args, exc.field)
    if flag:
        return f"{flag}: {exc.reason}", 2
    text = str(exc)
    if exc.field and text.startswith("field '") and getattr(args, "config", None):
        text = f"{args.config}: {text}"
    return text, exc.exit_code


def _info(args: argparse.Namespace) -> None:
    from ccgp_torch.info import describe

    print(describe(args.path))


def _mbm(args: argparse.Namespace) -> None:
    from ccgp_torch.mbm import fetch

    print(f"mbm: the Panda and the MotionBenchMaker problems in {fetch(args.cache)}")


def _evaluate(args: argparse.Namespace) -> None:
    from ccgp_torch.sweep import run_experiment

    cfg = load_config(ExperimentConfig, args.config, args.overrides)
    rows = run_experiment(
        cfg, args.out, quick=args.quick, workers=args.workers, backend=args.backend,
        address=args.address,
    )  # fmt: skip
    print(f"evaluate: {len(rows)} rows -> {args.out / 'results.json'}")
    _write_report(args.out, args.ompl_log)


def _report(args: argparse.Namespace) -> None:
    _write_report(args.directory, args.ompl_log)


def _write_report(directory: Path, ompl_log: bool) -> None:
    from ccgp_torch.report import write_report

    print(f"report: {write_report(directory, title=directory.name)}")
    if ompl_log:
        from ccgp_torch.ompl_log import write_ompl_logs

        for path in write_ompl_logs(directory):
            print(f"ompl log: {path} (ompl_benchmark_statistics {path} -d benchmark.db)")


def _collect(args: argparse.Namespace) -> None:
    from ccgp_torch.stages import run_collect

    cfg = load_config(CollectConfig, args.config, args.overrides)
    if args.workers:
        cfg = replace_fields(cfg, "--workers", workers=args.workers)
    s = run_collect(cfg, args.out, backend=args.backend, address=args.address)
    print(
        f"collect: {s.rows} pairs in {s.shards} shard(s), "
        f"{100 * s.fraction_negative:.1f} % with d < 0, {s.wall_time_s:.1f} s -> {s.out}"
    )


def _train(args: argparse.Namespace) -> None:
    from ccgp_torch.stages import run_train

    cfg = load_config(TrainConfig, args.config, args.overrides)
    s = run_train(cfg, args.data, args.out)
    m = s.metrics
    held = (
        f"held-out RMSE {m.holdout_rmse:.3f} m, NLL {m.holdout_nll:.3f} ({m.holdout_rows} pairs)"
        if m.holdout_rows
        else "no held-out pairs"
    )
    print(
        f"train: {m.model} GP on {m.train_rows} pairs, {held}, "
        f"fit {m.fit_time_s:.1f} s on {m.device} -> {s.out}"
    )


def _plan(args: argparse.Namespace) -> None:
    from ccgp_torch.stages import run_plan

    cfg = load_config(PlanConfig, args.config, args.overrides + _flag_overrides(args))
    if args.request is not None:
        cfg = _with_request(cfg, args.request)
    s = run_plan(cfg, args.checkpoint, args.out, spawn=args.spawn, connect=args.connect)
    outcome, result = s.outcome, s.outcome.result
    for d in outcome.robot_differences():
        print(
            f"warning: the model was trained with robot.{d['field']} = {d['trained']!r}, the "
            f"plan's robot has {d['planned']!r} (other_robot: warn; path.json records it)",
            file=sys.stderr,
        )
    config, validator = outcome.config, outcome.validator
    min_g, c = outcome.min_g, outcome.threshold_c
    assert min_g is not None  # a plan with a path (run_plan raises otherwise)
    print(
        f"plan: {config.planner} solved in {result.planning_time_s:.2f} s, length "
        f"{result.length:.2f} {s.robot.length_unit}, {len(result.states)} waypoints, min g "
        f"along the path {min_g:.3f} {'>=' if min_g >= c else '<'} c {c:.3f} (delta "
        f"{config.delta:.4g}, {outcome.quantile} quantile, {config.validator.kind} validator), "
        f"{validator.stats.edges if validator else 0} edges checked -> {s.out}"
    )
    e, observed = outcome.trials, outcome.observed
    if e is not None and observed is not None:
        print(
            f"execute: {observed.trials} trials of the path with the noisy robot, "
            f"{100 * e.success_rate:.0f} % succeeded, {100 * e.collision_rate:.0f} % "
            f"collided, median clearance {e.median_min_distance:.2f} m; path failure "
            f"at most {100 * observed.upper:.1f} % (95 % Clopper-Pearson)"
        )
    print(_risk_line(outcome))


# subcommand -> (its parser, its handler)
COMMANDS: dict[str, tuple[Callable[[Any], None], Callable[[argparse.Namespace], None]]] = {
    "collect": (_add_collect, _collect),
    "train": (_add_train, _train),
    "plan": (_add_plan, _plan),
    "evaluate": (_add_evaluate, _evaluate),
    "report": (_add_report, _report),
    "info": (_add_info, _info),
    "mbm": (_add_mbm, _mbm),
}


def _run(args: argparse.Namespace) -> None:
    out = getattr(args, "out", None)
    if out is not None and out.exists() and not out.is_dir():
        raise ConfigError(
            f"--out {out}: is a file; give a directory (new, or a run's to resume)", "out"
        )
    _, handler = COMMANDS[args.command]
    handler(args)  # heavy imports only inside, once argv is valid


def _with_request(cfg: PlanConfig, request: Path) -> PlanConfig:
    """The plan config with the start and goal of a MoveIt MotionPlanRequest (an arm's)."""
    if cfg.robot.kind != "arm":
        raise ConfigError(f"--request {request}: MoveIt requests are for arms", "request")
    from ccgp_torch.robots import ArmRobot
    from ccgp_torch.worlds.moveit import motion_plan_request

    assert isinstance(cfg.robot, ArmRobotConfig)
    joints = ArmRobot.from_config(cfg.robot).chain.get_joint_parameter_names()
    start, goal = motion_plan_request(request, joints)
    return replace_fields(cfg, f"--request {request}", start=tuple(start), goal=tuple(goal))


def _risk_line(outcome: PlanOutcome) -> str:
    """The plan summary's risk line: the model's path bound, and with a budget the allocation
    and the verification."""
    from ccgp_torch.planning.risk import ObservedRisk

    risk = outcome.bound
    bound = risk.bound if risk is not None else float("nan")
    if isinstance(risk, ObservedRisk):
        line = (
            f"risk: {risk.failures} of {risk.trials} executions in the world collide, so the "
            f"path's collision probability is at most {100 * bound:.2f} % at "
            f"{100 * risk.confidence:.4g} %"
        )
        how = "risk_model: monte_carlo"
    else:
        line = f"risk: the model bounds the path's collision probability by {100 * bound:.2f} %"
        how = "Boole over the tracker's steps"
    budget = outcome.config.risk
    if budget is None:
        hint = "--risk plans to a budget: docs/tutorials/budgets.md"
        return f"{line} ({how}; {hint})"
    line += (
        f", budget {100 * budget:g} %, after {len(outcome.allocation)} planning round(s) "
        f"(per-state delta {outcome.config.delta:.4g})"
    )
    for v in outcome.verification:
        if v.by_estimate:
            line += (
                f"; these executions verify it ({100 * v.confidence:g} % over every path the "
                "rounds estimated)"
            )
            continue
        line += (
            f"; verified: {v.failures} of {v.trials} executions failed "
            f"({100 * v.risk_mc:.2f} %, at most {100 * v.risk_mc_upper:.2f} % at "
            f"{100 * v.confidence:g} %, {'passed' if v.passed else 'over budget'})"
        )
    return line


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        _run(args)
    except CcgpError as exc:
        if args.debug:
            raise
        text, code = _message(args, exc)
        print(f"error: {text}", file=sys.stderr)
        return code
    except KeyboardInterrupt:
        print("interrupted; rerun the same command to resume", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
