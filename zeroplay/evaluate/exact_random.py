"""Exact results of a deterministic player against a uniformly random one, for games small
enough to enumerate (tic-tac-toe): every line the random player can take, weighted by its
probability, instead of a sample of games.

A sampled match says "no loss in 1,000 games", which a player losing one game in 1,000 passes
a third of the time; the exact loss probability says whether any line loses at all, and
zero means the player never loses, against any opponent (every line of play has a positive
probability under the random player).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from zeroplay.games import Game
from zeroplay.play.agents import Agent

Choose = Callable[[np.ndarray], np.ndarray]  # states (n, state size) -> one action each


@dataclass(frozen=True)
class ExactResult:
    """Probabilities of the deterministic player's win, draw and loss."""

    wins: float
    draws: float
    losses: float


def exact_against_random(game: Game, choose: Choose, player: int) -> ExactResult:
    """The exact result of the player that moves by ``choose`` as ``player`` (1 moves first)
    against uniformly random moves. Ply by ply, the positions reachable at that ply with
    their probabilities (transpositions merged), one ``choose`` call for the player's."""
    outcome = np.zeros(3)  # win, draw, loss
    frontier: dict[bytes, tuple[np.ndarray, float]] = {
        game.initial_state().tobytes(): (game.initial_state(), 1.0)}
    while frontier:
        following: dict[bytes, tuple[np.ndarray, float]] = {}
        mine = []
        for state, weight in frontier.values():
            winner = game.winner(state)
            if winner is not None:
                outcome[0 if winner == player else 1 if winner == 0 else 2] += weight
            elif game.to_move(state) == player:
                mine.append((state, weight))
            else:
                legal = game.legal_actions(state)
                for action in legal:
                    _add(following, game.apply(state, int(action)), weight / len(legal))
        if mine:
            actions = choose(np.stack([state for state, _ in mine]))
            for (state, weight), action in zip(mine, actions, strict=True):
                _add(following, game.apply(state, int(action)), weight)
        frontier = following
    return ExactResult(*(float(p) for p in outcome))


def _add(positions: dict[bytes, tuple[np.ndarray, float]], state: np.ndarray,
         weight: float) -> None:
    """``state`` with probability ``weight`` into ``positions`` (a transposition adds up)."""
    key = state.tobytes()
    positions[key] = (state, positions[key][1] + weight) if key in positions else (state, weight)


def exact_match(game: Game, choose: Choose) -> dict:
    """Both colours, averaged (a match with colours alternating, in the limit of many
    games), with each colour's loss probability."""
    first, second = (exact_against_random(game, choose, player) for player in (1, 2))
    both = {key: (getattr(first, key) + getattr(second, key)) / 2
            for key in ("wins", "draws", "losses")}
    return {**both, "losses_first": first.losses, "losses_second": second.losses}


def exact_agent_match(game: Game, agent: Agent) -> dict:
    """``exact_match`` of a deterministic agent (its ``act`` on a batch of states)."""
    return exact_match(game, lambda states: agent.act(np.arange(len(states)), states))
