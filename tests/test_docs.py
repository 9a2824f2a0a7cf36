"""The configuration reference, docs/CONFIG.md, is what ``zeroplay.cli.configdoc`` generates
from the configuration dataclasses: a setting added, renamed, re-ranged or given another
default without regenerating it fails here. So is docs/PG.md's table of the policy-gradient
recipes, from the recipe files."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

from zeroplay.cli import configdoc


def test_the_config_reference_is_generated_from_the_dataclasses():
    assert configdoc.DOC_PATH.is_file(), \
        "docs/CONFIG.md is missing: python -m zeroplay.cli.configdoc"
    written = configdoc.DOC_PATH.read_text()
    generated = configdoc.config_reference()
    differ = [line for line in generated.splitlines() if line not in written.splitlines()]
    assert written == generated, (
        "docs/CONFIG.md differs from the config dataclasses (python -m zeroplay.cli.configdoc "
        f"rewrites it); lines it lacks: {differ[:3]}")
    written = configdoc.PG_DOC_PATH.read_text()
    assert written == configdoc.pg_doc(written), (
        "docs/PG.md's recipe table differs from the recipe files (games/*.pg.toml, "
        "zeroplay/pg/cartpole.toml): python -m zeroplay.cli.configdoc rewrites it")


def test_the_check_fails_when_the_recipe_table_and_the_files_disagree(tmp_path: Path):
    config, pg = tmp_path / "CONFIG.md", tmp_path / "PG.md"
    shutil.copy(configdoc.DOC_PATH, config)
    text = configdoc.PG_DOC_PATH.read_text()
    command = [sys.executable, "-m", "zeroplay.cli.configdoc", "--out", str(config),
               "--pg-doc", str(pg)]
    pg.write_text(text)
    current = subprocess.run([*command, "--check"], capture_output=True, text=True)
    assert current.returncode == 0, current.stdout + current.stderr
    # A recipe's value edited in the table (not in its file): the check says so, exit 1.
    row = next(line for line in text.splitlines() if line.startswith("| `iterations` |"))
    edited = row.replace("| `iterations` | ", "| `iterations` | 1", 1)  # 9000 -> 19000
    pg.write_text(text.replace(row, edited))
    stale = subprocess.run([*command, "--check"], capture_output=True, text=True)
    assert stale.returncode == 1 and f"{pg}: out of date" in stale.stdout
    # Without --check it writes the table back from the files.
    subprocess.run(command, check=True, capture_output=True)
    assert pg.read_text() == text


def test_every_setting_has_a_meaning():
    assert configdoc.undocumented() == []


def test_the_reference_shows_the_enforced_range_and_each_games_default():
    from zeroplay.learn.config import default_config

    text = configdoc.config_reference()
    # The range check's own bounds ([gating] threshold: 0 to 1) and the games' own defaults.
    assert "| `threshold` |" in text and "a number >= 0 and <= 1" in text
    c4, ttt = default_config("connect4"), default_config("tictactoe")
    row = next(line for line in text.splitlines() if line.startswith("| `simulations` |"))
    assert row.split(" | ")[1:3] == [str(ttt.selfplay.simulations), str(c4.selfplay.simulations)]
