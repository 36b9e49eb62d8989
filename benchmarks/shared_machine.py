"""Per-edge planning time on an idle machine and beside one busy process, by thread setting.

    python benchmarks/shared_machine.py [--repeats 3]

The planar 3-link arm of the arm tutorial (configs/collect/arm3.yaml, configs/train/arm3_fk.yaml, an
exact FK-kernel GP on 1600 pairs) plans configs/plan/arm3.yaml (RRT, certified validator, the
same OMPL seed, hence the same tree) with the plan config's `threads: 1` and with
`threads: null` (torch's default: one thread per core). "Busy" runs a second Python process
beside it that multiplies 800 x 800 matrices with every core (numpy's default threads), as
another user's job would. Prints the median per-edge time (validator edge time / edges) of
`--repeats` plans and its ratio to the idle one.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import markdown_table

from ccgp_torch.config import CollectConfig, PlanConfig, TrainConfig, load_config
from ccgp_torch.gp.loading import load_predictor
from ccgp_torch.planning.workflow import plan_and_execute
from ccgp_torch.robots import make_robot
from ccgp_torch.stages import load_world_for, run_collect, run_train

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
HOG = "import numpy as np\na = np.random.rand(800, 800)\nwhile True:\n    a @ a\n"


def edge_ms(checkpoint: Path, threads: int | None, repeats: int) -> float:
    """Median per-edge time (ms) of `repeats` plans of configs/plan/arm3.yaml."""
    config = load_config(PlanConfig, CONFIGS / "plan" / "arm3.yaml", ["trials=0"])
    config = config.model_copy(update={"threads": threads})
    world = load_world_for("arm", config.world)
    robot = make_robot(config.robot)
    predictor = load_predictor(checkpoint, config, world, robot)
    times = []
    for _ in range(repeats):
        outcome = plan_and_execute(config, predictor, world, robot)
        times.append(outcome.validator.stats.edge_time_ms)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        data, model = Path(tmp) / "data", Path(tmp) / "model"
        run_collect(load_config(CollectConfig, CONFIGS / "collect" / "arm3.yaml"), data)
        run_train(load_config(TrainConfig, CONFIGS / "train" / "arm3_fk.yaml"), data, model)
        rows = []
        for threads in (1, None):
            idle = edge_ms(model, threads, args.repeats)
            hog = subprocess.Popen([sys.executable, "-c", HOG])
            try:
                time.sleep(1.0)  # let it start its threads
                busy = edge_ms(model, threads, args.repeats)
            finally:
                hog.kill()
                hog.wait()
            rows.append(
                {
                    "threads": "1 (default)" if threads == 1 else "torch default",
                    "idle ms/edge": idle,
                    "busy ms/edge": busy,
                    "busy / idle": busy / idle,
                }
            )
    print(markdown_table(rows, ["threads", "idle ms/edge", "busy ms/edge", "busy / idle"]))


if __name__ == "__main__":
    main()
