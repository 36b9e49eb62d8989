"""The docs' config reference is the one the schemas generate, and the README's Python example
runs as written."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from ccgp_torch.config import CollectConfig, TrainConfig, load_config
from ccgp_torch.docs import END, START, reference_markdown
from ccgp_torch.stages import run_collect, run_train
from tests.helpers import REPO


def test_config_reference_is_in_sync():
    text = (REPO / "docs" / "config.md").read_text()
    inside = text[text.index(START) + len(START) : text.index(END)]
    assert inside.strip() == reference_markdown().strip(), "run `make docs` to regenerate"


def _python_example() -> str:
    text = (REPO / "README.md").read_text()
    section = text[text.index("## Python\n") :]
    return section[section.index("```python\n") + 10 : section.index("```\n", 1)]


@pytest.mark.slow
def test_the_python_example_runs_as_written(tmp_path):
    # The example reads the checkpoint `make demo` trains: a smaller one stands in for it, in a
    # directory that holds the repository's configs.
    (tmp_path / "configs").symlink_to(REPO / "configs")
    collect = load_config(CollectConfig, REPO / "configs/collect/linear.yaml", ["samples=400"])
    run_collect(collect, tmp_path / "runs/demo/data")
    train = load_config(TrainConfig, REPO / "configs/train/exact_rbf.yaml", ["iterations=20"])
    run_train(train, tmp_path / "runs/demo/data", tmp_path / "runs/demo/model")
    script = tmp_path / "example.py"
    script.write_text(_python_example())
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, env=env
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].startswith("E[d]:") and lines[1].startswith("edge safe:")
    assert lines[2].startswith("solved: True") and "executions succeeded" in lines[-1]
