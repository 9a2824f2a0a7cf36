"""The game registry and the conformance kit every game is held to (zeroplay.games.testing)."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from zeroplay.games import (
    CONNECT4,
    GAMES,
    TICTACTOE,
    Rules,
    Symmetry,
    dispatch,
    get_game,
    tictactoe,
)
from zeroplay.games.base import (
    DRAW,
    LAST_MOVER_WON,
    OCCUPIED,
    ONGOING,
    PLY,
    STATUS,
    STONES,
    TO_MOVE_WON,
    Reference,
)
from zeroplay.games.make_dispatch import source
from zeroplay.games.reference_rules import PlainRules
from zeroplay.games.registry import GAME_MODULES
from zeroplay.games.registry import GAME_MODULES as GAME_NAMES
from zeroplay.games.testing import check_game
from zeroplay.games.tictactoe import TicTacToe
from zeroplay.learn.config import default_config
from zeroplay.play.agents import make_agent


@pytest.mark.parametrize("game", GAMES.values(), ids=lambda g: g.name)
def test_every_registered_game_conforms(game):
    check_game(game, games=100)


def test_the_registry_is_the_one_list_of_games():
    assert list(GAMES) == list(GAME_MODULES) == list(GAME_NAMES)
    for name in GAME_MODULES:  # defaults come from the game's own module
        network = default_config(name).network
        assert network == type(network)(**get_game(name).run_defaults["network"])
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


# ---- the kit's reference: bugs that keep a game consistent with itself ---------------------
def _with_apply(game, apply_action):
    """A copy of ``game`` whose moves are played by ``apply_action`` (checked without the
    compiled dispatch, which still holds the real rules)."""
    return dataclasses.replace(game, rules=dataclasses.replace(game.rules,
                                                               apply_action=apply_action))


def _rescored(game, won, draw_at):
    """``game`` with its result after each move decided by ``won(mover's stones)`` and a
    draw at ``draw_at`` stones."""
    real = game.rules.apply_action

    def apply_action(state, action):
        real(state, action)
        mover = int(state[STONES]) ^ int(state[OCCUPIED])
        state[STATUS] = (LAST_MOVER_WON if won(mover) else
                         DRAW if bin(int(state[OCCUPIED])).count("1") == draw_at else ONGOING)

    return _with_apply(game, apply_action)


# Both diagonal directions are left out: one alone the symmetry check catches (the mirror
# image of a diagonal four is an anti-diagonal one).
def _four_without_diagonals(stones):
    for shift in (1, 7):  # columns and rows; the diagonals' shifts 6 and 8 left out
        pairs = stones & (stones >> shift)
        if pairs & (pairs >> (2 * shift)):
            return True
    return False


def _three_without_diagonals(stones):
    return any(stones & int(line) == int(line) for line in tictactoe.LINES[:-2])


def _inverted_winner(game):
    real = game.rules.apply_action

    def apply_action(state, action):
        real(state, action)
        if state[STATUS] == LAST_MOVER_WON:
            state[STATUS] = TO_MOVE_WON

    return _with_apply(game, apply_action)


@pytest.mark.parametrize(("broken", "words"), [
    # Consistent with themselves, so the kit of before passed them: caught by the reference.
    (_rescored(CONNECT4, _four_without_diagonals, 42), "the reference says"),
    (_rescored(TICTACTOE, _three_without_diagonals, 9), "the reference says"),
    (_rescored(TICTACTOE, tictactoe.has_three, 8), "the reference says"),  # a draw too soon
    # The side to move may win now (TO_MOVE_WON), so only the reference tells this apart.
    (_inverted_winner(CONNECT4), "winning_line|the reference says"),
], ids=["connect4-no-diagonals", "tictactoe-no-diagonals", "tictactoe-early-draw",
        "connect4-inverted-winner"])
def test_the_kit_catches_rules_consistent_with_themselves(broken, words):
    with pytest.raises(AssertionError, match=words):
        check_game(broken, games=100, compiled=False)


class _CentreStart(TicTacToe):
    """Tic-tac-toe with a stone of player 2 in the centre before X's first move: a game that
    starts with stones on the board (``owner`` 1 gives it to the wrong player)."""

    def initial_state(self):
        state = super().initial_state()
        state[OCCUPIED] = 1 << 4
        state[STONES] = state[OCCUPIED] if self.owner == 1 else 0  # the side to move's
        return state


class _CentreStartRules(PlainRules):
    def initial(self):
        position = super().initial()
        position.board[1][1] = 2
        return position


def _centre_start(owner):
    fields = {f.name: getattr(TICTACTOE, f.name) for f in dataclasses.fields(TICTACTOE)}
    fields.update(max_game_length=8, example_moves="",
                  reference=lambda: Reference(rules=_CentreStartRules("tictactoe")))
    game = _CentreStart(**fields)
    object.__setattr__(game, "owner", owner)
    return game


def test_the_kit_holds_a_game_that_starts_with_stones_and_catches_swapped_colours():
    check_game(_centre_start(owner=2), games=50, compiled=False)
    with pytest.raises(AssertionError, match="board differs"):
        check_game(_centre_start(owner=1), games=50, compiled=False)


def test_a_game_must_declare_a_reference():
    with pytest.raises(AssertionError, match="declare a reference"):
        check_game(dataclasses.replace(TICTACTOE, reference=None), games=5, compiled=False)


# ---- a game unlike the built-in two: a pass, and a move name of two characters ------------
PASS = 9  # "10": the first player may pass its first move (then O opens)


def _legal_mask_with_pass(state, out):
    count = tictactoe.legal_mask(state, out[:9])
    out[PASS] = state[PLY] == 0
    return count + int(out[PASS])


def _is_legal_with_pass(state, action):
    return state[PLY] == 0 if action == PASS else tictactoe.is_legal(state, action)


def _apply_with_pass(state, action):
    if action == PASS:  # nothing placed: the other side moves
        state[STONES] = state[STONES] ^ state[OCCUPIED]
        state[PLY] += 1
    else:
        tictactoe.apply_action(state, action)


class _OpeningPass(TicTacToe):
    def landing_cell(self, state, action):
        return None if action == PASS else action


class _OpeningPassRules(PlainRules):
    def legal(self, position):
        return super().legal(position) + ([PASS] if not position.moves else [])

    def play(self, position, action):
        if action != PASS:
            return super().play(position, action)
        passed = position.copy()
        passed.player = 3 - passed.player
        passed.moves.append(PASS)
        return passed


def _opening_pass(apply_action=_apply_with_pass):
    fields = {f.name: getattr(TICTACTOE, f.name) for f in dataclasses.fields(TICTACTOE)}
    fields.update(
        num_actions=10, max_game_length=10, pass_action=PASS, example_moves="10 1",
        rules=Rules(_legal_mask_with_pass, _is_legal_with_pass, apply_action,
                    tictactoe.encode),
        symmetries=tuple(Symmetry(s.name, s.cell_source, np.append(s.action_source, PASS))
                         for s in TICTACTOE.symmetries),
        reference=lambda: Reference(rules=_OpeningPassRules("tictactoe")))
    return _OpeningPass(**fields)


def _pass_that_places(state, action):
    _apply_with_pass(state, action)
    if action == PASS:
        state[OCCUPIED] |= 1 << 4  # a stone in the centre: not a pass at all


def test_the_kit_holds_a_game_with_a_pass_and_longer_move_names():
    game = _opening_pass()
    assert game.format_sequence([PASS, 4, 0]) == "10 5 1"  # "1" is a prefix of "10"
    assert game.stage(game.play_sequence("10 5")[0]) == "opening"
    check_game(game, games=100, compiled=False)
    with pytest.raises(AssertionError, match="places nothing changed the board"):
        check_game(_opening_pass(_pass_that_places), games=100, compiled=False)


class _MisereRules(PlainRules):
    def winner(self, position):
        result = position.result
        return 3 - result if result in (1, 2) else result  # three in a row loses


def test_the_kit_holds_a_game_the_side_to_move_wins():
    # Misère tic-tac-toe: whoever completes three in a row loses, so the game ends with the
    # side to move the winner (TO_MOVE_WON), and its line is no winning line.
    misere = dataclasses.replace(_inverted_winner(TICTACTOE), has_winning_line=False,
                                 reference=lambda: Reference(rules=_MisereRules("tictactoe")))
    check_game(misere, games=100, compiled=False)
    state = misere.play_sequence("14253")[0]  # X completes the top row
    assert (misere.winner(state), misere.terminal_value(state)) == (2, 1.0)
