"""A second ``zeroplay play`` start loads the compiled search from numba's cache (issue 33
item 2): it compiles nothing and does not say "compiling the search engine".

The wait itself is measured by ``benchmarks/play_first_move.py``, never asserted here.
"""

from __future__ import annotations

import os
import pty
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def start_play(cache_dir: Path) -> tuple[str, str]:
    """``play`` with one human move piped in, its standard error on a pseudo-terminal (as a
    player's is: the compiling notice shows only there); numba's cache log and stderr."""
    parent, child = pty.openpty()
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_dir), "NUMBA_DEBUG_CACHE": "1",
           "PYTHONPATH": str(ROOT)}
    try:
        result = subprocess.run(
            [sys.executable, "-m", "zeroplay", "play", "--game", "tictactoe", "--sims", "8"],
            input="5\n", stdout=subprocess.PIPE, stderr=child, env=env, cwd=ROOT, text=True,
            timeout=600)
        os.close(child)
        said = b""
        while True:
            try:
                chunk = os.read(parent, 4096)
            except OSError:  # the other end is closed: all read
                break
            if not chunk:
                break
            said += chunk
    finally:
        os.close(parent)
    assert result.returncode == 0, said.decode()
    assert "engine plays" in result.stdout, result.stdout[-2000:]
    return result.stdout, said.decode()


def test_a_second_play_start_compiles_nothing(tmp_path):
    log, said = start_play(tmp_path / "numba-cache")  # a fresh cache: compiles and says so
    assert "data saved" in log
    assert "compiling the search engine" in said
    log, said = start_play(tmp_path / "numba-cache")
    cache_lines = [line for line in log.splitlines() if line.startswith("[cache]")]
    assert not [line for line in cache_lines if "saved" in line], cache_lines
    assert any("data loaded" in line and "loop.select_leaves" in line
               for line in cache_lines), cache_lines
    assert "compiling" not in said, said
