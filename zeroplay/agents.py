"""Agents: whatever picks moves. Every command spells them the same way (``--agent``).

Spellings: ``random``; ``mcts:N`` (rollout MCTS, N simulations a move); ``perfect``
(tic-tac-toe, exact minimax); later a checkpoint path. ``make_agent`` parses them.

Agents are batch-first: ``act`` chooses moves for several concurrent games (arena, self-play)
so a searching agent can evaluate all their leaves together.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from games import Game


class AgentSpecError(ValueError):
    """An ``--agent`` spelling that names no agent (a user mistake, reported in one line)."""


@dataclass
class Analysis:
    """What an agent thinks of one position. Probabilities and counts are per action."""

    best: int
    policy: np.ndarray | None = None
    value: float | None = None
    visits: np.ndarray | None = None


class Agent:
    """Base class. Subclasses override ``analyze`` and, when they keep state, the rest."""

    name = "agent"

    def __init__(self, game: Game):
        self.game = game

    def reset(self, num_games: int) -> None:
        """Start ``num_games`` fresh concurrent games (slots ``0 .. num_games - 1``)."""

    def act(self, slots: np.ndarray, states: np.ndarray) -> np.ndarray:
        """The move for each game ``slots[i]`` at ``states[i]``."""
        return np.array([self.analyze(s).best for s in states], dtype=np.int64)

    def observe(self, slots: np.ndarray, actions: np.ndarray) -> None:
        """Moves ``actions[i]`` were played in games ``slots[i]`` (by either side)."""

    def analyze(self, state: np.ndarray) -> Analysis:
        raise NotImplementedError


class RandomAgent(Agent):
    """Uniform over the legal moves."""

    name = "random"

    def __init__(self, game: Game, seed: int | None = None):
        super().__init__(game)
        self.rng = np.random.default_rng(seed)

    def analyze(self, state: np.ndarray) -> Analysis:
        legal = self.game.legal_mask(state)
        actions = np.flatnonzero(legal)
        return Analysis(best=int(self.rng.choice(actions)), policy=legal / legal.sum())


AGENT_HELP = (
    "random | mcts:N (rollout MCTS with N simulations a move) | perfect (tic-tac-toe only)"
)


def make_agent(spec: str, game: Game, seed: int | None = None) -> Agent:
    """Build the agent an ``--agent`` spelling names; ``AgentSpecError`` when none."""
    spec = spec.strip()
    if spec == "random":
        return RandomAgent(game, seed)
    raise AgentSpecError(f"unknown agent {spec!r} (expected {AGENT_HELP})")
