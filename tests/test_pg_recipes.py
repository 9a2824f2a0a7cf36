"""Each game's policy-gradient recipes are data: one TOML file a game (``games/<name>.pg.toml``,
CartPole's ``zeroplay/pg/cartpole.toml``), a table per method, read and checked through the run
configurations' loader. Moving them out of code changed no run's values: every (method, game)
pair is compared here against the dict that held them before, with the changes made since
(``TICTACTOE_CHANGES``) on top."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from zeroplay.games import GAME_MODULES, get_game
from zeroplay.pg.config import (
    ALGORITHMS,
    PGConfig,
    PGConfigError,
    apply_settings,
    default_config,
    read_recipes,
    recipe_config,
)

# A frozen copy of zeroplay/pg/config.py's ALGORITHM_DEFAULTS before the recipes became files:
# what every board game got, whatever the game.
OLD_ALGORITHM_DEFAULTS = {
    "reinforce": {"iterations": 9000, "update": {"games_per_update": 32},
                  "evaluation": {"every": 100}},
    "a2c": {"iterations": 5000, "update": {"learning_rate": 1e-2}, "evaluation": {"every": 50}},
    "a3c": {"iterations": 5000, "update": {"learning_rate": 1e-2}, "evaluation": {"every": 50}},
    "ppo": {"iterations": 600},
    "trpo": {"iterations": 400},
    "alphago": {"update": {"games_per_update": 32}},
}


# What tic-tac-toe's recipes changed since, each for the bar of issue 38 (docs/PG.md).
TICTACTOE_CHANGES = {
    "trpo": {"iterations": 1200, "pool": {"random_opening": 6, "random_moves": 0.25},
             "evaluation": {"random_games": 1000}},
    "a2c": {"iterations": 5500, "update": {"games_per_update": 64, "gae_lambda": 1.0},
            "pool": {"random_opening": 6, "random_moves": 0.25},
            "evaluation": {"random_games": 1000}},
    "a3c": {"iterations": 10000, "update": {"gae_lambda": 1.0}, "a3c": {"games_per_gradient": 64},
            "pool": {"random_opening": 6, "random_moves": 0.25},
            "evaluation": {"random_games": 1000}},
    "reinforce": {"iterations": 8000, "update": {"games_per_update": 128, "learning_rate": 1e-2},
                  "pool": {"random_opening": 6, "random_moves": 0.25},
                  "evaluation": {"every": 50, "random_games": 1000}},
    "ppo": {"iterations": 2800, "pool": {"random_opening": 6, "random_moves": 0.25},
            "evaluation": {"random_games": 1000}},
}


def old_default_config(algo: str, game: str) -> PGConfig:
    return apply_settings(PGConfig(algo=algo, game=game), OLD_ALGORITHM_DEFAULTS[algo], "old")


def expected_config(algo: str, game: str) -> PGConfig:
    changes = TICTACTOE_CHANGES.get(algo, {}) if game == "tictactoe" else {}
    return apply_settings(old_default_config(algo, game), changes, "changes")


@pytest.mark.parametrize("game", GAME_MODULES)
@pytest.mark.parametrize("algo", ALGORITHMS)
def test_every_method_on_every_game_keeps_its_values(algo: str, game: str) -> None:
    assert default_config(algo, game) == expected_config(algo, game)


def copy_of_recipes(game: str, tmp_path: Path) -> tuple[Path, str]:
    path = get_game(game).pg_recipes
    assert path is not None and path.is_file(), f"{game} ships no policy-gradient recipes"
    return tmp_path / path.name, path.read_text()


def test_a_changed_value_in_a_file_is_a_changed_config(tmp_path: Path) -> None:
    # The comparison above reads the files: a value edited in one shows there.
    copy, text = copy_of_recipes("tictactoe", tmp_path)
    assert "iterations = 2800" in text
    copy.write_text(text.replace("iterations = 2800", "iterations = 2801"))
    changed = recipe_config("ppo", "tictactoe", read_recipes(copy), str(copy))
    assert changed != expected_config("ppo", "tictactoe")
    assert changed == replace(expected_config("ppo", "tictactoe"), iterations=2801)


@pytest.mark.parametrize("table, match", [
    ('[a2c.update]\nlearning_rate = "fast"\n', r"\[a2c\].*update\.learning_rate: expected float"),
    ("[ppo]\niterations = 0\n", r"\[ppo\].*iterations = 0"),
    ("[ppo]\nepochz = 3\n", r"\[ppo\].*unknown setting 'epochz'"),
    ("[ppo2]\niterations = 3\n", r"unknown method \[ppo2\]"),
    ("[ppo]\niterations = \n", "not valid TOML"),
])
def test_a_bad_value_in_a_file_is_one_line_naming_file_and_key(tmp_path: Path, table: str,
                                                               match: str) -> None:
    path = tmp_path / "bad.pg.toml"
    path.write_text(table)
    with pytest.raises(PGConfigError, match=match) as raised:
        for algo in ALGORITHMS:
            recipe_config(algo, "tictactoe", read_recipes(path), str(path))
    message = str(raised.value)
    assert message.startswith(str(path)) and "\n" not in message


def test_a_game_without_a_file_gets_the_dataclass_defaults(tmp_path: Path) -> None:
    for algo in ALGORITHMS:
        assert recipe_config(algo, "tictactoe", read_recipes(tmp_path / "none.pg.toml"),
                             "none") == PGConfig(algo=algo, game="tictactoe")


def test_cartpole_keeps_its_values() -> None:
    from zeroplay.pg.cartpole import CartPoleConfig, cartpole_config

    # CartPoleConfig's values before its recipe became zeroplay/pg/cartpole.toml, but for
    # the budget: 5,000 episodes since every method has to reach "solved" (issue 38).
    old = CartPoleConfig(episodes=5000, seed=0, hidden=64, learning_rate=1e-2,
                         value_learning_rate=1e-2, gamma=0.99, entropy_beta=0.0,
                         baseline="value", max_steps=500, stop_at_target=False)
    assert cartpole_config({}) == old
    assert cartpole_config({"learning_rate": 0.005}) == replace(old, learning_rate=0.005)
