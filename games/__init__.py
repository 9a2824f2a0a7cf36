"""Game rules. Each game is one module exposing a ``Game`` and compiled rule functions."""

from __future__ import annotations

from games.base import STATE_SIZE, Game, IllegalMoveError, Symmetry
from games.connect4 import CONNECT4
from games.tictactoe import TICTACTOE

GAMES: dict[str, Game] = {g.name: g for g in (TICTACTOE, CONNECT4)}


def get_game(name: str) -> Game:
    """The game called ``name``; ``ValueError`` listing the known games otherwise."""
    try:
        return GAMES[name]
    except KeyError:
        known = ", ".join(sorted(GAMES))
        raise ValueError(f"unknown game {name!r} (known: {known})") from None


__all__ = ["GAMES", "STATE_SIZE", "Game", "IllegalMoveError", "Symmetry", "get_game"]
