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
