"""``zeroplay report RUN RUN ...`` on several ``zeroplay pg`` run folders (issue 38, item 4):
the methods' learning curves on one figure per x-axis, one line per run labelled by its
method (and seed where methods repeat). Drawn from real tiny runs (tic-tac-toe: two updates
each; CartPole: a few episodes), and each figure's lines are read back against the runs'
own metrics."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from saved_figures import keep_saved_figures

from zeroplay.util.errors import UserError

plt = pytest.importorskip("matplotlib.pyplot", reason="matplotlib is the optional 'report' extra")

from zeroplay.evaluate import curves, report  # noqa: E402  (after the skip: it draws)

SETTINGS = {"network": {"blocks": 0, "channels": 8, "value_hidden": 8},
            "update": {"games_per_update": 8},
            "evaluation": {"every": 1, "random_games": 2, "perfect_games": 0},
            "pool": {"every": 2, "size": 2}}
BOARD_RUNS = {"a2c": ("a2c", 0), "ppo0": ("ppo", 0), "ppo1": ("ppo", 1)}


@pytest.fixture(scope="module")
def board_runs(tmp_path_factory) -> dict[str, Path]:
    from zeroplay.pg.run import PGRun

    base = tmp_path_factory.mktemp("pg")
    for name, (algo, seed) in BOARD_RUNS.items():
        PGRun.open(base / name, algo, "tictactoe", {**SETTINGS, "seed": seed},
                   quiet=True).run(2)
    return {name: base / name for name in BOARD_RUNS}


@pytest.fixture(scope="module")
def cartpole_runs(tmp_path_factory) -> dict[str, Path]:
    pytest.importorskip("gymnasium", reason="CartPole needs Gymnasium (zeroplay[pg])")
    from zeroplay.cli.main import main

    base = tmp_path_factory.mktemp("cartpole")
    for baseline in ("none", "value"):
        assert main(["pg", "--algo", "reinforce", "--env", "cartpole", "--episodes", "6",
                     "--baseline", baseline, "--quiet", "--run", str(base / baseline)]) == 0
    return {name: base / name for name in ("none", "value")}


@pytest.fixture
def drawn(monkeypatch):
    """The figures report_curves saves, by file name (read back after they are saved)."""
    return keep_saved_figures(monkeypatch, curves)


def lines_by_label(fig, panel: int = 0) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    ax = fig.axes[panel]
    return {line.get_label(): (np.asarray(line.get_xdata(), dtype=float),
                               np.asarray(line.get_ydata(), dtype=float))
            for line in ax.get_lines() if not line.get_label().startswith("_")}


def test_board_runs_are_drawn_side_by_side_per_method_and_seed(board_runs, drawn, tmp_path):
    written, skipped = curves.report_curves(list(board_runs.values()), tmp_path / "out")
    assert [path.name for path in written] == ["curves_tictactoe_games.png",
                                               "curves_tictactoe_time.png"]
    assert skipped == []
    labels = {"a2c": "a2c", "ppo0": "ppo, seed 0", "ppo1": "ppo, seed 1"}
    by_games = lines_by_label(drawn["curves_tictactoe_games.png"])
    by_time = lines_by_label(drawn["curves_tictactoe_time.png"])
    lost_by_games = lines_by_label(drawn["curves_tictactoe_games.png"], panel=1)
    assert len(drawn["curves_tictactoe_games.png"].axes) == 2
    assert set(by_games) == set(by_time) == set(lost_by_games) == set(labels.values())
    for name, folder in board_runs.items():
        records = report.read_metrics(folder)
        assert len(records) == 2 and all("evaluation" in r for r in records)
        games = np.cumsum([sum(r["vs_pool"][k] for k in ("wins", "draws", "losses"))
                           for r in records])
        optimal = [100 * r["evaluation"]["optimal_rate"] for r in records]
        x, y = by_games[labels[name]]
        np.testing.assert_allclose(x, games)
        assert list(x) == [8, 16]  # 8 games an update
        np.testing.assert_allclose(y, optimal)
        # tic-tac-toe's evaluations hold the exact loss probability: drawn in place of the
        # two sampled games'
        lost = [100 * r["evaluation"]["exact_vs_random"]["losses"] for r in records]
        np.testing.assert_allclose(lost_by_games[labels[name]][1], lost)
        x, y = by_time[labels[name]]
        np.testing.assert_allclose(x, [r["elapsed"] / 60 for r in records])
        np.testing.assert_allclose(y, optimal)
    for path in written:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cartpole_runs_draw_the_mean_return_against_steps_and_time(cartpole_runs, drawn,
                                                                    tmp_path):
    written, _ = curves.report_curves(list(cartpole_runs.values()), tmp_path / "out")
    assert [path.name for path in written] == ["curves_cartpole_steps.png",
                                               "curves_cartpole_time.png"]
    by_steps = lines_by_label(drawn["curves_cartpole_steps.png"])
    by_time = lines_by_label(drawn["curves_cartpole_time.png"])
    assert set(by_steps) == {"reinforce, no baseline", "reinforce", "solved (475)"}
    for name, label in (("none", "reinforce, no baseline"), ("value", "reinforce")):
        episodes = [json.loads(line) for line in
                    (cartpole_runs[name] / "metrics.jsonl").read_text().splitlines()]
        lengths = np.array([e["length"] for e in episodes], dtype=float)
        assert len(lengths) == 6
        means = np.cumsum(lengths) / np.arange(1, 7)  # under 100 episodes: all of them
        x, y = by_steps[label]
        np.testing.assert_allclose(x, np.cumsum(lengths))
        np.testing.assert_allclose(y, means)
        x, y = by_time[label]
        np.testing.assert_allclose(x, [e["elapsed"] / 60 for e in episodes])
        np.testing.assert_allclose(y, means)


def test_the_return_is_averaged_over_the_last_100_episodes(tmp_path):
    folder = tmp_path / "cp"
    folder.mkdir()
    (folder / "config.json").write_text('{"baseline": "value", "seed": 0}')
    (folder / "summary.json").write_text("{}")
    lengths = list(range(1, 151))
    (folder / "metrics.jsonl").write_text("".join(
        json.dumps({"episode": i + 1, "length": n, "elapsed": 0.1 * i}) + "\n"
        for i, n in enumerate(lengths)))
    curve = curves.cartpole_curve(curves.run_kind(folder))
    assert curve.values[99] == np.mean(lengths[:100])
    assert curve.values[149] == np.mean(lengths[50:150])


def copy_as_game(folder: Path, game: str, to: Path) -> Path:
    shutil.copytree(folder, to)
    config = to / "config.toml"
    config.write_text(config.read_text().replace('game = "tictactoe"', f'game = "{game}"'))
    return to


def test_a_mix_of_games_or_of_kinds_is_one_line(board_runs, cartpole_runs, tmp_path, capsys):
    from zeroplay.cli.main import main

    selfplay = tmp_path / "selfplay"
    selfplay.mkdir()
    (selfplay / "config.toml").write_text('game = "tictactoe"\niterations = 3\n')
    (selfplay / "metrics.jsonl").write_text('{"iteration": 1}\n')
    other_game = copy_as_game(board_runs["a2c"], "connect4", tmp_path / "c4")
    cases = [([board_runs["a2c"], other_game], "a connect4 run: give one game's runs"),
             ([board_runs["a2c"], cartpole_runs["value"]], "a cartpole run"),
             ([board_runs["a2c"], selfplay], "is a self-play run"),
             ([selfplay, selfplay], "give one run folder alone")]
    for folders, match in cases:
        with pytest.raises(UserError, match=match):
            curves.report_curves(folders, tmp_path / "out")
        assert main(["report", *map(str, folders), "--out", str(tmp_path / "out")]) == 2
        error = capsys.readouterr().err.strip()
        assert len(error.splitlines()) == 1 and match in error


def test_the_report_command_draws_several_pg_runs(board_runs, tmp_path, capsys):
    from zeroplay.cli.main import main

    out = tmp_path / "out"
    assert main(["report", str(board_runs["a2c"]), str(board_runs["ppo0"]), "--out",
                 str(out)]) == 0
    assert capsys.readouterr().out.split() == [str(out / "curves_tictactoe_games.png"),
                                               str(out / "curves_tictactoe_time.png")]
