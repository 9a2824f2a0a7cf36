"""Game restarts: some of an iteration's self-play games begin from positions of earlier games
that the network misjudged, instead of from the opening.

Go-Exploit (Trudeau and Bignell, 2023) starts self-play games from an archive of states met
before, so that the games spend their moves where there is something to learn. Here the
archive is the newest iteration's games the learner holds, and a position's draw weight is
the squared error of the network's value on it against its value target (the error training
would correct there), under the network the new games are to be played with. The learner
draws them when it orders the games, so they depend on the run's seed alone, not on the
actors' timing.
"""

from __future__ import annotations

import numpy as np
import torch

from zeroplay.games.base import PLY
from zeroplay.learn.config import TrainingConfig
from zeroplay.learn.samples import Samples
from zeroplay.learn.training import network_outputs, value_target
from zeroplay.net.network import PolicyValueNet


def value_errors(net: PolicyValueNet, samples: Samples, cfg: TrainingConfig,
                 dtype: torch.dtype = torch.float32) -> np.ndarray:
    """Each sample's squared error of the network's value against its value target (the
    target training uses: ``zeroplay.learn.training.value_target``)."""
    _, values = network_outputs(net, samples.planes, dtype)
    predicted = values.float().cpu().numpy().reshape(-1)
    return (predicted - value_target(samples, cfg)) ** 2


def misjudged_states(net: PolicyValueNet, samples: Samples, cfg: TrainingConfig, count: int,
                     rng: np.random.Generator, dtype: torch.dtype = torch.float32
                     ) -> np.ndarray:
    """Up to ``count`` distinct states of ``samples`` (rows without a recorded state left
    out), drawn without replacement with chances in proportion to their ``value_errors``:
    an array of state rows, the most misjudged the likeliest."""
    usable = np.flatnonzero(samples.state[:, PLY] >= 0)
    _, first = np.unique(samples.state[usable], axis=0, return_index=True)
    rows = usable[np.sort(first)]  # one row a distinct state, in the samples' order
    chosen = min(count, len(rows))
    if chosen == 0:
        return np.zeros((0, samples.state.shape[1]), dtype=np.int64)
    # The small floor keeps every state drawable, so that ``chosen`` distinct ones exist.
    weights = value_errors(net, samples.select(rows), cfg, dtype).astype(np.float64) + 1e-9
    picks = rng.choice(len(rows), size=chosen, replace=False, p=weights / weights.sum())
    return samples.state[rows[picks]].copy()
