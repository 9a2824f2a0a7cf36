"""Configuration values are range-checked when read, before any work, in one line each."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import fields, replace

import numpy as np
import pytest

from zeroplay.cli import main as cli
from zeroplay.learn.config import SECTIONS, RunConfig, default_config, validate

# One out-of-range value for every numeric setting (the test below checks the table is
# complete). Written independently of the declared ranges in the dataclasses.
BAD_VALUES = {
    ("", "iterations"): 0,
    ("", "seed"): -1,
    ("", "budget_minutes"): -1.0,
    ("network", "blocks"): -1,
    ("network", "channels"): 0,
    ("network", "value_hidden"): 100_000,
    ("network", "moves_left_hidden"): -1,
    ("selfplay", "games_per_iteration"): 0,
    ("selfplay", "parallel_games"): -1,
    ("selfplay", "simulations"): -4,
    ("selfplay", "c_puct"): 0.0,
    ("selfplay", "fpu_reduction"): -0.5,
    ("selfplay", "dirichlet_epsilon"): 1.5,
    ("selfplay", "temperature_moves"): -1,
    ("selfplay", "random_move_fraction"): 1.0,
    ("selfplay", "cache_entries"): -1,
    ("selfplay", "resign_threshold"): -2.0,
    ("selfplay", "no_resign_fraction"): 1.01,
    ("selfplay", "max_considered_actions"): 0,
    ("selfplay", "gumbel_scale"): -0.5,
    ("selfplay", "forced_playouts"): -1,
    ("selfplay", "restart_fraction"): 1.5,
    ("training", "batch_size"): 0,
    ("training", "steps_per_iteration"): 0,
    ("training", "learning_rate"): 0.0,
    ("training", "learning_rate_decay"): 1.5,
    ("training", "min_learning_rate"): -1e-4,
    ("training", "weight_decay"): 1.0,
    ("training", "window_generations"): -1,
    ("training", "window_min_positions"): 0,
    ("training", "window_exponent"): 0.0,
    ("training", "window_scale"): 0.0,
    ("training", "held_out_every"): -1,
    ("training", "cosine_iterations"): -1,
    ("selfplay", "full_search_fraction"): 0.0,
    ("selfplay", "cheap_simulations"): 0,
    ("training", "value_target_search_weight"): "nan",
    ("training", "weight_average"): 1.0,  # a decay of 1 would never move
    ("training", "reanalyse_positions"): -1,
    ("training", "moves_left_weight"): 101.0,
    ("gating", "games"): -1,
    ("gating", "simulations"): 0,
    ("gating", "threshold"): 1.2,
    ("gating", "opening_moves"): 9,  # tic-tac-toe has 9 moves in all
    ("selfplay", "random_opening_moves"): 9,
    ("evaluation", "games"): -1,
    ("evaluation", "simulations"): 0,
    ("evaluation", "every"): 0,
    ("evaluation", "ground_truth_every"): -1,
    ("evaluation", "ground_truth_positions"): -5,
}


def numeric_keys() -> set[tuple[str, str]]:
    keys = {("", f.name) for f in fields(RunConfig)
            if f.type in ("int", "float")}
    for section, cls in SECTIONS.items():
        keys |= {(section, f.name) for f in fields(cls) if f.type in ("int", "float")}
    return keys


def test_the_table_covers_every_numeric_setting():
    assert set(BAD_VALUES) == numeric_keys()


def toml_value(value) -> str:
    return value if value == "nan" else repr(value)


@pytest.mark.parametrize(("key", "value"), list(BAD_VALUES.items()),
                         ids=[f"{s or 'top'}.{k}" for s, k in BAD_VALUES])
def test_out_of_range_setting_is_one_line_and_makes_no_folder(tmp_path, capsys, key, value):
    section, name = key
    header = f"[{section}]\n" if section else ""
    config = tmp_path / "bad.toml"
    config.write_text(f"{header}{name} = {toml_value(value)}\n")
    run = tmp_path / "run"
    status = cli.main(["selfplay", "--game", "tictactoe", "--run", str(run), "--config",
                       str(config), "--iterations", "1", "--quiet"])
    err = capsys.readouterr().err
    assert status == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert f"{name} = " in err and "expected" in err
    assert not run.exists()


def test_a_resumed_run_with_an_edited_bad_config_says_so(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.toml").write_text('game = "tictactoe"\n[selfplay]\nsimulations = -4\n')
    status = cli.main(["selfplay", "--game", "tictactoe", "--run", str(run), "--quiet"])
    err = capsys.readouterr().err
    assert status == 2 and "[selfplay] simulations = -4" in err
    assert sorted(p.name for p in run.iterdir()) == ["config.toml"]  # nothing else written


def test_defaults_and_edge_values_are_accepted():
    for game in ("tictactoe", "connect4"):
        validate(default_config(game))
    edges = default_config("tictactoe")
    edges = replace(edges, selfplay=replace(edges.selfplay, dirichlet_epsilon=1.0,
                                            random_move_fraction=0.0, resign_threshold=-1.0),
                    training=replace(edges.training, learning_rate_decay=1.0,
                                     value_target_search_weight=1.0))
    validate(edges)


def test_a_search_too_large_for_memory_is_refused_up_front(tmp_path, capsys):
    config = tmp_path / "huge.toml"
    config.write_text("[selfplay]\nsimulations = 1000000000\n")
    status = cli.main(["selfplay", "--game", "tictactoe", "--run", str(tmp_path / "run"),
                       "--config", str(config), "--quiet"])
    err = capsys.readouterr().err
    assert status == 2 and "GiB" in err and "at most" in err
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("args", [
    ("analyze", "--game", "connect4", "--agent", "mcts:100000000"),
    ("play", "--human", "--game", "connect4", "--sims", "99999999999"),  # the shipped network
    ("arena", "mcts:100000000", "random", "--game", "connect4", "--games", "2"),
])
def test_huge_simulation_counts_are_one_line_errors(args):
    result = subprocess.run([sys.executable, "-m", "zeroplay.cli.main", *args], input="4\n",
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr
    assert "at most" in result.stderr


def test_no_gating_games_needs_always_promote():
    from zeroplay.learn.config import ConfigError, from_toml

    with pytest.raises(ConfigError, match="always_promote"):
        from_toml("[gating]\ngames = 0\nalways_promote = false\n", "connect4")
    assert from_toml("[gating]\ngames = 0\nalways_promote = true\n", "connect4").gating.games == 0
    with pytest.raises(ConfigError, match="cheap_simulations"):
        from_toml("[selfplay]\nfull_search_fraction = 0.25\ncheap_simulations = 500\n",
                  "connect4")


def test_holding_out_every_game_is_refused(tmp_path, capsys):
    # held_out_every = 1 holds out every game: nothing is left to train on (NaN losses).
    config = tmp_path / "all_held_out.toml"
    config.write_text("[training]\nheld_out_every = 1\n")
    run = tmp_path / "run"
    status = cli.main(["selfplay", "--game", "tictactoe", "--run", str(run), "--config",
                       str(config), "--iterations", "1", "--quiet"])
    err = capsys.readouterr().err
    assert status == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "[training] held_out_every = 1" in err and "0" in err and ">= 2" in err
    assert not run.exists()


class GameRows:
    """The one field of ``Samples`` that ``held_out_rows`` reads: each row's game index."""

    def __init__(self, game: np.ndarray):
        self.game = game

    def __len__(self) -> int:
        return len(self.game)


@pytest.mark.parametrize("every", [0, 2, 20])
def test_held_out_every_at_its_edges_trains_and_holds_out(every):
    from zeroplay.learn.config import from_toml
    from zeroplay.learn.replay import held_out_rows

    assert from_toml(f"[training]\nheld_out_every = {every}\n",
                     "tictactoe").training.held_out_every == every
    held = held_out_rows(GameRows(np.repeat(np.arange(max(2, every)), 3)), every)
    assert (~held).any()  # something to train on
    assert held.any() == (every > 0)  # and a held-out game unless off
