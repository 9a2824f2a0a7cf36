"""zeroplay: an AlphaZero-style self-play engine for small board games.

The Python interface (``zeroplay.api``): ``load_game``, ``load_agent``, ``analyse``,
``play_match``, ``open_run``. They load on first use, so that ``import zeroplay`` (and the
command line's ``--help``) stays quick.
"""

from __future__ import annotations

from typing import Any

__version__ = "0.1.0"

API = ("load_game", "load_agent", "analyse", "play_match", "open_run", "RunRecord")


def __getattr__(name: str) -> Any:
    if name in API:
        from zeroplay import api

        return getattr(api, name)
    raise AttributeError(f"module 'zeroplay' has no attribute {name!r}")


__all__ = [*API, "__version__"]
