"""Othello's compiled rules (zeroplay.games.othello6) against OpenSpiel's ``othello`` (8x8),
against known perft counts, and against the plain-Python reference (6x6,
zeroplay.games.othello6_reference)."""

from __future__ import annotations

import os

import numpy as np
import pytest

from zeroplay.games import othello6 as othello
from zeroplay.games.base import (
    DRAW,
    LAST_MOVER_WON,
    ONGOING,
    STATUS,
    TO_MOVE_WON,
    IllegalMoveError,
)
from zeroplay.games.othello6_reference import moves as ref_moves
from zeroplay.games.othello6_reference import perft as ref_perft
from zeroplay.games.othello6_reference import play as ref_play
from zeroplay.games.othello6_reference import start as ref_start

GAME = othello.GAME

# ---- helpers reading the compiled state -------------------------------------------------
def board_of(state: np.ndarray, size: int) -> list[list[int]]:
    """The compiled state as the reference's board (Black moves at even plies)."""
    to_move = 1 if state[2] % 2 == 0 else 2
    own, occupied = othello.unsigned(state[0]), othello.unsigned(state[1])
    board = [[0] * size for _ in range(size)]
    for cell in range(size * size):
        if (occupied >> cell) & 1:
            board[cell // size][cell % size] = to_move if (own >> cell) & 1 else 3 - to_move
    return board


def legal_actions(state: np.ndarray, size: int) -> list[int]:
    mask = np.zeros(size * size + 1, dtype=np.bool_)
    count = othello.board_legal_mask(state, mask, size)
    assert count == mask.sum()
    for action in range(size * size + 1):
        assert othello.board_is_legal(state, action, size) == mask[action], action
    return [int(a) for a in np.flatnonzero(mask)]


# ---- OpenSpiel, 8x8 ---------------------------------------------------------------------
def openspiel_game():
    if os.environ.get("CI"):  # CI installs the dev extra, OpenSpiel with it: never skip there
        import pyspiel

        return pyspiel.load_game("othello")
    pyspiel = pytest.importorskip(
        "pyspiel", reason="OpenSpiel (open_spiel) is not installed: the differential test "
        "needs it (pip install open_spiel)")
    return pyspiel.load_game("othello")


def openspiel_board(spiel_state) -> list[list[int]]:
    """OpenSpiel's board as the reference's: its observation planes are empty, the observing
    player's stones, the opponent's; player 0 is Black."""
    planes = np.asarray(spiel_state.observation_tensor(0)).reshape(3, 8, 8)
    return (planes[1] * 1 + planes[2] * 2).astype(int).tolist()


def test_start_position_is_the_standard_one():
    board = board_of(GAME.initial_state(), 6)
    assert board == ref_start(6)
    # White on c3 and d4, Black on d3 and c4 (file, rank from the top)
    assert board[2][2] == board[3][3] == 2 and board[2][3] == board[3][2] == 1
    assert [GAME.format_move(a) for a in GAME.legal_actions(GAME.initial_state())] == \
        ["c2", "b3", "e4", "d5"]
    assert board_of(othello.board_initial_state(8), 8) == openspiel_board(
        openspiel_game().new_initial_state())


def test_random_games_agree_with_openspiel():
    """300 seeded random 8x8 games: legal moves at every ply, the board after every move,
    the end of the game and its result."""
    spiel = openspiel_game()
    rng = np.random.default_rng(36)
    passes = endings = 0
    results = {LAST_MOVER_WON: 0, TO_MOVE_WON: 0, DRAW: 0}
    for _ in range(300):
        spiel_state, state = spiel.new_initial_state(), othello.board_initial_state(8)
        plies = 0
        while True:
            assert openspiel_board(spiel_state) == board_of(state, 8), plies
            if spiel_state.is_terminal():
                break
            assert state[STATUS] == ONGOING, plies
            assert spiel_state.current_player() == plies % 2
            actions = legal_actions(state, 8)
            assert actions == sorted(spiel_state.legal_actions()), plies
            action = int(rng.choice(actions))
            passes += action == 64
            spiel_state.apply_action(action)
            othello.board_apply_action(state, action, 8)
            plies += 1
        assert state[STATUS] != ONGOING
        endings += 1
        results[int(state[STATUS])] += 1
        # OpenSpiel's returns: Black's result; Black is the last mover at odd plies.
        black = spiel_state.returns()[0]
        last_mover_is_black = plies % 2 == 1
        last_mover = {LAST_MOVER_WON: 1, TO_MOVE_WON: -1, DRAW: 0}[int(state[STATUS])]
        assert black == (last_mover if last_mover_is_black else -last_mover)
    # The sample covers what it should: passes, both kinds of win and (rarely) draws.
    assert passes > 0 and endings == 300
    assert results[LAST_MOVER_WON] > 0 and results[TO_MOVE_WON] > 0


KNOWN_PERFT_8X8 = [4, 12, 56, 244, 1396, 8200, 55092, 390216]


def test_perft_8x8_matches_the_known_counts():
    start = othello.board_initial_state(8)
    assert [othello.perft(start, depth, 8) for depth in range(1, 9)] == KNOWN_PERFT_8X8


def openspiel_perft(spiel_state, depth: int) -> int:
    if depth == 0:
        return 1
    if spiel_state.is_terminal():
        return 0
    total = 0
    for action in spiel_state.legal_actions():
        child = spiel_state.clone()
        child.apply_action(action)
        total += openspiel_perft(child, depth - 1)
    return total


def test_perft_8x8_matches_openspiel():
    spiel = openspiel_game()
    assert [openspiel_perft(spiel.new_initial_state(), d) for d in range(1, 7)] == \
        KNOWN_PERFT_8X8[:6]


# ---- the 6x6 game against the reference ---------------------------------------------------
def test_perft_6x6_matches_the_reference():
    start = GAME.initial_state()
    compiled = [othello.perft(start, depth) for depth in range(1, 8)]
    assert compiled == [ref_perft(ref_start(6), 1, depth) for depth in range(1, 8)]
    assert compiled[:3] == [4, 12, 56]  # the start's symmetry makes the first plies alike


def test_random_6x6_games_agree_with_the_reference():
    rng = np.random.default_rng(6)
    endings = {LAST_MOVER_WON: 0, TO_MOVE_WON: 0, DRAW: 0}
    passes = 0
    for _ in range(300):
        state, board, player, plies = GAME.initial_state(), ref_start(6), 1, 0
        while not GAME.is_terminal(state):
            assert board_of(state, 6) == board
            moves = ref_moves(board, player) or [othello.PASS]
            assert GAME.legal_actions(state) == legal_actions(state, 6) == moves
            action = int(rng.choice(moves))
            state = GAME.apply(state, action)
            if action != othello.PASS:
                board = ref_play(board, player, action)
            passes += action == othello.PASS
            player, plies = 3 - player, plies + 1
            assert plies <= othello.MAX_GAME_LENGTH
        assert board_of(state, 6) == board
        assert not ref_moves(board, 1) and not ref_moves(board, 2)
        black = sum(line.count(1) for line in board)
        white = sum(line.count(2) for line in board)
        assert GAME.winner(state) == (1 if black > white else 2 if white > black else 0)
        assert GAME.stone_counts(state) == (black, white)
        endings[int(state[STATUS])] += 1
    assert passes > 0 and all(endings.values()), endings


def position(black: list[str], white: list[str], black_to_move: bool = True) -> np.ndarray:
    stones = {colour: sum(1 << GAME.parse_move(c) for c in cells)
              for colour, cells in (("black", black), ("white", white))}
    state = GAME.initial_state()
    state[0] = stones["black"] if black_to_move else stones["white"]
    state[1] = stones["black"] | stones["white"]
    state[2] = 0 if black_to_move else 1
    return state


def test_a_wipe_out_ends_the_game_at_once():
    state = position(["a1"], ["b1"])
    assert GAME.legal_actions(state) == [GAME.parse_move("c1")]
    after = GAME.apply(state, GAME.parse_move("c1"))
    assert after[STATUS] == LAST_MOVER_WON and GAME.winner(after) == 1
    assert GAME.terminal_value(after) == -1.0


def test_the_side_to_move_can_win_when_the_game_ends():
    # Black's only move c1 takes b1; then nobody can move, Black has 3 stones, White 4.
    state = position(["a1"], ["b1", "f4", "f5", "f6", "e6"])
    assert GAME.legal_actions(state) == [GAME.parse_move("c1")]
    after = GAME.apply(state, GAME.parse_move("c1"))
    assert after[STATUS] == TO_MOVE_WON and GAME.winner(after) == 2
    assert GAME.stone_counts(after) == (3, 4) and GAME.terminal_value(after) == 1.0


def test_a_player_without_a_flip_passes_and_the_game_goes_on():
    state = position(["a1", "c1"], ["b1"])  # b1 is already flanked: Black cannot flip it
    assert GAME.legal_actions(state) == [othello.PASS]
    after = GAME.apply(state, othello.PASS)
    assert not GAME.is_terminal(after) and GAME.legal_actions(after) == [GAME.parse_move("d1")]


def test_pass_is_the_only_move_without_a_flip_and_places_nothing():
    rng = np.random.default_rng(3)
    for _ in range(200):
        state = GAME.initial_state()
        while not GAME.is_terminal(state):
            actions = GAME.legal_actions(state)
            if actions == [othello.PASS]:
                after = GAME.apply(state, othello.PASS)
                assert after[1] == state[1] and after[0] == state[0] ^ state[1]
                assert not GAME.is_terminal(after)  # the opponent can move
                return
            assert othello.PASS not in actions
            with pytest.raises(IllegalMoveError):
                GAME.apply(state, othello.PASS)
            state = GAME.apply(state, int(rng.choice(actions)))
    pytest.fail("no pass in 200 random games")


# ---- symmetries --------------------------------------------------------------------------
def image_state(state: np.ndarray, cell_source: np.ndarray) -> np.ndarray:
    image = state.copy()
    for field in (0, 1):
        bits = othello.unsigned(state[field])
        image[field] = sum(1 << i for i, src in enumerate(cell_source) if (bits >> int(src)) & 1)
    return image


def test_all_eight_symmetries_map_positions_to_equivalent_positions():
    assert len(GAME.symmetries) == 8 and GAME.symmetries[0].name == "identity"
    assert len({s.cell_source.tobytes() for s in GAME.symmetries}) == 8
    start = GAME.initial_state()
    keep_start = [s.name for s in GAME.symmetries
                  if np.array_equal(image_state(start, s.cell_source), start)]
    assert keep_start == ["identity", "rotate180", "transpose", "anti_transpose"]
    rng = np.random.default_rng(8)
    for _ in range(40):
        state = GAME.initial_state()
        images = [image_state(state, s.cell_source) for s in GAME.symmetries]
        while not GAME.is_terminal(state):
            for symmetry, image in zip(GAME.symmetries, images, strict=True):
                assert symmetry.action_source[othello.PASS] == othello.PASS
                assert np.array_equal(image, image_state(state, symmetry.cell_source))
                assert np.array_equal(GAME.encode(image),
                                      GAME.transform_planes(GAME.encode(state), symmetry))
                assert np.array_equal(GAME.legal_mask(image),
                                      GAME.transform_policy(GAME.legal_mask(state), symmetry))
            action = int(rng.choice(GAME.legal_actions(state)))
            state = GAME.apply(state, action)
            images = [GAME.apply(image, int(np.argsort(s.action_source)[action]))
                      for s, image in zip(GAME.symmetries, images, strict=True)]
        assert all(GAME.winner(image) == GAME.winner(state) for image in images)


# ---- notation, planes, rendering ---------------------------------------------------------
def test_notation_round_trips_and_reads_passes():
    assert [GAME.format_move(a) for a in (0, 5, 6, 35, 36)] == ["a1", "f1", "a2", "f6", "pass"]
    for action in range(GAME.num_actions):
        assert GAME.parse_move(GAME.format_move(action)) == action
        assert GAME.parse_move(GAME.format_move(action).upper()) == action
    for text in ("g1", "a7", "a0", "1", "", "pas", "aa"):
        with pytest.raises(IllegalMoveError):
            GAME.parse_move(text)
    rng = np.random.default_rng(1)
    for _ in range(50):
        state, actions = GAME.initial_state(), []
        while not GAME.is_terminal(state):
            actions.append(int(rng.choice(GAME.legal_actions(state))))
            state = GAME.apply(state, actions[-1])
        for text in (GAME.format_sequence(actions), "".join(map(GAME.format_move, actions))):
            replayed, parsed = GAME.play_sequence(text)
            assert parsed == actions and np.array_equal(replayed, state)


def test_play_sequence_names_the_first_bad_move():
    with pytest.raises(IllegalMoveError) as bad:
        GAME.play_sequence("c2 a1")
    assert bad.value.index == 1 and "turn over" in str(bad.value)
    with pytest.raises(IllegalMoveError) as bad:
        GAME.play_sequence("c2 pass")
    assert bad.value.index == 1
    with pytest.raises(IllegalMoveError) as bad:
        GAME.play_sequence("c2 z9")
    assert bad.value.index == 1 and "'z'" in str(bad.value)


def test_encode_planes():
    state = GAME.apply(GAME.initial_state(), GAME.parse_move("c2"))  # White to move
    planes = GAME.encode(state)
    assert planes.shape == (4, 6, 6)
    board = board_of(state, 6)
    assert planes[0].astype(int).tolist() == [[int(v == 2) for v in r] for r in board]
    assert planes[1].astype(int).tolist() == [[int(v == 1) for v in r] for r in board]
    legal = np.zeros(36)
    legal[ref_moves(board, 2)] = 1
    assert planes[2].ravel().tolist() == legal.tolist() and planes[3].all()


def test_render_shows_the_board_as_openspiel_prints_it():
    state = GAME.apply(GAME.initial_state(), GAME.parse_move("c2"))
    text = GAME.render(state, last=GAME.landing_cell(state, 8))
    assert text.splitlines() == [
        "  a b c d e f",
        "1 . . . . . . 1",
        "2 . .[X]. . . 2",
        "3 . . X X . . 3",
        "4 . . X O . . 4",
        "5 . . . . . . 5",
        "6 . . . . . . 6",
        "  a b c d e f    X 4  O 1",
    ]
    assert GAME.landing_cell(state, othello.PASS) is None
    assert GAME.render(state, last=None).splitlines()[2] == "2 . . X . . . 2"
