"""Board symmetries: planes, policies and moves map consistently, and form a group."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from zeroplay.games import CONNECT4, TICTACTOE
from zeroplay.games import reference_rules as rules

GAMES = {"tictactoe": TICTACTOE, "connect4": CONNECT4}


def random_positions(name: str, count: int, seed: int) -> list[list[int]]:
    """Move lists of random positions: random prefixes of random games (finished ones too)."""
    rng = np.random.default_rng(seed)
    out = [[]]
    while len(out) < count:
        ref = rules.new_game(name)
        while not rules.is_over(ref):
            ref = rules.play(ref, int(rng.choice(rules.legal_moves(ref))))
        out.append(ref.moves[: int(rng.integers(1, len(ref.moves) + 1))])
    return out


def apply_all(game, moves):
    state = game.initial_state()
    for m in moves:
        state = game.apply(state, m)
    return state


def planes_of_board(board: np.ndarray, to_move: int) -> np.ndarray:
    """The three input planes of a board (0 empty, 1, 2) with ``to_move`` to play."""
    return np.stack([board == to_move, board == 3 - to_move, np.ones_like(board)]).astype(
        np.float32
    )


# ---- independent images of a tic-tac-toe board ------------------------------------------------
def numpy_image(board: np.ndarray, name: str) -> np.ndarray:
    """The symmetry called ``name`` ("rot90", "transpose+rot180", ...) in numpy's terms."""
    flip, _, turns = name.rpartition("rot")
    assert flip in ("", "transpose+"), name
    base = board.T if flip else board
    return np.rot90(base, int(turns) // 90)


def dihedral_images(board: np.ndarray) -> list[np.ndarray]:
    """The 8 images of a square board, written out cell by cell (no numpy helpers)."""
    n = board.shape[0]
    maps = [
        lambda r, c: (r, c),
        lambda r, c: (c, n - 1 - r),
        lambda r, c: (n - 1 - r, n - 1 - c),
        lambda r, c: (n - 1 - c, r),
        lambda r, c: (c, r),
        lambda r, c: (r, n - 1 - c),
        lambda r, c: (n - 1 - c, n - 1 - r),
        lambda r, c: (n - 1 - r, c),
    ]
    images = []
    for source_of in maps:  # new[r, c] = old[source_of(r, c)]
        image = np.zeros_like(board)
        for r in range(n):
            for c in range(n):
                image[r, c] = board[source_of(r, c)]
        images.append(image)
    return images


def image_cell(cell: int, name: str) -> int:
    """Where the content of tic-tac-toe cell ``cell`` lands under symmetry ``name``."""
    marker = np.zeros((3, 3), dtype=np.int64)
    marker.flat[cell] = 1
    (where,) = np.flatnonzero(numpy_image(marker, name))
    return int(where)


def image_move(name: str, sym_name: str, move: int) -> int:
    if name == "connect4":
        return {"identity": move, "mirror": 6 - move}[sym_name]
    return image_cell(move, sym_name)


# ---- the symmetry lists ----------------------------------------------------------------------
def test_symmetry_names():
    assert [s.name for s in CONNECT4.symmetries] == ["identity", "mirror"]
    names = [s.name for s in TICTACTOE.symmetries]
    assert len(names) == len(set(names)) == 8
    assert names[0] == "rot0"  # the identity comes first


@pytest.mark.parametrize("name", GAMES)
def test_symmetries_are_permutations(name):
    game = GAMES[name]
    cells = game.board_shape[0] * game.board_shape[1]
    for sym in game.symmetries:
        assert sorted(sym.cell_source.tolist()) == list(range(cells)), sym.name
        assert sorted(sym.action_source.tolist()) == list(range(game.num_actions)), sym.name
    identity = game.symmetries[0]
    assert identity.cell_source.tolist() == list(range(cells))
    assert identity.action_source.tolist() == list(range(game.num_actions))


@pytest.mark.parametrize("name", GAMES)
def test_symmetries_form_a_group(name):
    game = GAMES[name]
    perms = {tuple(s.cell_source.tolist()) for s in game.symmetries}
    assert len(perms) == len(game.symmetries)  # all distinct
    actions = {tuple(s.action_source.tolist()) for s in game.symmetries}
    for p, q in itertools.product(game.symmetries, repeat=2):
        # Applying p then q: new[i] = mid[q[i]] = old[p[q[i]]].
        assert tuple(p.cell_source[q.cell_source].tolist()) in perms, (p.name, q.name)
        assert tuple(p.action_source[q.action_source].tolist()) in actions, (p.name, q.name)
    for p in game.symmetries:
        assert any(
            (p.cell_source[q.cell_source] == np.arange(p.cell_source.size)).all()
            for q in game.symmetries
        ), p.name


def test_tictactoe_symmetries_are_the_dihedral_group():
    board = np.arange(9).reshape(3, 3)
    theirs = sorted(tuple(s.cell_source.tolist()) for s in TICTACTOE.symmetries)
    ours = sorted(tuple(image.ravel().tolist()) for image in dihedral_images(board))
    assert theirs == ours
    for sym in TICTACTOE.symmetries:
        np.testing.assert_array_equal(sym.action_source, sym.cell_source)  # actions are cells
    # Symmetries keep winning lines winning lines.
    lines = {frozenset(r * 3 + c for r, c in cells) for _, cells in rules.all_lines(3, 3, 3)}
    for sym in TICTACTOE.symmetries:
        inverse = np.argsort(sym.cell_source)  # cell -> where it lands
        assert {frozenset(int(inverse[c]) for c in line) for line in lines} == lines, sym.name


def test_connect4_mirror_reverses_columns():
    mirror = CONNECT4.symmetries[1]
    grid = np.arange(42).reshape(6, 7)
    np.testing.assert_array_equal(mirror.cell_source.reshape(6, 7), grid[:, ::-1])
    np.testing.assert_array_equal(mirror.action_source, [6, 5, 4, 3, 2, 1, 0])


# ---- planes and moves ------------------------------------------------------------------------
def test_tictactoe_planes_match_the_transformed_board():
    game = TICTACTOE
    for moves in random_positions("tictactoe", 150, seed=5):
        ref = rules.play_moves(rules.new_tictactoe(), moves)
        board = np.array(ref.board)
        planes = game.encode(apply_all(game, moves))
        images = []
        for sym in game.symmetries:
            image = numpy_image(board, sym.name)
            expected = planes_of_board(image, ref.player)
            np.testing.assert_array_equal(game.transform_planes(planes, sym), expected, sym.name)
            images.append(image.ravel().tolist())
        dihedral = [image.ravel().tolist() for image in dihedral_images(board)]
        assert sorted(images) == sorted(dihedral)


@pytest.mark.parametrize("name", GAMES)
def test_transformed_moves_give_the_transformed_position(name):
    """Play the image of every move: the position reached is the image position."""
    game = GAMES[name]
    for moves in random_positions(name, 120, seed=9):
        state = apply_all(game, moves)
        planes = game.encode(state)
        for sym in game.symmetries:
            image_moves = [image_move(name, sym.name, m) for m in moves]
            image_state = apply_all(game, image_moves)
            np.testing.assert_array_equal(
                game.encode(image_state), game.transform_planes(planes, sym), sym.name
            )
            assert game.winner(image_state) == game.winner(state)
            image_ref = rules.play_moves(rules.new_game(name), image_moves)
            assert image_ref.result == game.winner(state)
            if game.is_terminal(state):
                continue
            mask = game.legal_mask(state)
            np.testing.assert_array_equal(
                game.transform_policy(mask, sym), game.legal_mask(image_state), sym.name
            )
            for a in game.legal_actions(state):  # children map to children
                b = image_move(name, sym.name, a)
                np.testing.assert_array_equal(
                    game.encode(game.apply(image_state, b)),
                    game.transform_planes(game.encode(game.apply(state, a)), sym),
                    (sym.name, a),
                )


def test_connect4_mirror_planes_are_flipped_left_right():
    game = CONNECT4
    mirror = game.symmetries[1]
    for moves in random_positions("connect4", 100, seed=13):
        ref = rules.play_moves(rules.new_connect4(), moves)
        planes = game.encode(apply_all(game, moves))
        flipped = planes_of_board(np.array(ref.board)[:, ::-1], ref.player)
        np.testing.assert_array_equal(game.transform_planes(planes, mirror), flipped)
        np.testing.assert_array_equal(game.transform_planes(planes, game.symmetries[0]), planes)


# ---- policies --------------------------------------------------------------------------------
@pytest.mark.parametrize("name", GAMES)
def test_one_hot_policy_moves_to_the_image_action(name):
    game = GAMES[name]
    for sym in game.symmetries:
        for a in range(game.num_actions):
            policy = np.zeros(game.num_actions, dtype=np.float32)
            policy[a] = 1.0
            out = game.transform_policy(policy, sym)
            expected = np.zeros_like(policy)
            expected[image_move(name, sym.name, a)] = 1.0
            np.testing.assert_array_equal(out, expected, (sym.name, a))


@pytest.mark.parametrize("name", GAMES)
def test_transforms_work_on_batches_and_leave_inputs_alone(name):
    game = GAMES[name]
    rng = np.random.default_rng(17)
    planes = rng.random((5, game.num_planes, *game.board_shape)).astype(np.float32)
    policy = rng.random((5, game.num_actions)).astype(np.float32)
    planes_before, policy_before = planes.copy(), policy.copy()
    for sym in game.symmetries:
        batch_planes = game.transform_planes(planes, sym)
        batch_policy = game.transform_policy(policy, sym)
        assert batch_planes.shape == planes.shape
        assert batch_policy.shape == policy.shape
        for i in range(5):
            np.testing.assert_array_equal(batch_planes[i], game.transform_planes(planes[i], sym))
            np.testing.assert_array_equal(batch_policy[i], game.transform_policy(policy[i], sym))
        # Probability mass and plane sums are only moved around.
        np.testing.assert_allclose(batch_policy.sum(axis=1), policy.sum(axis=1), rtol=1e-6)
        np.testing.assert_allclose(
            batch_planes.sum(axis=(2, 3)), planes.sum(axis=(2, 3)), rtol=1e-5
        )
    np.testing.assert_array_equal(planes, planes_before)
    np.testing.assert_array_equal(policy, policy_before)


def test_tictactoe_transforms_act_on_the_position_like_numpy():
    """A concrete position, checked by eye: X on 1 and 2, O on 5, X to move... then O."""
    game = TICTACTOE
    state = apply_all(game, [0, 4, 1])  # X 1, O 5, X 2: O to move
    planes = game.encode(state)
    rot90 = next(s for s in game.symmetries if s.name == "rot90")
    # numpy's rot90 turns counter-clockwise: the top row becomes the left column.
    own, opponent = game.transform_planes(planes, rot90)[:2]
    np.testing.assert_array_equal(own, [[0, 0, 0], [0, 1, 0], [0, 0, 0]])
    np.testing.assert_array_equal(opponent, [[0, 0, 0], [1, 0, 0], [1, 0, 0]])
