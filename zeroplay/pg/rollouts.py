"""Self-play for policy gradients: the learner's sampled games against a pool of opponents,
many games at once (one network call per side and ply), recorded from the learner's side.

The learner plays first in even-numbered games and second in odd ones; each game draws one
opponent from the pool. Rewards are 0 until the game ends, then +1 / 0 / -1 from the
learner's side, on the learner's last move of the game (also when the opponent's reply ended
it). Illegal moves are masked out of every policy before sampling.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from zeroplay.games import Game
from zeroplay.games.base import PLY
from zeroplay.learn.samples import Trajectories
from zeroplay.net.network import PolicyValueNet, masked_log_softmax


@dataclass
class Outcomes:
    """The learner's results in a batch of games."""

    wins: int = 0
    draws: int = 0
    losses: int = 0

    @property
    def games(self) -> int:
        return self.wins + self.draws + self.losses

    @property
    def score(self) -> float:
        return (self.wins + 0.5 * self.draws) / max(1, self.games)

    def as_dict(self) -> dict:
        return {"wins": self.wins, "draws": self.draws, "losses": self.losses,
                "score": self.score}


@torch.no_grad()
def policy_and_value(net: PolicyValueNet, planes: np.ndarray, legal: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Masked log-probabilities ``(n, actions)`` and values ``(n,)`` (the net in eval mode)."""
    logits, values = net(torch.from_numpy(planes))
    log_probs = masked_log_softmax(logits, torch.from_numpy(legal))
    return log_probs.numpy(), values.numpy()


def sample_actions(log_probs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One action per row, drawn from ``exp(log_probs)`` (inverse transform sampling)."""
    count, width = log_probs.shape
    cumulative = np.cumsum(np.exp(log_probs.astype(np.float64)), axis=1)
    draws = rng.random(count) * cumulative[:, -1]
    actions = np.minimum((cumulative <= draws[:, None]).sum(axis=1), width - 1)
    # Rounding can land a draw on a masked action at the end: take the most probable then.
    masked = log_probs[np.arange(count), actions] < -1e8
    actions[masked] = np.argmax(log_probs[masked], axis=1)
    return actions.astype(np.int64)


def encode_all(game: Game, states: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    return (np.stack([game.encode(s) for s in states]),
            np.stack([game.legal_mask(s) for s in states]))


def random_views(game: Game, planes: np.ndarray, legal: np.ndarray, rng: np.random.Generator
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each position under a random board symmetry: its planes and legal mask as seen that
    way, and per position the map from an action seen that way back to the board's
    (``action_source``). A player who moves through such views plays the same game (the
    rules are symmetric), and its samples stay on-policy for the network."""
    choice = rng.integers(len(game.symmetries), size=len(planes))
    planes, legal = planes.copy(), legal.copy()
    back = np.tile(np.arange(game.num_actions), (len(planes), 1))
    for index, symmetry in enumerate(game.symmetries):
        rows = choice == index
        if rows.any():
            planes[rows] = game.transform_planes(planes[rows], symmetry)
            legal[rows] = game.transform_policy(legal[rows], symmetry)
            back[rows] = symmetry.action_source
    return planes, legal, back


def choose_moves(game: Game, net: PolicyValueNet, states: list[np.ndarray],
                 rng: np.random.Generator, symmetric: bool
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Sampled moves of ``net`` at ``states`` (through random symmetries when
    ``symmetric``): the network's inputs, legal masks, its actions and log-probabilities
    as it saw them, its values, and the moves on the board."""
    planes, legal = encode_all(game, states)
    back = None
    if symmetric:
        planes, legal, back = random_views(game, planes, legal, rng)
    log_probs, values = policy_and_value(net, planes, legal)
    actions = sample_actions(log_probs, rng)
    moves = actions if back is None else back[np.arange(len(actions)), actions]
    return planes, legal, actions, log_probs, values, moves


def random_openings(game: Game, num_games: int, most: int, rng: np.random.Generator
                    ) -> list[np.ndarray]:
    """``num_games`` starting positions, each after a uniform count in ``0..most`` of
    uniformly random moves; a move that would end the game is not played (the opening stops
    there), so every position is live."""
    states = []
    for count in rng.integers(most + 1, size=num_games):
        state = game.initial_state()
        for _ in range(count):
            after = game.apply(state, int(rng.choice(game.legal_actions(state))))
            if game.is_terminal(after):
                break
            state = after
        states.append(state)
    return states


def play_against_pool(game: Game, learner: PolicyValueNet, opponents: list[PolicyValueNet],
                      num_games: int, rng: np.random.Generator,
                      opponent_random_moves: float = 0.0, symmetric: bool = False,
                      opening_moves: int = 0) -> tuple[Trajectories, Outcomes]:
    """``num_games`` games of the learner (sampling its policy) against opponents drawn
    uniformly from ``opponents`` per game (each sampling its own policy; a share
    ``opponent_random_moves`` of their moves uniformly random instead). With ``symmetric``
    every player sees each position through a random board symmetry (``random_views``).
    With ``opening_moves`` each game starts from a random opening of up to that many moves
    (``random_openings``): the learner meets positions no policy of its pool plays into. A
    game that ends before the learner has moved is left out of the trajectories."""
    states = (random_openings(game, num_games, opening_moves, rng) if opening_moves
              else [game.initial_state() for _ in range(num_games)])
    learner_player = np.where(np.arange(num_games) % 2 == 0, 1, 2)
    opponent_of = rng.integers(len(opponents), size=num_games)
    steps: list[list[tuple]] = [[] for _ in range(num_games)]
    outcomes = Outcomes()
    rewards = np.zeros(num_games, dtype=np.float32)
    live = list(range(num_games))
    while live:
        learner_turn = [i for i in live if game.to_move(states[i]) == learner_player[i]]
        if learner_turn:
            planes, legal, actions, log_probs, values, moves = choose_moves(
                game, learner, [states[i] for i in learner_turn], rng, symmetric)
            for row, i in enumerate(learner_turn):
                steps[i].append((planes[row], legal[row], actions[row], log_probs[row],
                                 values[row], int(states[i][PLY])))
                states[i] = game.apply(states[i], int(moves[row]))
        others = [i for i in live if i not in set(learner_turn) and not game.is_terminal(
            states[i])]
        for index, opponent in enumerate(opponents):
            group = [i for i in others if opponent_of[i] == index]
            if not group:
                continue
            *_, moves = choose_moves(
                game, opponent, [states[i] for i in group], rng, symmetric)
            at_random = rng.random(len(group)) < opponent_random_moves
            for row, i in enumerate(group):
                action = int(moves[row])
                if at_random[row]:
                    action = int(rng.choice(game.legal_actions(states[i])))
                states[i] = game.apply(states[i], action)
        still = []
        for i in live:
            winner = game.winner(states[i])
            if winner is None:
                still.append(i)
            elif winner == 0:
                outcomes.draws += 1
            elif winner == learner_player[i]:
                outcomes.wins, rewards[i] = outcomes.wins + 1, 1.0
            else:
                outcomes.losses, rewards[i] = outcomes.losses + 1, -1.0
        live = still
    return _trajectories(steps, rewards), outcomes


def _trajectories(steps: list[list[tuple]], final_rewards: np.ndarray) -> Trajectories:
    played = [i for i, game_steps in enumerate(steps) if game_steps]
    steps, final_rewards = [steps[i] for i in played], final_rewards[played]
    rows = [step for game_steps in steps for step in game_steps]
    dones = np.zeros(len(rows), dtype=np.bool_)
    rewards = np.zeros(len(rows), dtype=np.float32)
    ends = np.cumsum([len(game_steps) for game_steps in steps]) - 1
    dones[ends] = True
    rewards[ends] = final_rewards
    planes, legal, actions, log_probs, values, plies = zip(*rows, strict=True)
    return Trajectories(planes=np.stack(planes), legal=np.stack(legal),
                        ply=np.array(plies, dtype=np.int16),
                        actions=np.array(actions, dtype=np.int64),
                        log_probs=np.stack(log_probs).astype(np.float32),
                        values=np.array(values, dtype=np.float32), rewards=rewards, dones=dones)
