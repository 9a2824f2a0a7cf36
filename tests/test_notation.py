"""Move notation: ``parse_move``, ``play_sequence`` and ``format_sequence``."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from zeroplay.games import CONNECT4, TICTACTOE, IllegalMoveError
from zeroplay.games import reference_rules as rules

GAMES = {"tictactoe": TICTACTOE, "connect4": CONNECT4}


def apply_all(game, actions):
    state = game.initial_state()
    for a in actions:
        state = game.apply(state, a)
    return state


# ---- good sequences ------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("name", "text", "actions"),
    [
        ("tictactoe", "", []),
        ("tictactoe", "5", [4]),
        ("tictactoe", "519", [4, 0, 8]),
        ("tictactoe", "123547698", [0, 1, 2, 4, 3, 6, 5, 8, 7]),
        ("tictactoe", "14253", [0, 3, 1, 4, 2]),  # ends with a win
        ("connect4", "", []),
        ("connect4", "4453", [3, 3, 4, 2]),
        ("connect4", "111111", [0] * 6),  # fills column 1 without a four
        ("connect4", "1212121", [0, 1, 0, 1, 0, 1, 0]),  # ends with a win
        ("connect4", "7654321", [6, 5, 4, 3, 2, 1, 0]),
    ],
)
def test_play_sequence(name, text, actions):
    game = GAMES[name]
    state, played = game.play_sequence(text)
    assert played == actions
    assert all(type(a) is int for a in played)
    np.testing.assert_array_equal(state, apply_all(game, actions))
    ref = rules.from_notation(name, text)
    assert game.winner(state) == ref.result
    assert game.to_move(state) == ref.player
    assert game.format_sequence(played) == text


@pytest.mark.parametrize("name", GAMES)
def test_play_sequence_ignores_surrounding_whitespace(name):
    game = GAMES[name]
    state, played = game.play_sequence(" 21\n")
    np.testing.assert_array_equal(state, game.play_sequence("21")[0])
    assert played == [1, 0]


@pytest.mark.parametrize(("name", "text", "actions"), [
    ("connect4", "4 4", [3, 3]), ("connect4", "44,5", [3, 3, 4]),
    ("connect4", "4, 4 ,5", [3, 3, 4]),
    ("tictactoe", "5 1,9", [4, 0, 8]),
])
def test_play_sequence_skips_spaces_and_commas_between_moves(name, text, actions):
    game = GAMES[name]
    assert game.split_moves(text) == [game.format_move(a) for a in actions]
    assert game.play_sequence(text)[1] == actions


@pytest.mark.parametrize("name", GAMES)
def test_format_sequence_round_trip(name):
    game = GAMES[name]
    rng = np.random.default_rng(11)
    for _ in range(200):
        ref = rules.new_game(name)
        while not rules.is_over(ref):
            ref = rules.play(ref, int(rng.choice(rules.legal_moves(ref))))
        text = "".join(str(m + 1) for m in ref.moves)
        for end in (0, len(text) // 2, len(text)):  # every prefix of a game is playable
            state, played = game.play_sequence(text[:end])
            assert game.format_sequence(played) == text[:end]
            assert played == ref.moves[:end]
        assert game.winner(state) == ref.result


# ---- bad sequences -------------------------------------------------------------------------
# (game, sequence, 0-based index of the offending move, its character, words in the message)
BAD_SEQUENCES = [
    ("connect4", "1111111", 6, "1", "full"),
    ("connect4", "4444441234444", 9, "4", "full"),
    ("connect4", "4444444", 6, "4", "full"),
    ("tictactoe", "11", 1, "1", "taken"),
    ("tictactoe", "123541", 5, "1", "taken"),
    ("tictactoe", "142536", 5, "6", "over"),  # X completed the top row with move 5
    ("tictactoe", "4152937", 6, "7", "over"),  # O won with move 6
    ("tictactoe", "1235476981", 9, "1", "over"),  # after a full-board draw
    ("connect4", "12121213", 7, "3", "over"),
    ("connect4", "4455667" + "1", 7, "1", "over"),
    ("connect4", "323577217566375543364112357624674611512244" + "1", 42, "1", "over"),
    ("connect4", "8", 0, "8", "not a move"),
    ("connect4", "9", 0, "9", "not a move"),
    ("connect4", "0", 0, "0", "not a move"),
    ("connect4", "4a", 1, "a", "not a move"),
    ("connect4", "4\t4", 1, "\t", "not a move"),
    ("connect4", "-1", 0, "-", "not a move"),
    ("connect4", "44٣", 2, "٣", "not a move"),  # an Arabic-Indic digit three
    ("connect4", "4４", 1, "４", "not a move"),  # a full-width digit four
    ("tictactoe", "0", 0, "0", "not a move"),
    ("tictactoe", "5x", 1, "x", "not a move"),
    ("tictactoe", "51:", 2, ":", "not a move"),  # ':' sorts right after '9'
    ("tictactoe", "5/", 1, "/", "not a move"),  # '/' sorts right before '0'
]


@pytest.mark.parametrize(("name", "text", "index", "char", "words"), BAD_SEQUENCES)
def test_play_sequence_names_the_offending_move(name, text, index, char, words):
    game = GAMES[name]
    with pytest.raises(IllegalMoveError) as info:
        game.play_sequence(text)
    error = info.value
    assert error.index == index
    assert error.move == char
    message = str(error)
    assert f"move {index + 1} " in message
    assert repr(char) in message
    assert words in message
    if words == "not a move":
        assert f"1-{game.num_actions}" in message


def test_play_sequence_errors_are_value_errors():
    with pytest.raises(ValueError, match="move 2"):
        TICTACTOE.play_sequence("55")


@pytest.mark.parametrize(
    ("name", "text", "index"),
    [("connect4", "1111111a", 6), ("tictactoe", "142536a", 5), ("tictactoe", "11x", 1)],
)
def test_play_sequence_reports_the_first_offence(name, text, index):
    game = GAMES[name]
    with pytest.raises(IllegalMoveError) as info:
        game.play_sequence(text)
    assert info.value.index == index


# ---- parse_move ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("name", "text", "action"),
    [
        ("tictactoe", "1", 0),
        ("tictactoe", "9", 8),
        ("tictactoe", " 5 ", 4),
        ("connect4", "1", 0),
        ("connect4", "7", 6),
        ("connect4", "4\n", 3),
    ],
)
def test_parse_move(name, text, action):
    game = GAMES[name]
    assert game.parse_move(text) == action
    assert game.format_move(action) == text.strip()


@pytest.mark.parametrize("name", GAMES)
def test_parse_move_accepts_every_action_and_round_trips(name):
    game = GAMES[name]
    assert [game.parse_move(game.format_move(a)) for a in range(game.num_actions)] == list(
        range(game.num_actions)
    )


@pytest.mark.parametrize(
    ("name", "text"),
    [
        ("connect4", "0"),
        ("connect4", "8"),
        ("connect4", "10"),
        ("connect4", ""),
        ("connect4", "   "),
        ("connect4", "a"),
        ("connect4", "-1"),
        ("connect4", "+1"),
        ("connect4", "1.0"),
        ("connect4", "3 4"),
        ("connect4", "44"),
        ("tictactoe", "0"),
        ("tictactoe", "10"),
        ("tictactoe", "x"),
        ("tictactoe", "0x5"),
    ],
)
def test_parse_move_errors(name, text):
    game = GAMES[name]
    with pytest.raises(IllegalMoveError) as info:
        game.parse_move(text)
    error = info.value
    assert error.move == text.strip()
    assert error.index is None
    message = str(error)
    assert repr(text.strip()) in message
    assert f"1 to {game.num_actions}" in message


@pytest.mark.parametrize("text", ["²", "١", "٣"])
def test_parse_move_rejects_non_ascii_digits(text):
    with pytest.raises(IllegalMoveError):
        CONNECT4.parse_move(text)


# ---- longer notation ----------------------------------------------------------------------
def test_sequences_of_a_game_with_more_than_nine_actions():
    # Twelve actions named 1..12: "1" is a prefix of "10", so moves are joined by spaces,
    # and a run of digits splits greedily by the longest name.
    wide = dataclasses.replace(TICTACTOE, num_actions=12)
    assert wide.move_names()[9:] == ["10", "11", "12"]
    assert wide.format_sequence([9, 0, 11]) == "10 1 12"
    assert wide.split_moves("10 1 12") == ["10", "1", "12"]
    assert wide.split_moves("101,12") == ["10", "1", "12"]
    assert wide.play_sequence("10 1")[1] == [9, 0]
    assert TICTACTOE.format_sequence([4, 0]) == "51"  # no name is a prefix of another


def test_split_moves_names_the_first_move_that_is_no_name():
    with pytest.raises(IllegalMoveError) as info:
        CONNECT4.split_moves("44 8")
    assert (info.value.index, info.value.move) == (2, "8")
    assert "a column number 1-7" in str(info.value)
