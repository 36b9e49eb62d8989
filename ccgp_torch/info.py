"""`ccgp info PATH`: what a dataset, scene set or checkpoint directory holds, after validating
it."""

from __future__ import annotations

from pathlib import Path

from ccgp_torch.data import DATASET_FORMAT, read_dataset
from ccgp_torch.errors import CcgpError
from ccgp_torch.files import meta_format
from ccgp_torch.gp.checkpoint import (
    CHECKPOINT_FORMAT,
    CheckpointMeta,
    Hyperparameters,
    load_checkpoint,
)
from ccgp_torch.scenes import SCENES_FORMAT, read_scenes

PRIOR_MEANS = {
    "constant": "constant (learned)",
    "zero": "zero",
    "geometric": "geometric (the map's clearance)",
}


def _noise(hp: Hyperparameters) -> str:
    """The noise variance, or a geometric noise's standard deviation at its knots."""
    if hp.noise_knots is None or hp.noise_variances is None:
        return f"noise {hp.noise:.4g}"
    sd = ", ".join(
        f"{v**0.5:.3g} at {k:g}" for k, v in zip(hp.noise_knots, hp.noise_variances, strict=True)
    )
    return f"geometric noise sd {sd} m of d_geom"


def _calibration(meta: CheckpointMeta) -> str:
    """How the chance constraint's quantile is set: conformal (from how many held-out pairs,
    in how many bins) or the Gaussian's."""
    if meta.calibration != "conformal":
        return "none (Gaussian quantiles)"
    held = meta.metrics.get("holdout_rows")
    bins = f", {meta.calibration_bins} bins of E[d]" if meta.calibration_bins > 1 else ""
    return f"conformal ({held} held-out pairs{bins})" if held else f"conformal{bins}"


def describe(path: Path) -> str:
    """A few lines describing a dataset or checkpoint; raises the loaders' errors if invalid."""
    kind = meta_format(path)
    if kind == DATASET_FORMAT:
        return _describe_dataset(path)
    if kind == CHECKPOINT_FORMAT:
        return _describe_checkpoint(path)
    if kind == SCENES_FORMAT:
        return _describe_scenes(path)
    raise CcgpError(
        f"{path}: neither a ccgp_torch dataset, scene set nor checkpoint (no meta.json with a "
        "known 'format' field)"
    )


def _describe_dataset(path: Path) -> str:
    data = read_dataset(path)
    m, d = data.meta, data.distances
    return "\n".join(
        [
            f"{path}: ccgp_torch dataset (format version {m.format_version})",
            f"  rows: {len(data)} in {len(m.shards)} shard(s), state dim {data.inputs.shape[1]}",
            f"  robot: {m.robot}, label_state: {m.label_state}, label: {m.label}, seed: {m.seed}",
            f"  signed distance: min {float(d.min()):.3f} m, max {float(d.max()):.3f} m, "
            f"{100 * float((d < 0).double().mean()):.1f} % negative",
            f"  world hash: {m.world_hash}",
        ]
    )


def _describe_scenes(path: Path) -> str:
    scenes = read_scenes(path)
    first, last = scenes[0].directory.name, scenes[-1].directory.name
    lines = [
        f"{path}: ccgp_torch scene set of {len(scenes)} scenes ({first} ... {last})",
        f"  rows: {sum(len(s.data) for s in scenes)} in all; its first scene:",
    ]
    lines += ["  " + line for line in _describe_dataset(scenes[0].directory).splitlines()]
    return "\n".join(lines)


def _describe_checkpoint(path: Path) -> str:
    _, m = load_checkpoint(path)
    hp, metrics = m.hyperparameters, m.metrics
    lines = [
        f"{path}: ccgp_torch checkpoint (format version {m.format_version}, "
        f"ccgp_torch {m.package_version})",
        f"  model: {m.model} GP, kernel {m.kernel}, feature map {m.feature_map}, "
        f"{m.num_train} training points"
        + (f", {m.num_inducing} inducing points" if m.num_inducing else "")
        + f", input dim {m.input_dim}, {m.dtype}",
        f"  prior mean: {PRIOR_MEANS[m.prior_mean]}, label: {m.label or 'not recorded'}, "
        f"calibration: {_calibration(m)}",
        f"  hyperparameters: lengthscale {[round(v, 4) for v in hp.lengthscale]}, "
        f"outputscale {hp.outputscale:.4g}, "
        + _noise(hp)
        + (f", constant mean {hp.mean:.4g}" if m.prior_mean == "constant" else ""),
        f"  robot: {m.robot}, "
        + (f"world hash: {m.world_hash}" if not m.scenes else f"any world ({m.scenes} scenes)"),
    ]
    if "holdout_rmse" in metrics:
        lines.append(
            f"  held-out: RMSE {metrics['holdout_rmse']:.4f} m, "
            f"NLL {metrics['holdout_nll']:.4f} ({metrics['holdout_rows']} pairs)"
        )
    return "\n".join(lines)
