"""A conformance kit for games: ``check_game(game)`` checks that a game keeps its own promises
(consistency) and that it plays the game it claims to (correctness, against the independent
``Game.reference`` the game declares). The built-in games' tests call it, and so should a
new game's:

    from zeroplay.games.testing import check_game
    def test_my_game_conforms():
        check_game(MY_GAME)

Consistency: random games, checking at every position the legal moves against the compiled
dispatch, the notation both ways, each move's stone where ``landing_cell`` says (a pass
places none), the result against ``terminal_value`` and ``winning_line``, and the symmetries
(replayed from the start, and through ``Game.transform_state`` where the game gives it).
Correctness: the reference's counts (distinct positions after each ply, every game, every
position), and its independent rules played side by side on random games (board, legal moves,
result). ``compiled=False`` skips what needs the game's registry line and compiled dispatch
(a game being written, or a deliberately broken copy of one).

It raises ``AssertionError`` naming the first broken promise (with the moves that led there).
"""

from __future__ import annotations

import numpy as np

from zeroplay.games import dispatch
from zeroplay.games.base import OCCUPIED, PLY, STATE_SIZE, Game, Reference, Symmetry
from zeroplay.games.registry import GAME_MODULES


def check_game(game: Game, games: int = 200, seed: int = 0, compiled: bool = True) -> None:
    """Check ``game`` against its invariants on ``games`` random games and against its
    reference (``AssertionError`` when it has none)."""
    if compiled:
        _check_registration(game)
    _check_description(game)
    _check_notation(game)
    rng = np.random.default_rng(seed)
    for _ in range(games):
        actions = _check_random_game(game, rng, compiled)
        _check_symmetries(game, actions)
    check_reference(game, games=games, seed=seed)


def check_reference(game: Game, games: int = 200, seed: int = 0) -> None:
    """Check ``game`` against ``game.reference()``: its counts, and its rules side by side
    on ``games`` random games."""
    assert game.reference is not None, (
        f"{game.name}: declare a reference (Game.reference): known counts (positions by ply) "
        "and/or an independent implementation of the rules")
    reference = game.reference()
    assert reference.positions_by_ply or reference.games or reference.positions \
        or reference.rules, f"{game.name}: the reference holds nothing to check"
    _check_counts(game, reference)
    if reference.rules is not None:
        rng = np.random.default_rng(seed)
        for _ in range(games):
            _check_against_rules(game, reference, rng)


def _fail(game: Game, actions: list[int], promise: str) -> AssertionError:
    moves = game.format_sequence(actions) or "none"
    return AssertionError(f"{game.name}: {promise} (moves: {moves})")


def _check_registration(game: Game) -> None:
    assert game.name in GAME_MODULES, f"{game.name}: not listed in games/registry.py"
    ids = [__import__(f"zeroplay.games.{name}", fromlist=["GAME_ID"]).GAME_ID
           for name in GAME_MODULES]
    assert ids.count(game.game_id) == 1, f"{game.name}: game_id {game.game_id} is not unique"


def _check_description(game: Game) -> None:
    assert game.num_actions >= 1 and game.max_game_length >= 1
    assert len(game.board_shape) == 2 and game.num_planes >= 1
    assert game.symmetries, f"{game.name}: list at least the identity symmetry"
    identity = game.symmetries[0]
    cells = game.board_shape[0] * game.board_shape[1]
    assert np.array_equal(identity.cell_source, np.arange(cells)), "symmetry 0 is the identity"
    assert np.array_equal(identity.action_source, np.arange(game.num_actions))
    state = game.initial_state()
    assert state.shape == (STATE_SIZE,) and not game.is_terminal(state)
    assert game.to_move(state) == 1 and game.winner(state) is None
    for symmetry in game.symmetries:  # permutations; one that moves the start, a state map
        assert sorted(symmetry.cell_source.tolist()) == list(range(cells)), symmetry.name
        assert sorted(symmetry.action_source.tolist()) == list(range(game.num_actions))
        assert _keeps_start(game, symmetry) or game.transform_state(state, symmetry) is not None, (
            f"{symmetry.name} moves the start position: give Game.transform_state")
    if game.pass_action is not None:
        assert 0 <= game.pass_action < game.num_actions, f"{game.name}: pass_action out of range"
    first, second = game.stage_limits()
    assert 0 <= first < second, f"{game.name}: stage_bounds must rise"
    assert game.move_help and game.title


def _check_notation(game: Game) -> None:
    names = game.move_names()
    assert len(set(names)) == len(names), f"{game.name}: two actions share a move name"
    for action, text in enumerate(names):
        assert text and text == text.strip(), f"{game.name}: move name {text!r}"
        assert game.parse_move(text) == action, f"{game.name}: {text!r} does not parse back"
    example = game.example_moves
    if example:
        game.play_sequence(example)  # help texts show it: it must be a game in progress


def _board(game: Game, state: np.ndarray) -> np.ndarray:
    return game.cell_owners(state)


def _check_position(game: Game, state: np.ndarray, actions: list[int], compiled: bool) -> None:
    legal = game.legal_mask(state)
    planes = game.encode(state)
    if planes.shape != (game.num_planes, *game.board_shape):
        raise _fail(game, actions, f"encode gives shape {planes.shape}")
    if (planes[0] * planes[1]).any():
        raise _fail(game, actions, "a cell holds stones of both players")
    if bin(int(state[OCCUPIED])).count("1") != int((_board(game, state) > 0).sum()):
        raise _fail(game, actions, "the planes do not show every stone on the board")
    if game.is_terminal(state):
        if legal.any():
            raise _fail(game, actions, "a finished game has legal moves")
        return
    if not legal.any():
        raise _fail(game, actions, "a game that goes on has no legal move")
    if not compiled:
        return
    compiled_mask = np.zeros(game.num_actions, dtype=np.bool_)
    count = dispatch.legal_mask(game.game_id, state, compiled_mask)
    if count != legal.sum() or not np.array_equal(compiled_mask, legal):
        raise _fail(game, actions, "dispatch.legal_mask disagrees with the game's rules")
    for action in range(game.num_actions):
        if bool(dispatch.is_legal(game.game_id, state, action)) != bool(legal[action]):
            raise _fail(game, actions, f"is_legal({game.format_move(action)}) disagrees")


def _check_move(game: Game, state: np.ndarray, action: int, child: np.ndarray,
                actions: list[int]) -> None:
    """One move: a ply more; a stone on the landing cell (the mover's), or none for a move
    that places nothing."""
    cell = game.landing_cell(state, action)
    before = bin(int(state[OCCUPIED])).count("1")
    after = bin(int(child[OCCUPIED])).count("1")
    if child[PLY] != state[PLY] + 1:
        raise _fail(game, actions, "a move must add one ply")
    if (cell is None) != (action == game.pass_action):
        raise _fail(game, actions, "landing_cell is None exactly for the pass action")
    if cell is None:
        if child[OCCUPIED] != state[OCCUPIED]:
            raise _fail(game, actions, "a move that places nothing changed the board")
        return
    if _board(game, state)[cell]:
        raise _fail(game, actions, f"landing_cell of {game.format_move(action)} is taken")
    if after != before + 1:
        raise _fail(game, actions, "a move must add one stone")
    mover = game.to_move(state)
    if _board(game, child)[cell] != mover:
        raise _fail(game, actions, "the mover's stone is not where landing_cell says")


def _check_random_game(game: Game, rng: np.random.Generator, compiled: bool) -> list[int]:
    state, actions = game.initial_state(), []
    while not game.is_terminal(state):
        _check_position(game, state, actions, compiled)
        action = int(rng.choice(game.legal_actions(state)))
        child = game.apply(state, action)
        actions.append(action)
        _check_move(game, state, action, child, actions)
        if compiled:
            copy = state.copy()
            dispatch.apply_action(game.game_id, copy, action)
            if not np.array_equal(copy, child):
                raise _fail(game, actions, "dispatch.apply_action disagrees with Game.apply")
        if len(actions) > game.max_game_length:
            raise _fail(game, actions, "longer than max_game_length")
        state = child
    _check_position(game, state, actions, compiled)
    _check_ending(game, state, actions)
    text = game.format_sequence(actions)
    if game.split_moves(text) != [game.format_move(a) for a in actions]:
        raise _fail(game, actions, "split_moves(format_sequence(moves)) differs")
    replayed, parsed = game.play_sequence(text)
    if parsed != actions or not np.array_equal(replayed, state):
        raise _fail(game, actions, "play_sequence(format_sequence(moves)) differs")
    return actions


def _check_ending(game: Game, state: np.ndarray, actions: list[int]) -> None:
    """The result, its value for the side to move, and the winning line where the game has
    lines. Either side may have won (the last mover, or the side to move)."""
    winner = game.winner(state)
    if winner not in (0, 1, 2):
        raise _fail(game, actions, f"winner {winner} of a finished game")
    expected = 0.0 if winner == 0 else (1.0 if winner == game.to_move(state) else -1.0)
    if game.terminal_value(state) != expected:
        raise _fail(game, actions, "terminal_value is not the side to move's result")
    line = game.winning_line(state)
    if not game.has_winning_line:
        if line:
            raise _fail(game, actions, "a winning_line in a game without lines")
        return
    if (winner != 0) != bool(line):
        raise _fail(game, actions, "winning_line is empty for a win, or given for a draw")
    board = _board(game, state)
    if not all(board[cell] == winner for cell in line):
        raise _fail(game, actions, "winning_line has a cell without the winner's stone")


def _keeps_start(game: Game, symmetry: Symmetry) -> bool:
    planes = game.encode(game.initial_state())
    return np.array_equal(game.transform_planes(planes, symmetry), planes)


def _check_symmetries(game: Game, actions: list[int]) -> None:
    """Every symmetry maps each position of the game onto an equivalent one: planes, legal
    moves and results. A symmetry that keeps the start is checked by playing the image of
    every move from it; where the game maps states (``Game.transform_state``; it must for a
    symmetry that moves the start, e.g. one swapping its colours), also each move's image
    from each position's image must reach the next position's image."""
    for symmetry in game.symmetries[1:]:
        image_of = np.argsort(symmetry.action_source)  # action a -> its image
        if _keeps_start(game, symmetry):
            state, image = game.initial_state(), game.initial_state()
            for played, action in enumerate(actions):
                _check_image(game, state, image, symmetry, actions[:played])
                state = game.apply(state, action)
                image = game.apply(image, int(image_of[action]))
            if game.winner(image) != game.winner(state):
                raise _fail(game, actions, f"{symmetry.name}: the image game ends otherwise")
        state = game.initial_state()
        if game.transform_state(state, symmetry) is None:
            continue
        for played, action in enumerate(actions):
            image = game.transform_state(state, symmetry)
            _check_image(game, state, image, symmetry, actions[:played])
            state = game.apply(state, action)
            if not np.array_equal(game.apply(image, int(image_of[action])),
                                  game.transform_state(state, symmetry)):
                raise _fail(game, actions[:played + 1],
                            f"{symmetry.name}: the move's image does not reach the image")
        if game.winner(game.transform_state(state, symmetry)) != game.winner(state):
            raise _fail(game, actions, f"{symmetry.name}: the image game ends otherwise")


def _check_image(game: Game, state: np.ndarray, image: np.ndarray, symmetry: Symmetry,
                 actions: list[int]) -> None:
    if not np.array_equal(game.encode(image), game.transform_planes(game.encode(state), symmetry)):
        raise _fail(game, actions, f"{symmetry.name}: planes differ")
    if not np.array_equal(game.legal_mask(image),
                          game.transform_policy(game.legal_mask(state), symmetry)):
        raise _fail(game, actions, f"{symmetry.name}: legal moves differ")


# ---- the reference ------------------------------------------------------------------------
def count_positions(game: Game, plies: int) -> list[int]:
    """Distinct positions after exactly n actions from the start, n = 0 .. ``plies``
    (positions are whole states: board, side to move and result)."""
    layer = {tuple(game.initial_state().tolist())}
    counts = [1]
    for _ in range(plies):
        following: set[tuple[int, ...]] = set()
        for fields in layer:
            state = np.array(fields, dtype=np.int64)
            for action in game.legal_actions(state):
                following.add(tuple(game.apply(state, action).tolist()))
        layer = following
        counts.append(len(layer))
    return counts


def count_games(game: Game) -> tuple[int, int]:
    """Every game from the start to its end, and every distinct reachable position (finished
    ones included): for games small enough to walk whole."""
    paths: dict[tuple[int, ...], int] = {}  # position -> games that go on from it

    def games_from(state: np.ndarray) -> int:
        key = tuple(state.tolist())
        if key not in paths:
            paths[key] = 1 if game.is_terminal(state) else sum(
                games_from(game.apply(state, action)) for action in game.legal_actions(state))
        return paths[key]

    total = games_from(game.initial_state())
    return total, len(paths)


def _check_counts(game: Game, reference: Reference) -> None:
    if reference.positions_by_ply:
        found = count_positions(game, len(reference.positions_by_ply) - 1)
        assert found == list(reference.positions_by_ply), (
            f"{game.name}: distinct positions by ply {found}, the reference says "
            f"{list(reference.positions_by_ply)}")
    if reference.games is not None or reference.positions is not None:
        games, positions = count_games(game)
        if reference.games is not None:
            assert games == reference.games, (
                f"{game.name}: {games:,} games from the start, the reference says "
                f"{reference.games:,}")
        if reference.positions is not None:
            assert positions == reference.positions, (
                f"{game.name}: {positions:,} reachable positions, the reference says "
                f"{reference.positions:,}")


def _check_against_rules(game: Game, reference: Reference, rng: np.random.Generator) -> None:
    """One random game played by the game and by the reference's rules side by side."""
    rules = reference.rules
    state, position, actions = game.initial_state(), rules.initial(), []
    while True:
        board = _board(game, state).tolist()
        if board != list(rules.board(position)):
            raise _fail(game, actions, f"the board differs from the reference's: {board} "
                                       f"against {list(rules.board(position))}")
        if game.winner(state) != rules.winner(position):
            raise _fail(game, actions, f"the result is {game.winner(state)}, the reference "
                                       f"says {rules.winner(position)}")
        legal = game.legal_actions(state)
        if legal != sorted(rules.legal(position)):
            raise _fail(game, actions, f"legal moves {legal}, the reference says "
                                       f"{sorted(rules.legal(position))}")
        if not legal:
            return
        action = int(rng.choice(legal))
        state, position = game.apply(state, action), rules.play(position, action)
        actions.append(action)
