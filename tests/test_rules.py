"""The compiled rules of both games against known counts and an independent reference."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from numba import njit

from zeroplay.games import CONNECT4, TICTACTOE, Game, IllegalMoveError, dispatch
from zeroplay.games import reference_rules as rules
from zeroplay.games.base import OCCUPIED, STATE_SIZE, STATUS, STONES

GAMES = {"tictactoe": TICTACTOE, "connect4": CONNECT4}


# ---- helpers --------------------------------------------------------------------------------
def ref_planes(ref: rules.RefState) -> np.ndarray:
    return np.array(rules.encode(ref), dtype=np.float32)


def assert_agrees(game: Game, state: np.ndarray, ref: rules.RefState) -> None:
    """Everything the Python wrappers say about ``state`` matches the reference position."""
    where = f"{game.name} after {game.format_sequence(ref.moves)!r}"
    assert game.to_move(state) == ref.player, where
    assert game.is_terminal(state) == rules.is_over(ref), where
    assert game.winner(state) == ref.result, where
    if ref.result is None:
        assert game.terminal_value(state) == 0.0, where
    else:  # the side to move has lost (or drawn): the last mover made the line
        assert game.terminal_value(state) == (0.0 if ref.result == 0 else -1.0), where
    np.testing.assert_array_equal(game.encode(state), ref_planes(ref), err_msg=where)
    if not rules.is_over(ref):
        # Legality of a finished game is left to the callers (they check STATUS first).
        legal = rules.legal_moves(ref)
        assert game.legal_actions(state) == legal, where
        mask = np.zeros(game.num_actions, dtype=np.bool_)
        assert dispatch.legal_mask(game.game_id, state, mask) == len(legal), where
        for a in range(game.num_actions):
            assert dispatch.is_legal(game.game_id, state, a) == (a in legal), (where, a)


def state_after(game: Game, moves: list[int]) -> np.ndarray:
    state = game.initial_state()
    for m in moves:
        state = game.apply(state, m)
    return state


def moves_of(text: str) -> list[int]:
    return [int(ch) - 1 for ch in text]


def random_game(name: str, rng: np.random.Generator, avoid_wins: bool = False) -> list[int]:
    """A random game of the reference; ``avoid_wins`` never completes a line if it can help it
    (which makes full-board draws common enough to sample in Connect Four)."""
    ref = rules.new_game(name)
    while not rules.is_over(ref):
        legal = rules.legal_moves(ref)
        if avoid_wins:
            quiet = [m for m in legal if rules.play(ref, m).result in (None, 0)]
            legal = quiet or legal
        ref = rules.play(ref, int(rng.choice(legal)))
    return ref.moves


# ---- initial position -----------------------------------------------------------------------
@pytest.mark.parametrize("name", GAMES)
def test_initial_state(name):
    game = GAMES[name]
    state = game.initial_state()
    assert_agrees(game, state, rules.new_game(name))
    assert game.legal_actions(state) == list(range(game.num_actions))
    planes = game.encode(state)
    assert planes.shape == (game.num_planes, *game.board_shape)
    assert planes[0].sum() == planes[1].sum() == 0
    assert (planes[2] == 1).all()


# ---- tic-tac-toe: exhaustive counts ------------------------------------------------------------
def test_tictactoe_counts_5478_positions_255168_games():
    """Every game from the empty board: 5,478 distinct positions, 255,168 games.

    The walk memoises on the whole state array: ``apply`` is a function of it alone, so the
    per-state game counts equal those of a plain (550k-node) enumeration.
    """
    game = TICTACTOE
    positions: set[tuple[int, int]] = set()
    memo: dict[tuple[int, ...], np.ndarray] = {}

    def results_below(state: np.ndarray) -> np.ndarray:  # games won by nobody, p1, p2
        key = tuple(int(x) for x in state)
        if key in memo:
            return memo[key]
        positions.add((int(state[STONES]), int(state[OCCUPIED])))
        out = np.zeros(3, dtype=np.int64)
        if game.is_terminal(state):
            out[game.winner(state)] = 1
        else:
            for a in game.legal_actions(state):
                out += results_below(game.apply(state, a))
        memo[key] = out
        return out

    draws, p1, p2 = results_below(game.initial_state())
    assert len(positions) == 5478
    assert (p1, p2, draws) == (131184, 77904, 46080)
    assert p1 + p2 + draws == 255168


def test_tictactoe_every_position_agrees_with_reference():
    """Walk all reachable positions of both implementations side by side."""
    game = TICTACTOE
    seen: dict[tuple, tuple[int, int]] = {}
    games_count: dict[tuple, int] = {}

    def walk(state: np.ndarray, ref: rules.RefState) -> int:
        key = rules.board_key(ref)
        if key in seen:
            # The same board must map to the same compiled state, whatever the move order.
            assert seen[key] == (int(state[STONES]), int(state[OCCUPIED]))
            return games_count[key]
        seen[key] = (int(state[STONES]), int(state[OCCUPIED]))
        assert_agrees(game, state, ref)
        total = 1 if rules.is_over(ref) else 0
        for m in rules.legal_moves(ref):
            total += walk(game.apply(state, m), rules.play(ref, m))
        games_count[key] = total
        return total

    assert walk(game.initial_state(), rules.new_tictactoe()) == 255168
    assert len(seen) == 5478
    assert len(set(seen.values())) == 5478  # distinct boards give distinct compiled states


# ---- Connect Four: positions per ply (OEIS A212693) -----------------------------------------
A212693 = [1, 7, 49, 238, 1120, 4263, 16422, 54859, 184275]


@njit
def _children(states, game_id, num_actions):
    """Every child of every unfinished state (finished ones are not expanded)."""
    out = np.zeros((states.shape[0] * num_actions, STATE_SIZE), dtype=np.int64)
    mask = np.zeros(num_actions, dtype=np.bool_)
    n = 0
    for i in range(states.shape[0]):
        if states[i, STATUS] != 0:
            continue
        dispatch.legal_mask(game_id, states[i], mask)
        for a in range(num_actions):
            if mask[a]:
                out[n] = states[i]
                dispatch.apply_action(game_id, out[n], a)
                n += 1
    return out[:n]


def _distinct(states: np.ndarray) -> np.ndarray:
    _, first = np.unique(states[:, [STONES, OCCUPIED]], axis=0, return_index=True)
    return states[np.sort(first)]


def test_connect4_positions_per_ply_match_a212693():
    game = CONNECT4
    layer = game.initial_state()[None, :]
    counts = [len(layer)]
    finished = []
    for _ in range(8):
        children = _children(layer, game.game_id, game.num_actions)
        layer = _distinct(children)
        # Dedupe on (STONES, OCCUPIED) must not merge states that differ elsewhere.
        assert len(np.unique(children, axis=0)) == len(layer)
        counts.append(len(layer))
        finished.append(int((layer[:, STATUS] != 0).sum()))
    assert counts == A212693
    # Nobody can have four before ply 7, where player 1 first can; the published count
    # does not expand those finished games (expanding them would give 186,389 at ply 8).
    assert finished[:6] == [0] * 6
    assert finished[6] > 0
    assert finished[7] > 0


def test_connect4_every_position_to_ply_6_agrees_with_reference():
    """Breadth-first over both implementations side by side: same positions, same counts."""
    game = CONNECT4
    layer = {rules.board_key(rules.new_connect4()): (game.initial_state(), rules.new_connect4())}
    for ply in range(7):
        assert len(layer) == A212693[ply]
        keys = {(int(s[STONES]), int(s[OCCUPIED])) for s, _ in layer.values()}
        assert len(keys) == len(layer)
        nxt: dict[tuple, tuple[np.ndarray, rules.RefState]] = {}
        for state, ref in layer.values():
            assert_agrees(game, state, ref)
            if ply == 6:
                continue
            for m in rules.legal_moves(ref):
                child_ref = rules.play(ref, m)
                key = rules.board_key(child_ref)
                if key not in nxt:
                    nxt[key] = (game.apply(state, m), child_ref)
        layer = nxt


# ---- random games against the reference ------------------------------------------------------
def _play_and_compare(name: str, move_lists: list[list[int]]) -> Counter:
    """Replay games in both implementations, comparing every position; tally the endings."""
    game = GAMES[name]
    endings: Counter = Counter()
    for moves in move_lists:
        state, ref = game.initial_state(), rules.new_game(name)
        assert_agrees(game, state, ref)
        for m in moves:
            parent, before = state, state.copy()
            state, ref = game.apply(parent, m), rules.play(ref, m)
            np.testing.assert_array_equal(parent, before)
            assert_agrees(game, state, ref)
        # The sample ends every game with its final move, and both agree it is final.
        assert game.is_terminal(state) and rules.is_over(ref)
        assert len(moves) <= game.max_game_length
        endings["games"] += 1
        if ref.result == 0:
            endings["draw"] += 1
            assert rules.board_full(ref)
        else:
            for _, direction in rules.winning_lines(ref):
                endings[direction] += 1
            endings[f"won by {ref.result}"] += 1
            if rules.board_full(ref):
                endings["won on the last cell"] += 1
    return endings


def test_tictactoe_random_games_agree_with_reference():
    rng = np.random.default_rng(20240601)
    games = [random_game("tictactoe", rng) for _ in range(2000)]
    endings = _play_and_compare("tictactoe", games)
    assert endings["games"] == 2000
    for category in (rules.HORIZONTAL, rules.VERTICAL, rules.DIAGONAL, rules.ANTI_DIAGONAL, "draw"):
        assert endings[category] >= 10, (category, endings)
    assert endings["won by 1"] > 0 and endings["won by 2"] > 0
    assert endings["won on the last cell"] > 0, endings


def test_connect4_random_games_agree_with_reference():
    rng = np.random.default_rng(7)
    games = [random_game("connect4", rng) for _ in range(2000)]
    # Random games almost never fill the board; these avoid completing a line while they can.
    games += [random_game("connect4", rng, avoid_wins=True) for _ in range(150)]
    endings = _play_and_compare("connect4", games)
    assert endings["games"] == 2150
    for category in (rules.HORIZONTAL, rules.VERTICAL, rules.DIAGONAL, rules.ANTI_DIAGONAL):
        assert endings[category] >= 50, (category, endings)
    assert endings["won by 1"] > 0 and endings["won by 2"] > 0
    assert endings["draw"] >= 3, endings


# ---- hand-written positions ----------------------------------------------------------------
# (game, moves, winner or None while the game goes on, direction of the winning line)
POSITIONS = [
    ("tictactoe", "14253", 1, rules.HORIZONTAL),  # top row
    ("tictactoe", "41526", 1, rules.HORIZONTAL),  # middle row
    ("tictactoe", "71829", 1, rules.HORIZONTAL),  # bottom row
    ("tictactoe", "12457", 1, rules.VERTICAL),  # left column
    ("tictactoe", "21538", 1, rules.VERTICAL),  # middle column
    ("tictactoe", "12569", 1, rules.DIAGONAL),  # 1-5-9
    ("tictactoe", "31527", 1, rules.ANTI_DIAGONAL),  # 3-5-7
    ("tictactoe", "415293", 2, rules.HORIZONTAL),  # O on the top row
    ("tictactoe", "213497", 2, rules.VERTICAL),  # O on the left column
    ("tictactoe", "123547698", 0, None),  # full board, no line
    ("tictactoe", "512346789", 0, None),
    ("tictactoe", "312456987", 1, rules.ANTI_DIAGONAL),  # the 9th move fills the board and wins
    ("tictactoe", "1234", None, None),
    ("tictactoe", "15984", None, None),
    ("connect4", "4455667", 1, rules.HORIZONTAL),  # bottom row, columns 4-7
    ("connect4", "445566", None, None),
    ("connect4", "1212121", 1, rules.VERTICAL),
    ("connect4", "121212", None, None),
    ("connect4", "21312131", 2, rules.VERTICAL),
    ("connect4", "1223343445", 2, rules.HORIZONTAL),
    ("connect4", "12234334544", 1, rules.ANTI_DIAGONAL),  # bottom-left to top-right
    ("connect4", "76654554344", 1, rules.DIAGONAL),  # its mirror image
    # Player 1 holds the top three cells of column 1 and the bottom of column 2: adjacent in
    # a bit layout without a spacer row, but no four on the board.
    ("connect4", "21317115161", None, None),
    ("connect4", "323577217566375543364112357624674611512244", 0, None),  # 42-ply draw
    ("connect4", "271664772221321456325575717361444314355366", 2, None),  # won on ply 42
    ("connect4", "44671267237326235511767462361213513457554", 1, None),  # won on ply 41
]


@pytest.mark.parametrize(("name", "text", "winner", "direction"), POSITIONS)
def test_hand_written_position(name, text, winner, direction):
    game = GAMES[name]
    ref = rules.from_notation(name, text)
    # The reference must agree with the expectation written here...
    assert ref.result == winner
    if direction is not None:
        assert (winner, direction) in rules.winning_lines(ref)
    # ...and the compiled rules with both, at every prefix.
    moves = moves_of(text)
    state = game.initial_state()
    for i, m in enumerate(moves):
        assert not game.is_terminal(state), text[:i]
        state = game.apply(state, m)
    assert game.winner(state) == winner
    assert game.is_terminal(state) == (winner is not None)
    assert_agrees(game, state, ref)


def test_connect4_win_needs_four_not_three():
    game = CONNECT4
    for text in ("445566", "121212", "12233434", "1213"):
        assert game.winner(state_after(game, moves_of(text))) is None, text


# ---- apply ---------------------------------------------------------------------------------
@pytest.mark.parametrize("name", GAMES)
def test_apply_leaves_the_callers_state_unchanged(name):
    game = GAMES[name]
    rng = np.random.default_rng(3)
    for _ in range(50):
        moves = random_game(name, rng)
        state = game.initial_state()
        for m in moves:
            before = state.copy()
            child = game.apply(state, m)
            np.testing.assert_array_equal(state, before)
            assert child is not state
            assert child[2] == state[2] + 1
            assert child[OCCUPIED] != state[OCCUPIED]
            state = child


@pytest.mark.parametrize(
    ("name", "text", "action"),
    [
        ("tictactoe", "5", 4),  # taken cell
        ("tictactoe", "1234", 0),
        ("tictactoe", "", -1),
        ("tictactoe", "", 9),
        ("connect4", "111111", 0),  # full column
        ("connect4", "444444", 3),
        ("connect4", "", -1),
        ("connect4", "", 7),
    ],
)
def test_apply_illegal_move_raises(name, text, action):
    game = GAMES[name]
    state = state_after(game, moves_of(text))
    before = state.copy()
    with pytest.raises(IllegalMoveError):
        game.apply(state, action)
    np.testing.assert_array_equal(state, before)


@pytest.mark.parametrize(("name", "text"), [("tictactoe", "14253"), ("connect4", "1212121")])
def test_apply_after_the_game_is_over_raises(name, text):
    game = GAMES[name]
    state = state_after(game, moves_of(text))
    assert game.winner(state) == 1
    with pytest.raises(IllegalMoveError):
        game.apply(state, 8 if name == "tictactoe" else 6)
