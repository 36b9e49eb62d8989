"""Schemas of the collect and train stages (and what every stage config shares)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from ccgp_torch.config.base import FORMAT_VERSION, WAYPOINT_SPACING, Frozen, _resolve_path
from ccgp_torch.config.robots import LinearRobotConfig, RobotConfig


class StageConfig(Frozen):
    """Fields every stage config has: its world and its seed."""

    format_version: Literal[1] = Field(FORMAT_VERSION, description="File format version.")
    seed: int = Field(
        0, ge=0, description="One seed fixes worlds, rollouts, training and planning."
    )
    world: Path = Field(description="World YAML, relative to this config file.")

    _resolve_world = field_validator("world")(_resolve_path)


class StageThreads(Frozen):
    """The threads of a stage that computes (collect, train; a plan's are PlannerSettings')."""

    threads: int | None = Field(
        1,
        ge=1,
        description="torch and BLAS threads of the stage (each collection worker's). One keeps a "
        "stage's time on a shared machine near its idle time, where more spin-wait for cores "
        "another process holds, and its floats the same on every machine "
        "(benchmarks/shared_machine.py); null = torch's default.",
    )


class CollectConfig(StageConfig, StageThreads):
    robot: RobotConfig = Field(LinearRobotConfig(), description="The noisy robot (linear, dubins).")
    samples: int = Field(2000, gt=0, description="State-distance pairs to collect (a scene's).")
    scenes: int = Field(
        0,
        ge=0,
        description="0: collect in `world`. N > 0: in the N worlds that the world file's "
        "`random:` generator draws with its seed, seed + 1, ..., one dataset of `samples` pairs "
        "each (OUT/scene-<seed>/, OUT/meta.json lists them), for a model of any such world "
        "(train's feature_map: clearances).",
    )
    label_state: Literal["estimate", "true"] = Field(
        "true",
        description="Whose position labels the distance: the estimator's (the paper) or the true "
        "(the one an execution collides with).",
    )
    label: Literal["state", "swept", "swept_noise"] = Field(
        "state",
        description="What labels a step: the signed distance at the state it ends in (the "
        "paper's), or the minimum over the segment it moved along, for steps that start free "
        "(swept: the event an execution counts as a collision; the arms' configs use it, "
        "whose steps sweep their links far). A swept label also holds the nominal motion's "
        "geometry, which depends on the direction the robot came from (the GP's state input "
        "averages over it) and which the validator checks along the edge again: for the planar "
        "robots it over-predicts and closes a 2 m doorway. swept_noise (the linear robot's "
        "config): the waypoint's map clearance plus what the noisy step sweeps beyond its "
        "nominal step (d_geom(w) + swept minimum - the minimum of d_geom from the previous "
        "target to w), the noise's part alone (docs/results.md, section 9.3).",
    )
    record_swept: bool = Field(
        False,
        description="Also record each step's swept minimum beside a state label (NaN for a "
        "step that starts in collision), for train's `calibration_label: swept`.",
    )
    focus: list[list[float]] = Field(
        [],
        description="States a share of the collection's paths start or end at (a task's start "
        "and goal, e.g. an MBM grasp): the noisy robot then spends steps where the task's "
        "executions do, hovering at a goal. With `pair_order: time` a batch's pairs are kept "
        "in time order up to `samples`, so keep `robots_per_batch` whole paths below `samples` "
        "pairs for the paths' ends to be kept (or take `pair_order: rollouts`). Empty: the "
        "paper's uniform random paths.",
    )
    focus_fraction: float = Field(
        0.5, ge=0, le=1, description="The share of paths anchored at a `focus` state."
    )
    line_margin: float = Field(
        2.0, ge=0, description="Random lines' endpoints are uniform over the bounds grown by this."
    )
    waypoint_spacing: float = Field(
        WAYPOINT_SPACING, gt=0, description="Spacing of the tracked waypoints, m."
    )
    robots_per_batch: int = Field(100, gt=0, description="Robots rolled out at once.")
    pair_order: Literal["time", "rollouts"] = Field(
        "rollouts",
        description="Which of a batch's pairs a shard keeps when the batch has more than it "
        "needs: `rollouts`, whole rollouts one after another, as an execution makes them (its "
        "conformal quantiles cover whole rollouts within 0.6 points where `time`'s miss up to "
        "1.4: docs/results.md, 9.2), or `time`, every robot's first steps (a 1000-pair shard "
        "of 100 lines holds each line's first ~10; the default until 2026-12-21, the order of "
        "the results measured before it).",
    )
    shard_size: int = Field(1000, gt=0, description="Pairs per dataset shard.")
    workers: int = Field(1, ge=1, description="Processes collecting shards (1 = in process).")

    @field_validator("label_state", mode="before")
    @classmethod
    def _yaml_true(cls, v: Any) -> Any:
        """YAML reads an unquoted `label_state: true` as a boolean; it means the true state."""
        return "true" if v is True else v


class TrainConfig(StageConfig, StageThreads):
    model: Literal["exact", "sgpr", "svgp"] = Field(
        "exact",
        description="GP model: exact, SGPR (sparse, full batch) or SVGP (sparse, minibatches).",
    )
    kernel: Literal["rbf", "fk"] = Field(
        "rbf",
        description="ScaleKernel(RBF with ARD) on the GP inputs, or the forward-kinematics kernel "
        "(an arm's: an isotropic RBF on its links' control points, Das & Yip).",
    )
    feature_map: Literal["auto", "identity", "se2", "clearances"] = Field(
        "auto",
        description="GP inputs: the state, or (x, y, cos theta, sin theta) for (x, y, theta); "
        "auto = se2 for the Dubins car (ignored by kernel fk); clearances (the linear robot's): "
        "its distances to the nearest and second-nearest obstacle of the world it is in, the "
        "inputs of a model that plans in any world (train it on a scene set: collect's "
        "`scenes`).",
    )
    prior_mean: Literal["constant", "zero", "geometric"] = Field(
        "geometric",
        description="The GP's prior mean: a learned constant; 0 m (the paper's code: GPy's "
        "default), so that states far from the data get P(d < 0) = 1/2; or geometric: the exact "
        "signed distance at the nominal state, from the world, with the GP modelling what the "
        "noise adds to it.",
    )
    calibration: Literal["none", "conformal"] = Field(
        "conformal",
        description="Quantiles of the chance constraint: Gaussian (erfinv), or split-conformal "
        "from the held-out pairs (a finite-sample guarantee P(d < E[d] - q sigma) <= delta on "
        "data like the collection's; needs held-out pairs and delta >= 1 / (held + 1)).",
    )
    calibration_bins: int = Field(
        1,
        ge=1,
        description="Conformal quantiles in this many bins of the predicted E[d] (equal "
        "numbers of held-out pairs; Mondrian conformal): the guarantee holds within each bin, "
        "near contact as well as far from it, and the chance constraint takes the largest "
        "bin's quantile (the path bound each state's own bin). 1: one quantile over all pairs.",
    )
    calibration_label: Literal["label", "swept"] = Field(
        "label",
        description="What the conformal scores compare E[d] with at the held-out pairs: the "
        "label the GP fits, or the step's swept minimum (a dataset collected with "
        "`record_swept`; steps that start in collision are left out), so that a model of the "
        "state's distance bounds the step's event.",
    )
    inducing_points: int = Field(
        100, gt=0, description="SGPR/SVGP: inducing points (learned; start at training states)."
    )
    optimizer: Literal["adam", "lbfgs"] = Field(
        "adam", description="Adam, or L-BFGS (exact and SGPR only: full-batch objectives)."
    )
    iterations: int = Field(
        150, gt=0, description="Optimiser steps (L-BFGS: at most) on the training objective."
    )
    learning_rate: float = Field(0.05, gt=0, description="Adam learning rate (L-BFGS step).")
    noise_floor: float = Field(
        1e-4,
        gt=0,
        description="Lower bound of the GP's noise variance, in the labels' units squared "
        "(m^2); GPyTorch's default. An arm's millimetre residuals sit at it (sd 1 cm): a lower "
        "floor fits them better by held-out NLL but makes the model bolder where the world is "
        "nearest (docs/results.md, section 11).",
    )
    noise: Literal["constant", "geometric"] = Field(
        "constant",
        description="The GP's noise variance: one for every state, or geometric: a function of "
        "the state's d_geom (floor + exp of a piecewise-linear log-variance between "
        "noise_knots, fitted with the rest; gp/noise.py), since what the noise adds to the map "
        "depends on how near the nearest surface is (docs/results.md 12.4). Needs model exact "
        "and prior_mean geometric.",
    )
    noise_knots: list[float] | None = Field(
        None,
        description="A geometric noise's d_geom knots, metres, increasing. null: 0, 0.005, "
        "0.01, 0.025, 0.05, 0.1, 0.2 for an arm; 0, 0.25, 0.5, 1, 2, 4 for a planar robot.",
    )
    batch_size: int = Field(1024, gt=0, description="SVGP: pairs per minibatch.")
    holdout_fraction: float = Field(
        0.2,
        ge=0,
        lt=1,
        description="Fraction of pairs held out (whole rollouts) for RMSE/NLL and calibration.",
    )
    holdout_scenes: Literal["random", "last"] = Field(
        "random",
        description="Which scenes pooled data hold out (holdout_fraction of them): a seeded "
        "random choice, or the last ones given (`--data FIT ... HELD_OUT ...`).",
    )
    train_rows: int | None = Field(
        None,
        gt=1,
        description="At most this many pairs (whole rollouts) fit the GP; the others are held "
        "out too. Collect more pairs than the GP should fit and the rest calibrate the conformal "
        "quantiles: a fit costs O(n^3) in its pairs, calibration O(n) (about 8000 held-out "
        "pairs put the coverage within a point of nominal; docs/results.md 9.2). null: "
        "1 - holdout_fraction of the pairs.",
    )
    device: Literal["auto", "cpu", "cuda"] = Field("auto", description="Where the GP runs.")
    dtype: Literal["float64", "float32"] = Field("float64", description="GP numerics dtype.")

    @model_validator(mode="after")
    def _optimizer_fits_model(self) -> TrainConfig:
        if self.model == "svgp" and self.optimizer == "lbfgs":
            raise ValueError("optimizer 'lbfgs' needs a full-batch objective; use adam for svgp")
        if self.calibration == "conformal" and self.holdout_fraction == 0 and not self.train_rows:
            raise ValueError(
                "calibration 'conformal' needs held-out pairs: holdout_fraction > 0 or train_rows"
            )
        if self.calibration_bins > 1 and self.calibration != "conformal":
            raise ValueError("calibration_bins > 1 needs calibration 'conformal'")
        if self.calibration_label == "swept" and self.calibration != "conformal":
            raise ValueError("calibration_label 'swept' calibrates conformal quantiles only")
        if self.noise == "geometric" and (self.model != "exact" or self.prior_mean != "geometric"):
            raise ValueError("noise 'geometric' needs model 'exact' and prior_mean 'geometric'")
        knots = self.noise_knots
        if knots is not None and (len(knots) < 2 or any(np.diff(knots) <= 0)):
            raise ValueError("noise_knots must be 2 or more increasing distances")
        return self
