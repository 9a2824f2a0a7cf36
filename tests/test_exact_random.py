"""Exact results against a uniformly random player (``zeroplay.evaluate.exact_random``):
against a plain recursion over every line, against a perfect player's known result (it never
loses), against sampled games, and as the key ``best.pt`` is chosen by."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from zeroplay.evaluate.exact_random import (
    exact_against_random,
    exact_agent_match,
    exact_match,
)
from zeroplay.games import TICTACTOE
from zeroplay.net.network import NetworkConfig, PolicyValueNet
from zeroplay.pg.config import EvaluationConfig
from zeroplay.pg.evaluation import PolicyEvaluation, RawPolicyAgent, strength_key
from zeroplay.play.agents import RandomAgent
from zeroplay.play.arena import play_match
from zeroplay.play.perfect import solve_all


def lowest_legal(states: np.ndarray) -> np.ndarray:
    return np.array([TICTACTOE.legal_actions(state)[0] for state in states])


def recursive(state: np.ndarray, choose, player: int) -> np.ndarray:
    """Win, draw and loss probabilities by a plain recursion over every line (no batching,
    no merged transpositions): the independent reference."""
    winner = TICTACTOE.winner(state)
    if winner is not None:
        return np.eye(3)[0 if winner == player else 1 if winner == 0 else 2]
    if TICTACTOE.to_move(state) == player:
        action = int(choose(state[None])[0])
        return recursive(TICTACTOE.apply(state, action), choose, player)
    legal = TICTACTOE.legal_actions(state)
    return sum(recursive(TICTACTOE.apply(state, int(a)), choose, player)
               for a in legal) / len(legal)


@pytest.mark.parametrize("player", [1, 2])
def test_the_enumeration_agrees_with_a_plain_recursion(player):
    exact = exact_against_random(TICTACTOE, lowest_legal, player)
    reference = recursive(TICTACTOE.initial_state(), lowest_legal, player)
    np.testing.assert_allclose([exact.wins, exact.draws, exact.losses], reference, atol=1e-12)
    assert 0 < exact.losses < 1 and abs(exact.wins + exact.draws + exact.losses - 1) < 1e-12


def test_a_perfect_player_never_loses_and_a_blunderer_does():
    best = {p.state.tobytes(): int(np.argmax(p.action_values)) for p in solve_all(TICTACTOE)}
    perfect = exact_match(TICTACTOE, lambda states: np.array([best[s.tobytes()]
                                                              for s in states]))
    assert perfect["losses"] == 0 and perfect["losses_first"] == perfect["losses_second"] == 0
    assert perfect["wins"] > 0.9  # random loses most games against perfect play
    worst = {p.state.tobytes(): int(np.argmin(np.where(p.legal, p.action_values, 9)))
             for p in solve_all(TICTACTOE)}
    blunders = exact_match(TICTACTOE, lambda states: np.array([worst[s.tobytes()]
                                                               for s in states]))
    assert blunders["losses"] > 0.3


def test_exact_probabilities_match_sampled_games():
    torch.manual_seed(0)
    net = PolicyValueNet(TICTACTOE, NetworkConfig(blocks=0, channels=8, value_hidden=8)).eval()
    agent = RawPolicyAgent(TICTACTOE, net)
    exact = exact_agent_match(TICTACTOE, agent)
    games = 3000
    sampled = play_match(TICTACTOE, agent, RandomAgent(TICTACTOE, 3), games, seed=0)
    for key, count in (("wins", sampled.wins), ("losses", sampled.losses)):
        sigma = np.sqrt(exact[key] * (1 - exact[key]) / games)
        assert abs(count / games - exact[key]) < 4 * sigma + 1e-9, key


def test_the_evaluation_reports_it_and_a_policy_that_never_loses_ranks_first():
    torch.manual_seed(0)
    net = PolicyValueNet(TICTACTOE, NetworkConfig(blocks=0, channels=8, value_hidden=8)).eval()
    evaluation = PolicyEvaluation(TICTACTOE, EvaluationConfig(random_games=10,
                                                              perfect_games=0), 0).measure(net)
    assert 0 < evaluation["exact_vs_random"]["losses"] < 1
    never = {"optimal_rate": 0.90, "exact_vs_random": {"losses": 0.0},
             "vs_random": {"games": 10, "losses": 0}}
    rarely = {"optimal_rate": 0.99, "exact_vs_random": {"losses": 0.001},
              "vs_random": {"games": 10, "losses": 0}}
    assert strength_key(never) > strength_key(rarely)
    sampled_only = {"optimal_rate": 0.99, "vs_random": {"games": 10, "losses": 0}}
    assert strength_key(sampled_only) == 0.99
