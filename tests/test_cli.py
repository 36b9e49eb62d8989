"""The CLI's words: help examples that work, error locations as the user wrote them, flags named
in their errors."""

from __future__ import annotations

import argparse

import pytest

from ccgp_torch.cli import EXAMPLES, SET_EXAMPLES, _message, build_parser
from ccgp_torch.config import (
    CollectConfig,
    ExperimentConfig,
    PlanConfig,
    TrainConfig,
    load_config,
    replace_fields,
)
from ccgp_torch.errors import ConfigError, PlanningError
from tests.helpers import REPO

MODELS = {
    "collect": CollectConfig,
    "train": TrainConfig,
    "plan": PlanConfig,
    "evaluate": ExperimentConfig,
}


def _help(command: str) -> str:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[command].format_help()


@pytest.mark.parametrize("command", sorted(SET_EXAMPLES))
def test_every_help_example_of_set_is_accepted_by_its_command(command):
    config, *overrides = SET_EXAMPLES[command]
    text = " ".join(_help(command).split())  # argparse wraps lines
    for override in overrides:
        assert f"--set {override}" in text
        load_config(MODELS[command], REPO / config, [override])  # raises if it is rejected
    assert EXAMPLES[command] in text


def test_an_unknown_key_is_reported_as_written_not_with_the_union_tag(tmp_path):
    cfg = tmp_path / "plan.yaml"
    cfg.write_text("world: w.yaml\nstart: [1, 1]\ngoal: [2, 2]\nvalidator: {kind: certified}\n")
    with pytest.raises(ConfigError) as err:
        load_config(PlanConfig, cfg, ["validator.spacng=0.01"])
    assert "field 'validator.spacng'" in str(err.value) and "certified" not in str(err.value)
    assert err.value.field == "validator.spacng"


def test_a_bad_flag_value_names_the_flag_and_exits_2():
    args = build_parser().parse_args(
        ["plan", "p.yaml", "--out", "o", "--checkpoint", "c", "--start", "12", "0.5"]
    )
    reason = "[12.0, 0.5] lies outside the world bounds [[0.0, 6.0], [0.0, 6.0]]"
    text, code = _message(args, PlanningError(f"field 'start': {reason}", "start", reason))
    assert (text, code) == (f"--start 12 0.5: {reason}", 2)
    # The same field from the config file names the file and keeps the error's code.
    args = build_parser().parse_args(["plan", "p.yaml", "--out", "o", "--checkpoint", "c"])
    text, code = _message(args, PlanningError(f"field 'start': {reason}", "start", reason))
    assert (text, code) == (f"p.yaml: field 'start': {reason}", 1)


def test_workers_below_one_is_refused_by_the_parser(capsys):
    for bad in ("0", "-3", "x"):
        with pytest.raises(SystemExit) as exit_:
            build_parser().parse_args(["collect", "c.yaml", "--out", "o", "--workers", bad])
        assert exit_.value.code == 2
        assert "argument --workers" in capsys.readouterr().err


@pytest.mark.parametrize("stage", ["collect", "train", "plan"])
def test_replace_fields_keeps_every_shipped_config_and_validates_a_change(stage):
    for path in sorted((REPO / "configs" / stage).glob("*.yaml")):
        config = load_config(MODELS[stage], path)
        assert replace_fields(config, "here") == config, path
        assert replace_fields(config, "here", seed=7).seed == 7
        with pytest.raises(ConfigError, match=r"here: invalid configuration\n  field 'seed'"):
            replace_fields(config, "here", seed=-1)


def test_the_package_root_exports_what_a_script_needs():
    import ccgp_torch

    for name in ccgp_torch.__all__:
        assert getattr(ccgp_torch, name).__name__ == name
    with pytest.raises(AttributeError):
        ccgp_torch.no_such_name  # noqa: B018


def test_an_out_that_is_a_file_is_refused_before_any_work(tmp_path, capsys):
    from ccgp_torch.cli import main

    taken = tmp_path / "taken"
    taken.write_text("mine")
    config = str(REPO / "configs/collect/linear.yaml")
    assert main(["collect", config, "--out", str(taken)]) == 2
    assert capsys.readouterr().err.startswith(f"error: --out {taken}: is a file")
    assert taken.read_text() == "mine"


def test_a_world_with_nan_or_inf_is_a_config_error(tmp_path):
    from ccgp_torch.config import load_world_config

    for bad in (".nan", ".inf"):
        world = tmp_path / "w.yaml"
        world.write_text(f"bounds: [[0, 10], [0, {bad}]]\n")
        with pytest.raises(ConfigError, match="field 'bounds.1.1'.*finite"):
            load_world_config(world)
