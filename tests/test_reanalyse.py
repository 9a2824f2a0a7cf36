"""Reanalysis: the new targets are a full search's (checked against exact play), they reach the
window's rows and only those, they leave with the rows they touch, and a run that reanalyses
resumes from a crash to the same folder as a run never stopped."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch
from tiny_runs import TINY, assert_same, folder_contents, start_selfplay_run

from zeroplay.games import STATE_SIZE, TICTACTOE
from zeroplay.games.base import PLY
from zeroplay.learn.config import SelfPlayConfig
from zeroplay.learn.reanalyse import search_targets
from zeroplay.learn.replay import Reanalysis, ReplayBuffer, held_out_rows, read_samples
from zeroplay.learn.run import Run
from zeroplay.learn.samples import Samples
from zeroplay.play.perfect import Solver
from zeroplay.search.evaluators import UniformEvaluator

# A window that keeps every iteration, so that iteration 3 trains on rows iteration 2 gave
# new targets.
REANALYSED = replace(TINY, training=replace(TINY.training, reanalyse_positions=12,
                                            window_min_positions=1000))


def random_states(count: int, rng: np.random.Generator, min_ply: int) -> np.ndarray:
    """``count`` positions of tic-tac-toe after random play, none finished."""
    states = []
    while len(states) < count:
        state = TICTACTOE.initial_state()
        for _ in range(int(rng.integers(min_ply, 8))):
            state = TICTACTOE.apply(state, int(rng.choice(TICTACTOE.legal_actions(state))))
            if TICTACTOE.is_terminal(state):
                break
        if not TICTACTOE.is_terminal(state):
            states.append(state)
    return np.stack(states)


def test_the_new_targets_are_the_exact_results_where_the_search_proves_them():
    """From positions of four or more stones, 2,000 simulations prove every root: the new
    search value is the solver's value and the policy target lies on moves that keep it."""
    states = random_states(30, np.random.default_rng(3), min_ply=4)
    cfg = SelfPlayConfig(games_per_iteration=8, simulations=2000, proven_targets=True)
    policy, value = search_targets(TICTACTOE, UniformEvaluator(), cfg, states, seed=5)
    solver = Solver(TICTACTOE)
    assert policy.shape == (30, TICTACTOE.num_actions) and value.shape == (30,)
    for state, target, root_value in zip(states, policy, value, strict=True):
        exact = solver.value(state)
        assert root_value == exact
        keeping = [a for a in TICTACTOE.legal_actions(state)
                   if -solver.value(TICTACTOE.apply(state, int(a))) == exact]
        assert set(np.flatnonzero(target > 0)) <= set(keeping)
        assert target.sum() == pytest.approx(1.0)


def samples_of(iteration: int, rows: int) -> Samples:
    """``rows`` samples of one game with recorded states, marked by their iteration."""
    samples = Samples.empty(TICTACTOE)
    state = np.zeros((rows, STATE_SIZE), dtype=np.int64)
    state[:, PLY] = np.arange(rows) % 9
    return Samples(planes=np.zeros((rows, *samples.planes.shape[1:]), dtype=np.float32),
                   legal=np.ones((rows, 9), dtype=np.bool_), ply=np.arange(rows, dtype=np.int16),
                   policy=np.full((rows, 9), 1 / 9, dtype=np.float32),
                   value=np.full(rows, iteration, dtype=np.float32),
                   search_value=np.zeros(rows, dtype=np.float32),
                   game=np.zeros(rows, dtype=np.int32), state=state,
                   end_ply=np.full(rows, -1, dtype=np.int16))


def test_new_targets_reach_the_drawn_rows_and_leave_with_them(tmp_path):
    buffer = ReplayBuffer(min_positions=1000, max_iterations=2)  # the last two iterations
    buffer.add(1, samples_of(1, 10))
    buffer.add(2, samples_of(2, 10))
    buffer.save(tmp_path)  # as a run commits each iteration's samples before reanalysing
    source, rows, states = buffer.draw_for_reanalysis(6, np.random.default_rng(0))
    assert len(set(zip(source.tolist(), rows.tolist(), strict=True))) == 6  # distinct rows
    assert set(source.tolist()) <= {1, 2}
    assert np.array_equal(states[:, PLY], rows % 9)  # each row's own state
    buffer.reanalysed(3, Reanalysis(source=source, rows=rows,
                                    policy=np.eye(9, dtype=np.float32)[np.arange(6)],
                                    search_value=np.linspace(-1, 1, 6).astype(np.float32)))
    training = buffer.training
    for i, (iteration, row) in enumerate(zip(source, rows, strict=True)):
        at = (iteration - 1) * 10 + row  # both parts whole, oldest first
        assert np.array_equal(training.policy[at], np.eye(9)[i])
        assert training.search_value[at] == pytest.approx(np.linspace(-1, 1, 6)[i])
    untouched = np.setdiff1d(np.arange(20), (source - 1) * 10 + rows)
    assert np.all(training.policy[untouched] == np.float32(1 / 9))
    assert np.all(training.search_value[untouched] == 0)
    # A resumed buffer applies the committed reanalysis to the files as played.
    buffer.save(tmp_path)
    assert np.all(read_samples(ReplayBuffer.path(tmp_path, 1)).search_value == 0)
    resumed = ReplayBuffer(min_positions=1000, max_iterations=2)
    resumed.load(tmp_path, buffer.state())
    assert np.array_equal(resumed.training.policy, training.policy)
    assert np.array_equal(resumed.training.search_value, training.search_value)
    # Once the rows it touched are gone, the reanalysis and its file go too.
    buffer.add(3, samples_of(3, 10))
    buffer.add(4, samples_of(4, 10))
    assert buffer.iterations == [3, 4] and buffer.reanalyses == []
    buffer.save(tmp_path)
    buffer.remove_stale_files(tmp_path)
    assert not ReplayBuffer.reanalysis_path(tmp_path, 3).exists()
    assert "reanalysed" not in buffer.state()


def test_a_run_reanalyses_its_window_each_iteration_after_the_first(tmp_path):
    folder = tmp_path / "run"
    start_selfplay_run(folder, REANALYSED).run(3)
    contents = folder_contents(folder)
    assert contents["state"]["replay"]["reanalysed"] == [2, 3]
    assert [m.get("reanalysis", {}).get("positions") for m in contents["metrics"]] == [
        None, 12, 12]
    newest = contents["reanalyses"][3]
    assert set(newest.source.tolist()) <= {1, 2}  # the window before iteration 3's games
    # The resumed buffer trains on the new targets, not on those the games recorded.
    resumed = Run.open(folder, "tictactoe", None, torch.device("cpu"), quiet=True,
                       precision="float32")
    part = next(p for p in resumed.buffer.parts if p.iteration == int(newest.source[0]))
    mine = newest.source == part.iteration
    assert np.array_equal(part.train.policy[newest.rows[mine]], newest.policy[mine])
    played = contents["rows"][part.iteration]
    played = played.select(~held_out_rows(played, REANALYSED.training.held_out_every))
    assert not np.array_equal(part.train.policy, played.policy)
    assert np.array_equal(part.train.planes, played.planes)  # the positions stay


@pytest.fixture(scope="module")
def uninterrupted_reanalysed(tmp_path_factory) -> dict:
    folder = tmp_path_factory.mktemp("reanalysed") / "run"
    start_selfplay_run(folder, REANALYSED).run(3)
    return folder_contents(folder)


@pytest.mark.parametrize("point", ["reanalysis", "training", "saving:samples", "saving:state",
                                   "saving:cleanup"])
def test_a_reanalysing_run_crashed_in_its_last_iteration_resumes_to_the_same_folder(
        tmp_path, crash_at, point, uninterrupted_reanalysed):
    """Iteration 3 trains on targets iteration 2 reanalysed: a resumed run must read them
    from the committed reanalysis file, as the uninterrupted one held them in memory."""
    folder = tmp_path / "run"
    crash_at(point, 3, lambda: start_selfplay_run(folder, REANALYSED).run(3))
    resumed = Run.open(folder, "tictactoe", None, torch.device("cpu"), quiet=True,
                       precision="float32")
    resumed.run(3)
    assert_same(folder_contents(folder), uninterrupted_reanalysed)
