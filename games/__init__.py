"""Games: each owns everything about itself. A game is one module exposing its compiled
rules and a ``GAME`` (a ``Game`` of ``games/base.py`` declaring its notation, display,
stages, perfect player, position sets, agent defaults and conformance reference), with its
training recipes beside it (``games/<name>.toml``; ``zeroplay pg``'s ``games/<name>.pg.toml``);
the modules are listed in ``games/registry.py``. ``games/testing.py`` is the conformance kit
every game passes.

The game modules (and numba) load on first use of ``GAMES``, ``get_game`` or a game's name
here, so that ``zeroplay.games.registry`` can be read without them.
"""

from __future__ import annotations

import importlib
from typing import Any

from zeroplay.games.base import STATE_SIZE, AgentDefaults, Game, IllegalMoveError, Rules, Symmetry
from zeroplay.games.registry import GAME_MODULES

_LOADED: dict[str, Game] = {}


def _games() -> dict[str, Game]:
    if not _LOADED:
        for name in GAME_MODULES:
            _LOADED[name] = importlib.import_module(f"zeroplay.games.{name}").GAME
    return _LOADED


def get_game(name: str) -> Game:
    """The game called ``name``; ``ValueError`` listing the known games otherwise."""
    try:
        return _games()[name]
    except KeyError:
        known = ", ".join(sorted(_games()))
        raise ValueError(f"unknown game {name!r} (known: {known})") from None


def __getattr__(name: str) -> Any:
    if name == "GAMES":
        return _games()
    if name in ("CONNECT4", "TICTACTOE"):  # shorthands for the two built-in games
        return get_game(name.lower())
    raise AttributeError(f"module 'zeroplay.games' has no attribute {name!r}")


__all__ = ["CONNECT4", "GAMES", "STATE_SIZE", "TICTACTOE", "AgentDefaults", "Game",
           "IllegalMoveError", "Rules", "Symmetry", "get_game"]
