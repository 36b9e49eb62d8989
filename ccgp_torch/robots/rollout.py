"""The tracking loop every robot shares, and what it records.

A robot's `track` sets up its tracker (gains, filters, noise) and hands `track_loop` one step:
move every active robot towards its target, observe, update the estimate. The loop records
each step and stops a robot once its target is its path's last waypoint and its estimate is
within the goal tolerance of it; the rollout ends when every robot has stopped or the steps
run out. The noise is drawn inside `step`, in the robot's own order, so the loop changes no
random stream.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class Rollout:
    """What a batch of rollouts recorded, step-major.

    Attributes:
        true_states: (T, R, D) x[t+1], after the step's control.
        estimates: (T, R, D) x_hat[t+1], the filter's posterior mean.
        targets: (T, R, D) the waypoint tracked during step t.
        target_index: (T, R) its index in the robot's waypoint path.
        active: (T, R) bool, the robot was still moving during step t.
        reached: (R,) bool, the estimate reached the goal within the tolerance.
    """

    true_states: torch.Tensor
    estimates: torch.Tensor
    targets: torch.Tensor
    target_index: torch.Tensor
    active: torch.Tensor
    reached: torch.Tensor


# active (R,) -> the step's true states, estimates, targets (each (R, D)) and target indices (R,)
Step = Callable[[torch.Tensor], tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]]


def track_loop(
    steps: int,
    step: Step,
    last: torch.Tensor,
    at_goal: Callable[[torch.Tensor], torch.Tensor],
) -> Rollout:
    """Run `step` at most `steps` times for R robots (module docstring).

    Args:
        step: one step of the tracker, given which robots are still active.
        last: (R,) the index of each path's last waypoint.
        at_goal: (R, D) estimates -> (R,) within the goal tolerance of the goal.
    """
    active = torch.ones(len(last), dtype=torch.bool, device=last.device)
    recorded: list[tuple[torch.Tensor, ...]] = []
    for _ in range(steps):
        x, estimate, target, index = step(active)
        recorded.append((x, estimate, target, index, active))
        active = active & ~((index == last) & at_goal(estimate))
        if not active.any():
            break
    x, x_hat, w, index, was_active = (torch.stack(t) for t in zip(*recorded, strict=True))
    return Rollout(x, x_hat, w, index, was_active, reached=~active)
