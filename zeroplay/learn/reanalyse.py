"""Reanalysis: positions already in the replay window searched again with the newest network,
their policy target and search value replaced by the new search's (MuZero Reanalyse,
Schrittwieser et al. 2021). A stored target is as good as the network that searched it, as
old as the window is long; searching again brings it up to date without playing a game.

The learner draws the positions (uniformly among the window's training rows that recorded
their state) and searches them as self-play's full searches do, so the new targets are of the
same kind as the old: the same simulations, root noise and proven targets.
"""

from __future__ import annotations

import numpy as np

from zeroplay.games import Game
from zeroplay.learn.config import SelfPlayConfig
from zeroplay.learn.selfplay import noisy_full_searches, policy_targets, search_config
from zeroplay.search.cache import CachedEvaluator
from zeroplay.search.searcher import Searcher


def search_targets(game: Game, evaluator, cfg: SelfPlayConfig, states: np.ndarray,
                   seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The policy target and root value of a full self-play search from each of ``states``
    (all searched together, ``cfg.games_per_iteration`` trees at a time)."""
    if cfg.cache_entries > 0:  # the network does not change within the call
        evaluator = CachedEvaluator(evaluator, game, cfg.cache_entries)
    noise = noisy_full_searches(cfg)
    chunk = max(1, cfg.games_per_iteration)
    searcher = Searcher(game, evaluator, search_config(cfg), min(chunk, len(states)),
                        seed=seed)
    policies, values = [], []
    for first in range(0, len(states), chunk):
        part = states[first:first + chunk]
        slots = np.arange(len(part))
        for slot, state in zip(slots, part, strict=True):
            searcher.set_root(int(slot), state)
        out = searcher.search(slots, simulations=cfg.simulations, add_noise=noise,
                              fresh=True)
        policies.append(policy_targets(out, cfg.proven_targets))
        values.append(out.value)
    if not policies:
        return (np.zeros((0, game.num_actions), dtype=np.float32),
                np.zeros(0, dtype=np.float32))
    return (np.concatenate(policies).astype(np.float32),
            np.concatenate(values).astype(np.float32))
