"""The trained networks zeroplay ships, one ``<game>.pt`` each, installed as package data so
that a wheel install finds them from any directory."""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def shipped_checkpoint(game_name: str) -> Path | None:
    """The shipped network for ``game_name``, or None when this install has none."""
    path = resources.files(__name__) / f"{game_name}.pt"
    return Path(str(path)) if path.is_file() else None
