"""Each stage's time on an idle machine and beside one busy process, by thread setting.

    python benchmarks/shared_machine.py [--repeats 3] [--stages collect train plan]

"Busy" runs a second Python process beside the stage that multiplies 800 x 800 matrices with
every core (numpy's default threads), as another user's job would. Each stage runs with its
config's `threads: 1` (the default) and with `threads: null` (torch's default: one thread per
core):
- collect: configs/collect/linear.yaml (9600 pairs, one worker), wall time;
- train: configs/train/exact_rbf.yaml on that dataset (the exact fit, 100 Adam steps, and the
  conformal step's prediction at 8000 held-out pairs), wall time;
- plan: the planar 3-link arm of the arm tutorial (configs/collect/arm3.yaml,
  configs/train/arm3_fk.yaml, an exact FK-kernel GP on 1600 pairs) planning
  configs/plan/arm3.yaml (RRT, certified validator, the same OMPL seed, hence the same tree):
  the validator's time per edge, and the 100 executions' wall time.
Prints the median of `--repeats` runs of each (idle, busy) and busy / idle.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from common import markdown_table

from ccgp_torch.config import CollectConfig, PlanConfig, TrainConfig, load_config
from ccgp_torch.gp.loading import load_predictor
from ccgp_torch.parallel import intra_op_threads
from ccgp_torch.planning.execution import execute_path
from ccgp_torch.planning.workflow import plan_and_execute
from ccgp_torch.robots import make_robot
from ccgp_torch.stages import load_world_for, run_collect, run_train

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
HOG = "import numpy as np\na = np.random.rand(800, 800)\nwhile True:\n    a @ a\n"


@contextmanager
def busy_machine() -> Iterator[None]:
    """Another process keeps every core busy for the block."""
    hog = subprocess.Popen([sys.executable, "-c", HOG])
    try:
        time.sleep(1.0)  # let it start its threads
        yield
    finally:
        hog.kill()
        hog.wait()


def timed(fn: Callable[[], object]) -> float:
    began = time.perf_counter()
    fn()
    return time.perf_counter() - began


def collect_s(threads: int | None, out: Path) -> float:
    config = load_config(CollectConfig, CONFIGS / "collect" / "linear.yaml", ["workers=1"])
    config = config.model_copy(update={"threads": threads})
    shutil.rmtree(out, ignore_errors=True)
    return timed(lambda: run_collect(config, out))


def train_s(threads: int | None, data: Path, out: Path) -> float:
    config = load_config(TrainConfig, CONFIGS / "train" / "exact_rbf.yaml")
    config = config.model_copy(update={"threads": threads})
    return timed(lambda: run_train(config, data, out))


def plan_ms_and_execute_s(checkpoint: Path, threads: int | None) -> tuple[float, float]:
    """Per-edge time (ms) of a plan of configs/plan/arm3.yaml, and its executions' (s)."""
    config = load_config(PlanConfig, CONFIGS / "plan" / "arm3.yaml")
    config = config.model_copy(update={"threads": threads})
    world = load_world_for("arm", config.world)
    robot = make_robot(config.robot)
    with intra_op_threads(threads):
        predictor = load_predictor(checkpoint, config, world, robot)
        outcome = plan_and_execute(config.model_copy(update={"trials": 0}), predictor, world, robot)
        states = outcome.result.states
        seconds = timed(lambda: execute_path(robot, world, states, config.trials, seed=0))
    assert outcome.validator is not None
    return outcome.validator.stats.edge_time_ms, seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--stages", nargs="+", default=["collect", "train", "plan"])
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        arm_data, arm_model, data = root / "arm_data", root / "arm_model", root / "data"
        if "plan" in args.stages:
            run_collect(load_config(CollectConfig, CONFIGS / "collect" / "arm3.yaml"), arm_data)
            train = load_config(TrainConfig, CONFIGS / "train" / "arm3_fk.yaml")
            run_train(train, arm_data, arm_model)
        if "train" in args.stages:
            collect_s(1, data)
        measures: dict[str, tuple[str, Callable[[int | None], float]]] = {
            "collect, s": ("collect", lambda t: collect_s(t, root / "c")),
            "train, s": ("train", lambda t: train_s(t, data, root / "m")),
            "plan, ms an edge": ("plan", lambda t: plan_ms_and_execute_s(arm_model, t)[0]),
            "execute 100 times, s": ("plan", lambda t: plan_ms_and_execute_s(arm_model, t)[1]),
        }
        for name, (stage, measure) in measures.items():
            if stage not in args.stages:
                continue
            for threads in (1, None):
                idle = statistics.median(measure(threads) for _ in range(args.repeats))
                with busy_machine():
                    busy = statistics.median(measure(threads) for _ in range(args.repeats))
                label = "1 (default)" if threads == 1 else "torch default"
                rows.append(
                    {"stage": name, "threads": label, "idle": idle, "busy": busy,
                     "busy / idle": busy / idle}
                )  # fmt: skip
    print(markdown_table(rows, ["stage", "threads", "idle", "busy", "busy / idle"]))


if __name__ == "__main__":
    main()
