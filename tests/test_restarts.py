"""Game restarts (``selfplay.restart_fraction``): games that begin from positions the network
misjudged, drawn by the learner when it orders an iteration's games."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from tiny_runs import TINY, selfplay_command, start_selfplay_run

from zeroplay.games import STATE_SIZE, TICTACTOE
from zeroplay.learn.config import GatingConfig, TrainingConfig
from zeroplay.learn.replay import held_out_rows, read_samples
from zeroplay.learn.restarts import misjudged_states, value_errors
from zeroplay.learn.samples import Samples
from zeroplay.learn.selfplay import play_games
from zeroplay.search.evaluators import UniformEvaluator

NO_MIX = TrainingConfig(value_target_search_weight=0.0)


class FirstCellValue(torch.nn.Module):
    """A stand-in network whose value is the first cell of the first plane: a test sets
    each position's prediction there."""

    def __init__(self):
        super().__init__()
        self.unused = torch.nn.Parameter(torch.zeros(1))

    def forward(self, planes: torch.Tensor):
        return torch.zeros(len(planes), 9), planes[:, 0, 0, 0]


def samples_with(predicted: list[float], targets: list[float], plies: list[int]) -> Samples:
    """One row a position: the stand-in's prediction, the value target, the state's ply (a
    distinct state each, unless two plies and predictions repeat)."""
    n = len(predicted)
    planes = np.zeros((n, 2, 3, 3), np.float32)
    planes[:, 0, 0, 0] = predicted
    state = np.zeros((n, STATE_SIZE), np.int64)
    state[:, 2] = plies
    state[:, 0] = np.round(np.array(predicted) * 100)
    return Samples(planes=planes, legal=np.ones((n, 9), np.bool_), ply=np.array(plies, np.int16),
                   policy=np.full((n, 9), 1 / 9, np.float32),
                   value=np.array(targets, np.float32), search_value=np.zeros(n, np.float32),
                   game=np.zeros(n, np.int32), state=state,
                   end_ply=np.full(n, -1, np.int16))


def test_value_errors_are_the_squared_errors_against_the_training_target():
    samples = samples_with([0.5, -1.0, 0.0], [1.0, 1.0, 0.0], [1, 2, 3])
    samples.search_value[:] = [0.0, -1.0, 1.0]
    assert np.allclose(value_errors(FirstCellValue(), samples, NO_MIX), [0.25, 4.0, 0.0])
    # Half the search value in the target, as the recipe mixes it.
    mixed = TrainingConfig(value_target_search_weight=0.5)
    assert np.allclose(value_errors(FirstCellValue(), samples, mixed), [0.0, 1.0, 0.25])


def test_states_are_drawn_in_proportion_to_their_squared_error():
    # Errors 1, 4 and 0: over many single draws, 1 : 4 and (almost) never the third.
    samples = samples_with([0.0, -1.0, 0.3], [1.0, 1.0, 0.3], [1, 2, 3])
    rng = np.random.default_rng(0)
    drawn = [int(misjudged_states(FirstCellValue(), samples, NO_MIX, 1, rng)[0, 2])
             for _ in range(2000)]
    counts = np.bincount(drawn, minlength=4)[1:]
    assert counts[2] == 0
    assert 300 < counts[0] < 500 and 1500 < counts[1] < 1700, counts  # expected 400, 1600


def test_each_state_is_drawn_once_and_unrecorded_ones_never():
    # Rows 0 and 1 are the same state; row 3 has no recorded state (ply -1, older files).
    samples = samples_with([0.0, 0.0, 0.5, -0.9], [1.0, 1.0, 1.0, 1.0], [4, 4, 5, 6])
    samples.state[3, 2] = -1
    states = misjudged_states(FirstCellValue(), samples, NO_MIX, 10, np.random.default_rng(1))
    assert sorted(states[:, 2].tolist()) == [4, 5]


def test_games_begin_from_the_given_states_and_the_rest_from_the_opening():
    cfg = replace(TINY.selfplay, games_per_iteration=6, random_opening_moves=0)
    first, _ = play_games(TICTACTOE, UniformEvaluator(), cfg, seed=3)
    starts = first.state[first.ply >= 2][:2]
    samples, stats = play_games(TICTACTOE, UniformEvaluator(), cfg, seed=3, starts=starts)
    assert stats.restarts == 2
    for game in range(6):
        opening = samples.state[samples.game == game][0]
        expected = starts[game] if game < 2 else np.zeros(STATE_SIZE, np.int64)
        assert np.array_equal(opening, expected), game


RESTARTED = replace(TINY, selfplay=replace(TINY.selfplay, restart_fraction=0.5))


def test_a_runs_restarts_come_from_the_previous_iterations_trained_positions(tmp_path):
    folder = tmp_path / "run"
    start_selfplay_run(folder, RESTARTED).run(3)
    metrics = [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]
    assert [m["selfplay"]["restarts"] for m in metrics] == [0, 4, 4]
    every = RESTARTED.training.held_out_every
    for iteration in (2, 3):
        before = read_samples(folder / "samples" / f"{iteration - 1:04d}.npz")
        trained = {tuple(s) for s in before.state[~held_out_rows(before, every)]}
        samples = read_samples(folder / "samples" / f"{iteration:04d}.npz")
        openings = [tuple(samples.state[samples.game == g][0]) for g in range(4)]
        assert all(state in trained for state in openings), iteration
        assert len(set(openings)) == 4  # distinct states


WORKERS_RUN = replace(RESTARTED, iterations=3,
                      selfplay=replace(RESTARTED.selfplay, games_per_iteration=12),
                      training=TrainingConfig(batch_size=32, steps_per_iteration=20,
                                              window_min_positions=100_000),
                      gating=GatingConfig(games=0, always_promote=True))


def _selfplay(folder: Path, iterations: int) -> None:
    selfplay_command(folder, WORKERS_RUN, ["--workers", "1", "--iterations", str(iterations)])


def test_an_actors_restarts_are_the_same_when_the_run_is_resumed(tmp_path):
    # An actor plays iteration k's games with the network after k - 2, ordered while the
    # learner trains k - 1: a run resumed at k orders them again, and must draw them from
    # iteration k - 2's positions, as the uninterrupted run did, not from the newest.
    straight, resumed = tmp_path / "straight" / "run", tmp_path / "resumed" / "run"
    for folder in (straight, resumed):
        folder.parent.mkdir()
    _selfplay(straight, 3)
    _selfplay(resumed, 2)
    _selfplay(resumed, 3)
    for iteration in (2, 3):
        a, b = (read_samples(f / "samples" / f"{iteration:04d}.npz") for f in (straight, resumed))
        for name in Samples.field_names():
            assert np.array_equal(getattr(a, name), getattr(b, name)), (iteration, name)
    restarts = [json.loads(line)["selfplay"]["restarts"]
                for line in (straight / "metrics.jsonl").read_text().splitlines()]
    assert restarts == [0, 0, 6]  # iteration 2's games were ordered before iteration 1's came
