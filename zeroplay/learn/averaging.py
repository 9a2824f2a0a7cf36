"""Weight averaging: an exponential moving average of the trained network's weights, step
by step (Polyak averaging; KataGo and Leela Zero play and ship averaged networks).

The optimiser's weights jitter from step to step at the learning rate's scale; their
average over the last few hundred steps sits nearer the middle of the valley they jitter
in, so it usually judges positions better than any one of them. A run with
``training.weight_average`` above 0 trains the weights as before and plays (and saves as
the generation) their average; the run folder keeps both (``zeroplay.learn.run``).
"""

from __future__ import annotations

import copy

import torch

from zeroplay.net.network import PolicyValueNet


def average_decay(decay: float, step: int) -> float:
    """The decay at training step ``step`` (from 1): ``decay``, but lower over the first
    steps ((1 + step) / (10 + step)), so the average forgets the random start quickly
    instead of dragging it along for ~1 / (1 - decay) steps."""
    return min(decay, (1.0 + step) / (10.0 + step))


class WeightAverage:
    """The average of ``trained``'s weights and BatchNorm statistics, starting from
    ``start`` (the average so far: the last generation's network) after ``steps_done``
    training steps of the run."""

    def __init__(self, start: PolicyValueNet, decay: float, steps_done: int):
        if not 0.0 < decay < 1.0:
            raise ValueError(f"decay {decay} is outside (0, 1)")
        self.network = copy.deepcopy(start).eval()
        self.decay = decay
        self.steps = steps_done

    @torch.no_grad()
    def update(self, trained: PolicyValueNet) -> None:
        """Move the average toward ``trained``'s weights after one more training step."""
        self.steps += 1
        weight = 1.0 - average_decay(self.decay, self.steps)
        mine = dict(self.network.named_parameters())
        theirs = dict(trained.named_parameters())
        names = list(mine)
        torch._foreach_lerp_([mine[n] for n in names], [theirs[n].detach() for n in names],
                             weight)
        own_buffers = dict(self.network.named_buffers())
        for name, buffer in trained.named_buffers():
            if buffer.is_floating_point():  # running means and variances
                own_buffers[name].lerp_(buffer, weight)
            else:  # BatchNorm's batch counter
                own_buffers[name].copy_(buffer)
