"""The game registry and the conformance kit every game is held to (zeroplay.games.testing)."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from zeroplay.games import CONNECT4, GAMES, TICTACTOE, Symmetry, dispatch, get_game
from zeroplay.games.make_dispatch import source
from zeroplay.games.registry import GAME_MODULES
from zeroplay.games.registry import GAME_MODULES as GAME_NAMES
from zeroplay.games.testing import check_game
from zeroplay.learn.config import default_config
from zeroplay.play.agents import make_agent


@pytest.mark.parametrize("game", GAMES.values(), ids=lambda g: g.name)
def test_every_registered_game_conforms(game):
    check_game(game, games=100)


def test_the_registry_is_the_one_list_of_games():
    assert list(GAMES) == list(GAME_MODULES) == list(GAME_NAMES)
    for name in GAME_MODULES:  # defaults come from the game's own module
        assert default_config(name).network.as_dict() == dict(
            get_game(name).run_defaults["network"])
    with pytest.raises(ValueError, match="unknown game 'chess'"):
        get_game("chess")


def test_dispatch_is_generated_from_the_registry():
    result = subprocess.run([sys.executable, "-m", "zeroplay.games.make_dispatch", "--check"],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    with_chess = source(("tictactoe", "connect4", "chess"))  # a new game gets its branches
    assert "from zeroplay.games import chess, connect4, tictactoe" in with_chess
    assert with_chess.count("if game_id == chess.GAME_ID:") == 4


def test_an_unknown_game_id_raises_in_compiled_code():
    mask = np.zeros(7, dtype=np.bool_)
    with pytest.raises(ValueError, match="unknown game id"):
        dispatch.legal_mask(99, CONNECT4.initial_state(), mask)


def test_the_kit_catches_a_broken_game():
    # The mirror image of the board but not of the moves: planes and legal moves disagree.
    mirror = CONNECT4.symmetries[1]
    broken = dataclasses.replace(CONNECT4, symmetries=(
        CONNECT4.symmetries[0], Symmetry("half-mirror", mirror.cell_source, np.arange(7))))
    with pytest.raises(AssertionError, match="half-mirror"):
        check_game(broken, games=20)
    wrong_cell = type("WrongCell", (type(TICTACTOE),), {"landing_cell": lambda s, st, a: 0})
    broken = wrong_cell(**{f.name: getattr(TICTACTOE, f.name)
                           for f in dataclasses.fields(TICTACTOE)})
    with pytest.raises(AssertionError, match="landing_cell"):
        check_game(broken, games=5)


def test_agents_and_arena_take_their_defaults_from_the_game():
    assert make_agent(None, CONNECT4).config.simulations == 800  # the shipped network's
    assert make_agent(None, TICTACTOE).config.simulations == 200
