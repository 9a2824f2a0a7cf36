"""Self-play: many games at once through the batched search, recording training targets."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from games import Game
from zeroplay.config import SearchConfig
from zeroplay.runconfig import SelfPlayConfig
from zeroplay.searcher import Searcher


@dataclass
class Samples:
    """Training targets: input planes, legal masks, visit distributions, outcomes, plies,
    and the root search's value (training can mix it into the value target)."""

    planes: np.ndarray  # (n, planes, rows, cols) float32
    legal: np.ndarray  # (n, actions) bool
    policy: np.ndarray  # (n, actions) float32
    value: np.ndarray  # (n,) float32: final result from that position's side to move
    ply: np.ndarray  # (n,) int16
    search_value: np.ndarray  # (n,) float32: root value (the proven one where solved)

    FIELDS = ("planes", "legal", "policy", "value", "ply", "search_value")

    def __len__(self) -> int:
        return len(self.value)

    def select(self, rows: np.ndarray) -> Samples:
        return Samples(*(getattr(self, f)[rows] for f in Samples.FIELDS))

    @staticmethod
    def concat(parts: list[Samples]) -> Samples:
        return Samples(*(np.concatenate([getattr(p, f) for p in parts])
                         for f in Samples.FIELDS))


@dataclass
class SelfPlayStats:
    games: int
    positions: int
    seconds: float
    inference_seconds: float
    search_seconds: float  # inside the search, evaluator calls excluded
    wins_first: int
    draws: int
    wins_second: int
    resignations: int
    false_resignations: int  # in no-resign games: the side that would have resigned did not lose
    would_resign: int
    failed_expansions: int = 0  # leaves the trees had no room for (must stay 0)

    @property
    def games_per_second(self) -> float:
        return self.games / self.seconds

    @property
    def positions_per_second(self) -> float:
        return self.positions / self.seconds


def search_config(cfg: SelfPlayConfig) -> SearchConfig:
    return SearchConfig(simulations=cfg.simulations, c_puct=cfg.c_puct,
                        fpu_value=-cfg.fpu_reduction, fpu_relative=True,
                        dirichlet_epsilon=cfg.dirichlet_epsilon, search=cfg.search,
                        max_considered_actions=cfg.max_considered_actions)


def play_games(
    game: Game,
    evaluator,
    cfg: SelfPlayConfig,
    seed: int,
    on_game_end: Callable[[], None] | None = None,
) -> tuple[Samples, SelfPlayStats]:
    start = time.perf_counter()
    inference_before = getattr(evaluator, "seconds", 0.0)
    num_games = cfg.games_per_iteration
    searcher = Searcher(game, evaluator, search_config(cfg), num_games, seed=seed)
    rng = np.random.default_rng(seed)
    states = [game.initial_state() for _ in range(num_games)]
    for slot in range(num_games):
        searcher.set_root(slot, states[slot])
    may_resign = rng.random(num_games) >= cfg.no_resign_fraction
    would_resign_player = [0] * num_games
    history: list[list[tuple[np.ndarray, np.ndarray, np.ndarray, int, int, float]]] = [
        [] for _ in range(num_games)
    ]
    winners = [None] * num_games
    resigned = [False] * num_games
    live = list(range(num_games))
    gumbel = cfg.search == "gumbel"
    while live:
        # Gumbel search explores by its own draw at the root: no Dirichlet noise.
        searcher.search(np.array(live), add_noise=cfg.dirichlet_epsilon > 0 and not gumbel)
        still = []
        for slot in live:
            state = states[slot]
            visits = searcher.visit_counts(slot).astype(np.float32)
            player = game.to_move(state)
            ply = int(state[2])
            solved = searcher.root_solved(slot)
            value = searcher.value(slot) if solved is None else float(solved)
            # Gumbel's policy target is its improved policy (the paper's, and mctx's
            # action_weights); PUCT's the visit distribution.
            target = (searcher.improved_policy(slot).astype(np.float32) if gumbel
                      else visits / visits.sum())
            history[slot].append((game.encode(state), game.legal_mask(state),
                                  target, player, ply, value))
            if cfg.resign_threshold > -1 and value < cfg.resign_threshold:
                if may_resign[slot]:
                    winners[slot] = 3 - player
                    resigned[slot] = True
                    if on_game_end:
                        on_game_end()
                    continue
                if not would_resign_player[slot]:
                    would_resign_player[slot] = player
            temperature = 1.0 if ply < cfg.temperature_moves else 0.0
            if cfg.random_move_fraction > 0 and rng.random() < cfg.random_move_fraction:
                action = int(rng.choice(np.flatnonzero(game.legal_mask(state))))
            else:
                action = searcher.choose(slot, temperature)
            states[slot] = game.apply(state, action)
            if game.is_terminal(states[slot]):
                winners[slot] = game.winner(states[slot])
                if on_game_end:
                    on_game_end()
                continue
            searcher.advance(slot, action, states[slot])
            still.append(slot)
        live = still
    parts = []
    for slot in range(num_games):
        planes, legal, policy, players, plies, values = zip(*history[slot], strict=True)
        winner = winners[slot]
        outcome = [0.0 if winner == 0 else (1.0 if p == winner else -1.0) for p in players]
        parts.append(Samples(np.stack(planes), np.stack(legal), np.stack(policy),
                             np.array(outcome, dtype=np.float32),
                             np.array(plies, dtype=np.int16),
                             np.array(values, dtype=np.float32)))
    samples = Samples.concat(parts)
    false_resignations = sum(
        1 for slot in range(num_games)
        if would_resign_player[slot] and winners[slot] != 3 - would_resign_player[slot]
    )
    stats = SelfPlayStats(
        games=num_games, positions=len(samples), seconds=time.perf_counter() - start,
        inference_seconds=getattr(evaluator, "seconds", 0.0) - inference_before,
        search_seconds=searcher.seconds - (getattr(evaluator, "seconds", 0.0)
                                           - inference_before),
        wins_first=sum(w == 1 for w in winners), draws=sum(w == 0 for w in winners),
        wins_second=sum(w == 2 for w in winners), resignations=sum(resigned),
        false_resignations=false_resignations,
        would_resign=sum(1 for p in would_resign_player if p),
        failed_expansions=searcher.failed_expansions,
    )  # fmt: skip
    return samples, stats
