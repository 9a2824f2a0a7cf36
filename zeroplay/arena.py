"""Matches between agents: many games at once, colours alternating, varied openings."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from games import Game
from zeroplay.agents import Agent


@dataclass
class MatchResult:
    """Counts from agent A's view, with the Elo difference A - B and its 95% interval."""

    games: int
    wins: int
    draws: int
    losses: int
    score: float
    elo: float
    elo_low: float
    elo_high: float

    def as_dict(self) -> dict:
        return asdict(self)


def _elo(score: float) -> float:
    return -400.0 * math.log10(1.0 / score - 1.0)


def match_result(wins: int, draws: int, losses: int) -> MatchResult:
    """Score and Elo with a normal-approximation 95% interval on the mean score.

    A perfect or zero score has no finite Elo: the score is clamped to half a game from the
    bound, so the figure is a bound, not an estimate.
    """
    games = wins + draws + losses
    score = (wins + 0.5 * draws) / games
    variance = (wins * (1 - score) ** 2 + draws * (0.5 - score) ** 2 + losses * score**2) / games
    margin = 1.96 * math.sqrt(variance / games)
    floor = 0.5 / games

    def clamp(s: float) -> float:
        return min(max(s, floor), 1.0 - floor)

    return MatchResult(
        games=games, wins=wins, draws=draws, losses=losses, score=score,
        elo=_elo(clamp(score)), elo_low=_elo(clamp(score - margin)),
        elo_high=_elo(clamp(score + margin)),
    )  # fmt: skip


def random_openings(game: Game, count: int, plies: int, rng: np.random.Generator) -> list[list]:
    """``count`` random move sequences of ``plies`` moves, distinct while possible."""
    openings: list[list[int]] = []
    seen: set[tuple[int, ...]] = set()
    for _ in range(count):
        for _attempt in range(50):
            state, moves = game.initial_state(), []
            for _ply in range(plies):
                if game.is_terminal(state):
                    break
                action = int(rng.choice(game.legal_actions(state)))
                moves.append(action)
                state = game.apply(state, action)
            if tuple(moves) not in seen:
                break
        seen.add(tuple(moves))
        openings.append(moves)
    return openings


def play_match(
    game: Game,
    agent_a: Agent,
    agent_b: Agent,
    num_games: int,
    opening_plies: int = 0,
    seed: int = 0,
    on_game_end: Callable[[], None] | None = None,
) -> MatchResult:
    """Play ``num_games`` games of A against B, all at once (agents batch their searches).

    Game ``2k`` has A moving first and game ``2k + 1`` has B moving first, both from the same
    random opening of ``opening_plies`` moves.
    """
    rng = np.random.default_rng(seed)
    openings = random_openings(game, (num_games + 1) // 2, opening_plies, rng)
    states = []
    for index in range(num_games):
        state = game.initial_state()
        for action in openings[index // 2]:
            state = game.apply(state, action)
        states.append(state)
    a_is_first = np.array([index % 2 == 0 for index in range(num_games)])
    agent_a.reset(num_games)
    agent_b.reset(num_games)
    wins = draws = losses = 0
    live = [i for i in range(num_games) if not game.is_terminal(states[i])]
    for i in range(num_games):
        if game.is_terminal(states[i]):  # an opening that already ended the game
            wins, draws, losses = _tally(game, states[i], a_is_first[i], wins, draws, losses)
    while live:
        # Whose turn is it in each live game: A when A moves first and player 1 is to move.
        a_to_move = [i for i in live if (game.to_move(states[i]) == 1) == a_is_first[i]]
        b_to_move = sorted(set(live) - set(a_to_move))
        for mover, slots in ((agent_a, a_to_move), (agent_b, b_to_move)):
            if not slots:
                continue
            idx = np.array(slots)
            actions = mover.act(idx, np.stack([states[i] for i in slots]))
            for i, action in zip(slots, actions, strict=True):
                states[i] = game.apply(states[i], int(action))
            agent_a.observe(idx, actions)
            agent_b.observe(idx, actions)
        still = []
        for i in live:
            if game.is_terminal(states[i]):
                wins, draws, losses = _tally(game, states[i], a_is_first[i], wins, draws, losses)
                if on_game_end:
                    on_game_end()
            else:
                still.append(i)
        live = still
    return match_result(wins, draws, losses)


def _tally(game, state, a_is_first, wins, draws, losses):
    winner = game.winner(state)
    if winner == 0:
        return wins, draws + 1, losses
    if (winner == 1) == bool(a_is_first):
        return wins + 1, draws, losses
    return wins, draws, losses + 1
