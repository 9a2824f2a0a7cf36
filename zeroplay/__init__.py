"""zeroplay: an AlphaZero-style self-play engine for small board games.

The Python interface (``zeroplay.api``): ``load_game``, ``load_agent``, ``analyse`` (or
``analyze``), ``play_match``, ``open_run``. They load on first use, so that ``import
zeroplay`` (and the command line's ``--help``) stays quick.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

# The repository keeps games/ and checkpoints/ beside this package; an install maps them
# under it (pyproject's package-dir). Run from a checkout, find them there, so both
# layouts import the same names (zeroplay.games, zeroplay.checkpoints).
_CHECKOUT = Path(__file__).resolve().parent.parent
if (not (Path(__file__).parent / "games").is_dir()
        and (_CHECKOUT / "games" / "registry.py").is_file()):
    __path__.append(str(_CHECKOUT))

__version__ = "0.1.0"

API = ("load_game", "load_agent", "analyse", "analyze", "play_match", "open_run", "RunRecord")


def __getattr__(name: str) -> Any:
    if name in API:
        from zeroplay import api

        return getattr(api, name)
    raise AttributeError(f"module 'zeroplay' has no attribute {name!r}")


__all__ = [*API, "__version__"]
