"""A user's own ``games.py``, ``games/`` or ``checkpoints/`` in the working directory must not
shadow zeroplay's: the package's games and networks live under the ``zeroplay`` name."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHADOW = "raise SystemExit('the user\\'s own {} was imported')\n"


def shadowing_folder(tmp_path: Path, kind: str) -> Path:
    """A working directory with the user's own ``games`` (a module or a package) and
    ``checkpoints`` package, each of which stops the process when imported."""
    work = tmp_path / kind
    work.mkdir()
    if kind == "module":
        (work / "games.py").write_text(SHADOW.format("games.py"))
    else:
        (work / "games").mkdir()
        (work / "games" / "__init__.py").write_text(SHADOW.format("games/"))
    (work / "checkpoints").mkdir()
    (work / "checkpoints" / "__init__.py").write_text(SHADOW.format("checkpoints/"))
    return work


@pytest.mark.parametrize("kind", ["module", "package"])
def test_play_starts_beside_a_users_games_and_checkpoints(tmp_path, kind):
    work = shadowing_folder(tmp_path, kind)
    result = subprocess.run(
        [sys.executable, "-m", "zeroplay", "play", "--human", "--game", "tictactoe",
         "--sims", "0"], cwd=work, input="quit\n", capture_output=True, text=True,
        timeout=300)
    assert result.returncode == 0, result.stderr
    assert "the engine is tictactoe.pt" in result.stdout


@pytest.mark.parametrize("kind", ["module", "package"])
def test_the_python_api_loads_games_beside_a_users_games(tmp_path, kind):
    work = shadowing_folder(tmp_path, kind)
    result = subprocess.run(
        [sys.executable, "-c", "import zeroplay; print(zeroplay.load_game('connect4').name)"],
        cwd=work, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["connect4"]
