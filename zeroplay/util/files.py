"""Files written whole and durably: a temporary name, fsync, rename, fsync of the folder,
so a reader (or a run resumed after a crash) never sees half a file."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO


def fsync_directory(folder: Path) -> None:
    """Make the renames in ``folder`` durable: without it a power cut can undo a rename
    that the commit order relies on."""
    handle = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(handle)
    finally:
        os.close(handle)


def atomic_write_bytes(path: Path, write: Callable[[BinaryIO], Any]) -> None:
    """Write via a temporary file in the same folder and rename, so readers never see half;
    the file and then the rename are synced to disk."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "wb") as handle:
        write(handle)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)
    fsync_directory(path.parent)


def write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, lambda handle: handle.write(text.encode()))


def copy_file(source: Path, destination: Path) -> None:
    """``destination`` made a copy of ``source`` (atomically), unless it already is one."""
    data = Path(source).read_bytes()
    destination = Path(destination)
    if destination.exists() and destination.stat().st_size == len(data) \
            and destination.read_bytes() == data:
        return
    atomic_write_bytes(destination, lambda handle: handle.write(data))
