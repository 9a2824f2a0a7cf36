"""The configuration reference, docs/CONFIG.md, is what ``zeroplay.cli.configdoc`` generates
from the configuration dataclasses: a setting added, renamed, re-ranged or given another
default without regenerating it fails here."""

from __future__ import annotations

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
