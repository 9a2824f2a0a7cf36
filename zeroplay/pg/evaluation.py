"""How strong a policy-gradient network's raw policy is: matches against fixed opponents
(random; perfect play where a solver exists) and, where labelled positions exist, its
optimal-move rate (``zeroplay eval``'s measure), all with one network call per batch."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from zeroplay.games import Game
from zeroplay.net.network import NetworkEvaluator, PolicyValueNet
from zeroplay.pg.config import EvaluationConfig
from zeroplay.pg.rollouts import encode_all, policy_and_value
from zeroplay.play.agents import Agent, Analysis, PerfectAgent, RandomAgent
from zeroplay.play.arena import play_match
from zeroplay.play.perfect import is_exhaustive


class RawPolicyAgent(Agent):
    """The network's most probable legal move, no search; batched over concurrent games
    (the same moves as ``PolicyAgent``, the ``--sims 0`` agent)."""

    def __init__(self, game: Game, net: PolicyValueNet, name: str = "raw policy"):
        super().__init__(game)
        self.net = net.eval()
        self.name = name

    def act(self, slots: np.ndarray, states: np.ndarray) -> np.ndarray:
        planes, legal = encode_all(self.game, list(states))
        log_probs, _ = policy_and_value(self.net, planes, legal)
        return np.argmax(log_probs, axis=1).astype(np.int64)

    def analyze(self, state: np.ndarray,
                progress: Callable[[float], None] | None = None) -> Analysis:
        planes, legal = encode_all(self.game, [state])
        log_probs, values = policy_and_value(self.net, planes, legal)
        return Analysis(best=int(np.argmax(log_probs[0])), policy=np.exp(log_probs[0]),
                        value=float(values[0]))


def exact_raw_policy_match(game: Game, net: PolicyValueNet) -> dict:
    """The raw policy's exact win, draw and loss probabilities against uniformly random
    moves, colours alternating (``exact_match``)."""
    from zeroplay.evaluate.exact_random import exact_agent_match

    return exact_agent_match(game, RawPolicyAgent(game, net))


def _match(game: Game, net: PolicyValueNet, opponent: Agent, games: int, seed: int) -> dict:
    result = play_match(game, RawPolicyAgent(game, net), opponent, games,
                        opening_plies=0, seed=seed)
    return {"games": result.games, "wins": result.wins, "draws": result.draws,
            "losses": result.losses, "score": result.score}


class PolicyEvaluation:
    """The fixed measurements of a run, with the labelled positions loaded once."""

    def __init__(self, game: Game, config: EvaluationConfig, seed: int):
        self.game = game
        self.config = config
        self.seed = seed
        self._positions = None

    def positions(self):
        if self._positions is None:
            from zeroplay.evaluate.mistakes import PositionFileError, load_positions

            try:  # the game's default set: every position solved, or its shipped file
                self._positions = load_positions(self.game)
            except PositionFileError:
                self._positions = False  # none for this game
        return self._positions or None

    @torch.no_grad()
    def measure(self, net: PolicyValueNet) -> dict:
        """``vs_random`` and ``vs_perfect`` (W-D-L of the raw policy, colours alternating),
        ``exact_vs_random`` where the game can be enumerated (the probabilities over every
        line of a random opponent: ``zeroplay.evaluate.exact_random``) and
        ``optimal_rate`` (share of the labelled positions where the raw policy keeps the
        best outcome: the game's default set, ``load_positions``). Against perfect play
        only where the perfect player answers at once (``is_exhaustive``)."""
        c = self.config
        result: dict = {}
        if c.random_games:
            result["vs_random"] = _match(self.game, net, RandomAgent(self.game, self.seed),
                                         c.random_games, self.seed)
        if c.perfect_games and is_exhaustive(self.game):
            result["vs_perfect"] = _match(self.game, net, PerfectAgent(self.game, self.seed),
                                          c.perfect_games, self.seed)
        if c.random_games and is_exhaustive(self.game):
            result["exact_vs_random"] = exact_raw_policy_match(self.game, net)
        positions = self.positions()
        if positions is not None:
            from zeroplay.evaluate.mistakes import raw_network_mistake_rate

            truth = raw_network_mistake_rate(NetworkEvaluator(net, precision="float32"),
                                             self.game, positions)
            result["optimal_rate"] = 1.0 - truth["mistake_rate"]
            result["positions"] = truth["positions"]
        return result


def strength_key(evaluation: dict) -> float:
    """The number ``best.pt`` is chosen by: the optimal-move rate where there is one, else
    the score against random; less the share of the games lost to random (a policy that
    loses to random is worse than its optimal-move rate says). Where the game can be
    enumerated the loss probability is exact, and any loss at all costs 1 more."""
    match = evaluation.get("vs_random", {})
    lost = match.get("losses", 0) / max(1, match.get("games", 0))
    if "exact_vs_random" in evaluation:  # not a sample: every line of the random player
        lost = float(evaluation["exact_vs_random"]["losses"])
        # A policy that never loses, whatever its opponent plays, ranks above every one
        # that can lose (the key is then below 0, a non-losing one's at least 0).
        lost += 1.0 if lost > 0 else 0.0
    if "optimal_rate" in evaluation:
        return float(evaluation["optimal_rate"]) - lost
    return float(match.get("score", 0.0)) - lost
