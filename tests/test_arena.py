"""Matches whose games repeat: the interval counts the distinct games, not the games played."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections import Counter

import numpy as np
import pytest

from zeroplay.games import CONNECT4, TICTACTOE
from zeroplay.play.agents import Agent, Analysis, RandomAgent
from zeroplay.play.arena import match_result, play_match, random_openings
from zeroplay.util.stats import wilson_interval


class FirstLegal(Agent):
    """Always the lowest legal move: the same game from the same start, every time."""

    name = "first-legal"

    def analyze(self, state, progress=None) -> Analysis:
        return Analysis(best=int(self.game.legal_actions(state)[0]))


class LastLegal(Agent):
    name = "last-legal"

    def analyze(self, state, progress=None) -> Analysis:
        return Analysis(best=int(self.game.legal_actions(state)[-1]))


def elo(score: float) -> float:
    return -400.0 * math.log10(1.0 / score - 1.0)


def elo_interval_over(score: float, games: float) -> tuple[float, float]:
    low, high = wilson_interval(score * games, games)
    return elo(low), elo(high)


def test_a_deterministic_tictactoe_match_without_openings_is_two_games_not_twenty():
    # No opening moves and deterministic agents: every A-first game is the same game, and
    # so is every B-first one. Twenty games carry the information of two.
    result = play_match(TICTACTOE, FirstLegal(TICTACTOE), LastLegal(TICTACTOE), 20)
    assert result.games == 20 and result.wins == 10 and result.losses == 10
    assert (result.elo_low, result.elo_high) == pytest.approx(elo_interval_over(0.5, 2))


def test_a_deterministic_connect4_match_of_more_pairs_than_two_move_openings():
    # 60 pairs from 2-move openings, of which Connect Four has 49: at most 98 distinct
    # games (49 openings x 2 colours), so the interval is at least as wide as 98 games'.
    result = play_match(CONNECT4, FirstLegal(CONNECT4), LastLegal(CONNECT4), 120,
                        opening_plies=2)
    assert result.games == 120 and result.elo is not None
    low, high = elo_interval_over(result.score, 98)
    assert result.elo_high - result.elo_low >= high - low - 1e-9


def test_distinct_games_and_openings_are_counted():
    result = play_match(CONNECT4, FirstLegal(CONNECT4), LastLegal(CONNECT4), 120,
                        opening_plies=2)
    assert result.distinct_openings == 49 and result.distinct_games == 98
    # Every opening played before any repeats: 11 twice, 38 once, per colour. Repeats weigh
    # as one game between them (Kish): 120^2 / (2 * (11 * 2^2 + 38 * 1^2)).
    assert result.independent_games == pytest.approx(120**2 / (2 * (11 * 4 + 38)))
    tictactoe = play_match(TICTACTOE, FirstLegal(TICTACTOE), LastLegal(TICTACTOE), 20)
    assert (tictactoe.distinct_openings, tictactoe.distinct_games) == (1, 2)
    assert tictactoe.independent_games == pytest.approx(2.0)


def test_games_of_random_agents_count_as_independent():
    result = play_match(TICTACTOE, RandomAgent(TICTACTOE, 0), RandomAgent(TICTACTOE, 1), 40)
    assert result.distinct_openings == 1
    assert 36 <= result.distinct_games <= 40
    assert 32 <= result.independent_games <= 40


def test_openings_are_all_distinct_before_any_repeats():
    rng = np.random.default_rng(0)
    for seed in range(5):  # 49 pairs: every 2-move Connect Four opening exactly once
        openings = random_openings(CONNECT4, 49, 2, np.random.default_rng(seed))
        assert len({tuple(o) for o in openings}) == 49
    counts = Counter(tuple(o) for o in random_openings(CONNECT4, 60, 2, rng))
    assert len(counts) == 49 and max(counts.values()) == 2
    assert random_openings(TICTACTOE, 3, 0, rng) == [[], [], []]


def test_match_result_from_counts_alone_treats_every_game_as_independent():
    result = match_result(11, 0, 9)
    assert result.distinct_games == 20 and result.independent_games == 20
    assert (result.elo_low, result.elo_high) == pytest.approx(elo_interval_over(0.55, 20))
    narrower = match_result(11, 0, 9, independent_games=5)
    assert narrower.score == result.score and narrower.elo == result.elo
    assert narrower.elo_low < result.elo_low and narrower.elo_high > result.elo_high


def zeroplay(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "zeroplay.cli.main", *args],
                          capture_output=True, text=True, timeout=120)


def test_arena_says_how_many_games_were_distinct_and_that_games_repeat():
    # The raw policy is deterministic, and tic-tac-toe opens with no random moves.
    args = ("arena", "checkpoints/tictactoe.pt", "--game", "tictactoe", "--sims", "0",
            "--games", "10")
    text = zeroplay(*args)
    assert text.returncode == 0, text.stderr
    assert "2 distinct games of 10" in text.stdout
    assert "interval counts 2.0 independent games" in text.stdout
    assert "openings repeat" in text.stdout and "--opening-moves" in text.stdout
    record = json.loads(zeroplay(*args, "--json").stdout)
    assert record["games"] == 10 and record["distinct_games"] == 2
    assert record["distinct_openings"] == 1 and record["independent_games"] == 2.0
