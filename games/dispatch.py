"""Compiled entry points to the rules of every game, chosen by an integer game id.

Numba cannot cache a kernel that takes jitted functions as arguments (see the project notes),
so compiled callers pass ``game.game_id`` and these functions branch to the game's own inlined
rules. Adding a game: one branch in each function below, and an entry in ``games.GAMES``.
"""

from __future__ import annotations

from numba import njit

from games import connect4, tictactoe


@njit(cache=True)
def legal_mask(game_id, state, out) -> int:
    """Write the legal-action mask of ``state`` into ``out``; return how many are legal."""
    if game_id == connect4.GAME_ID:
        return connect4.legal_mask(state, out)
    return tictactoe.legal_mask(state, out)


@njit(cache=True)
def is_legal(game_id, state, action) -> bool:
    if game_id == connect4.GAME_ID:
        return connect4.is_legal(state, action)
    return tictactoe.is_legal(state, action)


@njit(cache=True)
def apply_action(game_id, state, action) -> None:
    """Play ``action`` in place (the caller copies when it needs the old state)."""
    if game_id == connect4.GAME_ID:
        connect4.apply_action(state, action)
    else:
        tictactoe.apply_action(state, action)


@njit(cache=True)
def encode(game_id, state, planes) -> None:
    """Write the network input planes of ``state`` into ``planes`` (side to move's view)."""
    if game_id == connect4.GAME_ID:
        connect4.encode(state, planes)
    else:
        tictactoe.encode(state, planes)


# ---- generic helpers built on the entry points above --------------------------------------

PLAYED, ILLEGAL_MOVE, GAME_OVER = 0, 1, 2


@njit(cache=True)
def play_actions(game_id, state, actions) -> tuple[int, int]:
    """Play ``actions`` in place, stopping at the first that cannot be played.

    Returns ``(PLAYED, -1)`` or ``(ILLEGAL_MOVE | GAME_OVER, index of the offending action)``.
    """
    for index in range(actions.shape[0]):
        if state[3] != 0:
            return GAME_OVER, index
        if not is_legal(game_id, state, actions[index]):
            return ILLEGAL_MOVE, index
        apply_action(game_id, state, actions[index])
    return PLAYED, -1
