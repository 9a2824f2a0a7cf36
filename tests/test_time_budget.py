"""A run's time budget (``budget_minutes``, ``zeroplay selfplay --budget-minutes``): it
stops at the first commit past the budget, and its learning-rate schedule advances by the
share of the budget spent where that is further than the iterations are."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest
from tiny_runs import CPU_FLAGS, TINY, start_selfplay_run

from zeroplay.cli import main as cli
from zeroplay.learn.config import to_toml
from zeroplay.learn.training import learning_rate, schedule_iteration


def test_the_schedule_runs_on_the_further_of_iterations_and_budget():
    assert schedule_iteration(7, 180, 3600.0, 0.0) == 7.0  # no budget: the iteration
    assert schedule_iteration(7, 180, 3600.0, 120.0) == 90.0  # half the budget: half the way
    assert schedule_iteration(150, 180, 3600.0, 120.0) == 150.0  # iterations further along
    assert schedule_iteration(60, 180, 9000.0, 120.0) == 180.0  # past the budget: the end


class IterationClock:
    """A run clock on which each committed iteration takes 30 s, and 10 s have passed in
    the one under way: the run's times without the machine's noise."""

    def __init__(self, run):
        self.run = run

    def seconds(self) -> float:
        return 30.0 * self.run.iteration + 10.0


def test_a_budgeted_run_stops_at_the_first_commit_past_it_on_the_schedule_of_its_share(
        tmp_path):
    config = replace(TINY, iterations=40, budget_minutes=2.0,
                     training=replace(TINY.training, learning_rate_decay=0.9))
    run = start_selfplay_run(tmp_path / "run", config)
    run.clock = IterationClock(run)
    run.run(config.iterations)
    run.close()
    metrics = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").open()]
    # 30 s an iteration: past 120 s at the fourth commit (130 s), 36 iterations early.
    assert [m["iteration"] for m in metrics] == [1, 2, 3, 4]
    # Each iteration trains 10 s in: at 10, 40, 70 and 100 s of 120, a share of 40.
    expected = [40 * (30 * k + 10) / 120 for k in range(4)]
    assert [m["schedule_iteration"] for m in metrics] == pytest.approx(expected)
    assert [m["learning_rate"] for m in metrics] == pytest.approx(
        [learning_rate(config.training, at) for at in expected])
    assert run.out_of_time()


def test_without_a_budget_the_schedule_follows_the_iterations(tmp_path):
    run = start_selfplay_run(tmp_path / "run", replace(TINY, iterations=2))
    run.clock = IterationClock(run)
    run.run(2)
    run.close()
    metrics = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").open()]
    assert [m["iteration"] for m in metrics] == [1, 2]
    assert all("schedule_iteration" not in m for m in metrics)
    assert [m["learning_rate"] for m in metrics] == pytest.approx(
        [learning_rate(TINY.training, k) for k in (1, 2)])


def selfplay(folder, config_file, *extra: str) -> int:
    return cli.main(["selfplay", "--game", "tictactoe", "--run", str(folder), "--config",
                     str(config_file), "--quiet", *CPU_FLAGS, *extra])


def test_a_budget_on_the_command_line_is_recorded_and_a_resume_keeps_it(tmp_path, capsys):
    config_file = tmp_path / "tiny.toml"
    config_file.write_text(to_toml(replace(TINY, iterations=30)))
    folder = tmp_path / "run"
    # A budget of 0.06 s: spent by the end of the first iteration.
    assert selfplay(folder, config_file, "--budget-minutes", "0.001") == 0
    assert "budget_minutes = 0.001" in (folder / "config.toml").read_text()
    assert json.loads((folder / "state.json").read_text())["iteration"] == 1
    capsys.readouterr()
    resume = ["selfplay", "--game", "tictactoe", "--run", str(folder), "--quiet", *CPU_FLAGS]
    assert cli.main([*resume, "--budget-minutes", "5"]) != 0
    err = capsys.readouterr().err.strip()
    assert "records budget_minutes = 0.001" in err and "\n" not in err
    assert cli.main(resume) == 0  # the budget is spent: nothing to do
    assert "spent its time budget of 0.001 minutes" in capsys.readouterr().out
    assert json.loads((folder / "state.json").read_text())["iteration"] == 1


@pytest.mark.parametrize("minutes", ["-1", "nan", "1e9"])
def test_a_bad_budget_is_one_line_and_makes_no_folder(tmp_path, capsys, minutes):
    config_file = tmp_path / "tiny.toml"
    config_file.write_text(to_toml(TINY))
    assert selfplay(tmp_path / "run", config_file, "--budget-minutes", minutes) != 0
    err = capsys.readouterr().err.strip()
    assert "--budget-minutes" in err and "\n" not in err
    assert not (tmp_path / "run").exists()
