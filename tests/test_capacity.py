"""benchmarks/capacity.py: the data it refits on is the run's committed window, split as the
run splits it, and a refit learns from it."""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np
import pytest
from benchmark_script import load_benchmark
from tiny_runs import TINY, TINY_NET, start_selfplay_run

from zeroplay.games import get_game
from zeroplay.learn.replay import ReplayBuffer, held_out_rows, read_samples
from zeroplay.learn.training import held_out_losses
from zeroplay.net.network import PolicyValueNet
from zeroplay.util.errors import UserError


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("capacity") / "run"
    run = start_selfplay_run(folder)
    run.run(2)
    run.close()
    return folder


def test_the_window_is_every_committed_file_split_by_its_games(tiny_run):
    module = load_benchmark("capacity")
    every = TINY.training.held_out_every
    data, held = module.window(tiny_run, every)
    files = [read_samples(ReplayBuffer.path(tiny_run, i)) for i in (1, 2)]
    assert len(data) + len(held) == sum(len(f) for f in files)
    expected = np.concatenate([f.planes[held_out_rows(f, every)] for f in files])
    assert len(held) > 0 and np.array_equal(held.planes, expected)


def test_a_refit_learns_its_window(tiny_run):
    module = load_benchmark("capacity")
    data, _ = module.window(tiny_run, TINY.training.held_out_every)
    training = module.refit_schedule(replace(TINY.training, learning_rate=1e-2), 300)
    assert training.cosine_iterations * training.steps_per_iteration == 300
    game = get_game("tictactoe")
    shape = replace(TINY_NET, blocks=2, channels=16)
    net, _ = module.refit(game, shape, data, training, seed=0)
    assert (net.config.blocks, net.config.channels) == (2, 16)
    untrained = held_out_losses(PolicyValueNet(game, shape).eval(), data, training)
    trained = held_out_losses(net, data, training)
    assert trained["policy_loss"] < untrained["policy_loss"] - 0.15


def test_a_folder_without_a_run_and_bad_sizes_are_refused(tmp_path):
    module = load_benchmark("capacity")
    with pytest.raises(UserError):
        module.window(tmp_path, 4)
    for text in ("6by64", "6x", "6x0", "-1x8"):
        with pytest.raises(argparse.ArgumentTypeError):
            module.parse_size(text)
    assert module.parse_size("6X64") == (6, 64)
