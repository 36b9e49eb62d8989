"""Execution trials: run a planned path many times with the noisy robot, its estimator and tracker.

A trial succeeds when the robot reaches the goal region (its own stopping rule: the estimate
within the goal tolerance of the last waypoint) and its true state never collided, checked on
the whole segment between consecutive true states, not only at the states (exactly for the
planar robots; for an arm at configurations at most `check_spacing` apart).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ccgp_torch.config import WAYPOINT_SPACING
from ccgp_torch.planning.records import ExecutionSummary
from ccgp_torch.robots import Robot
from ccgp_torch.worlds import Scene, World


@dataclass(frozen=True)
class TrialResults:
    """Per-trial outcomes of executing one path N times.

    Attributes:
        success: (N,) reached the goal with no collision.
        reached: (N,) reached the goal region within the step limit.
        first_collision: (N,) index of the first colliding step, -1 if none.
        min_distance: (N,) minimum signed distance of the true trajectory (segments included), m.
        steps: (N,) steps taken.
        trajectories: (N, T + 1, D) true states from the start, padded with the last state.
        waypoints: (K, D) the reference path the tracker followed (robot.reference_path).
        visits: (K,) steps, over all trials, during which waypoint k was the tracked target.
        hits: (K,) of those steps, the ones that collided anywhere on the segment the true
            state moved along (the execution's event; a GP with `label: swept` predicts its
            probability for input waypoint k, one with `label: state` that of d < 0 at the
            step's end, a subset).
    """

    success: np.ndarray
    reached: np.ndarray
    first_collision: np.ndarray
    min_distance: np.ndarray
    steps: np.ndarray
    trajectories: np.ndarray
    waypoints: np.ndarray
    visits: np.ndarray
    hits: np.ndarray

    @property
    def success_rate(self) -> float:
        return float(self.success.mean())

    @property
    def collision_rate(self) -> float:
        return float((self.first_collision >= 0).mean())

    @property
    def median_min_distance(self) -> float:
        return float(np.median(self.min_distance))

    def summary(self) -> ExecutionSummary:
        """Counts and rates of the executions (a sweep row's columns)."""
        return {
            "trials": len(self.success),
            "successes": int(self.success.sum()),
            "collisions": int((self.first_collision >= 0).sum()),
            "success_rate": self.success_rate,
            "collision_rate": self.collision_rate,
            "reached_rate": float(self.reached.mean()),
            "median_min_distance": self.median_min_distance,
            "median_steps": float(np.median(self.steps)),
        }


def cut_at_collisions(
    tracks: np.ndarray, steps: np.ndarray, first_collision: np.ndarray
) -> tuple[list[np.ndarray], np.ndarray]:
    """Executions (N, T + 1, P) as they are drawn: each up to its last step or, if it collided,
    to the end of the step it first collided in (a step k moves from point k to k + 1); and
    (C, P) those first-collision points."""
    ends = np.where(first_collision >= 0, first_collision + 1, steps)
    cut = [t[: n + 1] for t, n in zip(tracks, ends, strict=True)]
    hit = first_collision >= 0
    return cut, tracks[hit, ends[hit]].reshape(-1, tracks.shape[-1])


def execute_path(
    robot: Robot,
    world: World | Scene,
    states: np.ndarray,
    trials: int,
    seed: int,
    waypoint_spacing: float = WAYPOINT_SPACING,
) -> TrialResults:
    """Execute the path `states` (K, D) `trials` times, all trials batched in one rollout."""
    path = torch.as_tensor(robot.reference_path(states, waypoint_spacing))
    waypoints = path.expand(trials, *path.shape).contiguous()
    lengths = torch.full((trials,), len(path))
    rollout = robot.track(waypoints, lengths, torch.Generator().manual_seed(seed))
    active = rollout.active  # (T, N)
    true = rollout.true_states
    previous = torch.cat([waypoints[None, :, 0], true[:-1]])
    seg = torch.full(active.shape, torch.inf, dtype=true.dtype)
    seg[active] = robot.swept_clearance(world, previous[active], true[active])
    collided = seg < 0
    first = torch.where(collided.any(0), collided.double().argmax(0), -1)
    # Trajectories padded with the resting state once a robot has stopped.
    steps = active.sum(0)
    track = torch.cat([waypoints[None, :, 0], true])  # (T + 1, N, D)
    rows = torch.arange(track.shape[0])[:, None]
    track = track[torch.minimum(rows, steps[None]), torch.arange(trials)]
    index = rollout.target_index[active]
    visits = torch.bincount(index, minlength=len(path))
    hits = torch.bincount(index, weights=collided[active].double(), minlength=len(path))
    return TrialResults(
        success=(rollout.reached & (first < 0)).numpy(),
        reached=rollout.reached.numpy(),
        first_collision=first.numpy(),
        min_distance=seg.min(0).values.numpy(),
        steps=steps.numpy(),
        trajectories=track.transpose(0, 1).numpy(),
        waypoints=path.numpy(),
        visits=visits.numpy(),
        hits=hits.long().numpy(),
    )
