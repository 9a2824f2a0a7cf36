"""A conformance kit for games: ``check_game(game)`` plays random games and checks that the
game keeps its own promises. The built-in games' tests call it, and so should a new game's:

    from zeroplay.games.testing import check_game
    def test_my_game_conforms():
        check_game(MY_GAME)

It raises ``AssertionError`` naming the first broken promise (with the moves that led there).
"""

from __future__ import annotations

import numpy as np

from zeroplay.games import dispatch
from zeroplay.games.base import OCCUPIED, PLY, STATE_SIZE, Game
from zeroplay.games.registry import GAME_MODULES


def check_game(game: Game, games: int = 200, seed: int = 0) -> None:
    """Check ``game`` against its invariants on ``games`` random playouts."""
    _check_description(game)
    _check_notation(game)
    rng = np.random.default_rng(seed)
    for _ in range(games):
        actions = _check_random_game(game, rng)
        _check_symmetries(game, actions)


def _fail(game: Game, actions: list[int], promise: str) -> AssertionError:
    moves = ", ".join(game.format_move(a) for a in actions) or "none"
    return AssertionError(f"{game.name}: {promise} (moves: {moves})")


def _check_description(game: Game) -> None:
    assert game.name in GAME_MODULES, f"{game.name}: not listed in games/registry.py"
    ids = [__import__(f"zeroplay.games.{name}", fromlist=["GAME_ID"]).GAME_ID
           for name in GAME_MODULES]
    assert ids.count(game.game_id) == 1, f"{game.name}: game_id {game.game_id} is not unique"
    assert game.num_actions >= 1 and game.max_game_length >= 1
    assert len(game.board_shape) == 2 and game.num_planes >= 1
    assert game.symmetries, f"{game.name}: list at least the identity symmetry"
    identity = game.symmetries[0]
    cells = game.board_shape[0] * game.board_shape[1]
    assert np.array_equal(identity.cell_source, np.arange(cells)), "symmetry 0 is the identity"
    assert np.array_equal(identity.action_source, np.arange(game.num_actions))
    for symmetry in game.symmetries:  # permutations of the cells and of the actions
        assert sorted(symmetry.cell_source.tolist()) == list(range(cells)), symmetry.name
        assert sorted(symmetry.action_source.tolist()) == list(range(game.num_actions))
    state = game.initial_state()
    assert state.shape == (STATE_SIZE,) and not game.is_terminal(state)
    assert game.to_move(state) == 1 and game.winner(state) is None


def _check_notation(game: Game) -> None:
    for action in range(game.num_actions):
        text = game.format_move(action)
        assert game.parse_move(text) == action, f"{game.name}: {text!r} does not parse back"


def _check_position(game: Game, state: np.ndarray, actions: list[int]) -> None:
    legal = game.legal_mask(state)
    planes = game.encode(state)
    if planes.shape != (game.num_planes, *game.board_shape):
        raise _fail(game, actions, f"encode gives shape {planes.shape}")
    compiled_mask = np.zeros(game.num_actions, dtype=np.bool_)
    if game.is_terminal(state):
        if legal.any():
            raise _fail(game, actions, "a finished game has legal moves")
        return
    count = dispatch.legal_mask(game.game_id, state, compiled_mask)
    if count != legal.sum() or not np.array_equal(compiled_mask, legal):
        raise _fail(game, actions, "dispatch.legal_mask disagrees with the game's rules")
    if not legal.any():
        raise _fail(game, actions, "a game that goes on has no legal move")
    for action in range(game.num_actions):
        if bool(dispatch.is_legal(game.game_id, state, action)) != bool(legal[action]):
            raise _fail(game, actions, f"is_legal({game.format_move(action)}) disagrees")


def _check_random_game(game: Game, rng: np.random.Generator) -> list[int]:
    state, actions = game.initial_state(), []
    while not game.is_terminal(state):
        _check_position(game, state, actions)
        action = int(rng.choice(game.legal_actions(state)))
        cell = game.landing_cell(state, action)
        if game.encode(state)[:2].reshape(2, -1)[:, cell].any():
            raise _fail(game, actions, f"landing_cell of {action} is already taken")
        child = game.apply(state, action)
        actions.append(action)
        if child[PLY] != state[PLY] + 1 or bin(int(child[OCCUPIED])).count("1") != len(actions):
            raise _fail(game, actions, "a move must add one ply and one stone")
        # The mover's stone is on the landing cell (the child's opponent plane, mover's view).
        if not game.encode(child)[1].ravel()[cell]:
            raise _fail(game, actions, "the stone is not where landing_cell says")
        compiled = state.copy()
        dispatch.apply_action(game.game_id, compiled, action)
        if not np.array_equal(compiled, child):
            raise _fail(game, actions, "dispatch.apply_action disagrees with Game.apply")
        if len(actions) > game.max_game_length:
            raise _fail(game, actions, "longer than max_game_length")
        state = child
    _check_position(game, state, actions)
    _check_ending(game, state, actions)
    replayed, parsed = game.play_sequence(game.format_sequence(actions))
    if parsed != actions or not np.array_equal(replayed, state):
        raise _fail(game, actions, "play_sequence(format_sequence(moves)) differs")
    return actions


def _check_ending(game: Game, state: np.ndarray, actions: list[int]) -> None:
    winner = game.winner(state)
    line = game.winning_line(state)
    last_mover = 1 if len(actions) % 2 == 1 else 2
    if winner not in (0, last_mover):
        raise _fail(game, actions, f"winner {winner}, but only the last mover can win")
    if game.terminal_value(state) != (0.0 if winner == 0 else -1.0):
        raise _fail(game, actions, "terminal_value is not the side to move's result")
    if (winner == last_mover) != bool(line):
        raise _fail(game, actions, "winning_line is empty for a win, or given for a draw")
    if line:
        mover_plane = game.encode(state)[1].ravel()  # the last mover is the opponent now
        if not all(mover_plane[cell] for cell in line):
            raise _fail(game, actions, "winning_line has a cell without the winner's stone")


def _check_symmetries(game: Game, actions: list[int]) -> None:
    """Playing the image of every move from the (symmetric) initial position reaches the image
    of every position: planes, legal moves and results."""
    for symmetry in game.symmetries[1:]:
        image_of = np.argsort(symmetry.action_source)  # action a -> its image
        state, image = game.initial_state(), game.initial_state()
        for played, action in enumerate(actions):
            if not np.array_equal(game.encode(image),
                                  game.transform_planes(game.encode(state), symmetry)):
                raise _fail(game, actions[:played], f"{symmetry.name}: planes differ")
            if not np.array_equal(game.legal_mask(image),
                                  game.transform_policy(game.legal_mask(state), symmetry)):
                raise _fail(game, actions[:played], f"{symmetry.name}: legal moves differ")
            state = game.apply(state, action)
            image = game.apply(image, int(image_of[action]))
        if game.winner(image) != game.winner(state):
            raise _fail(game, actions, f"{symmetry.name}: the image game ends otherwise")
