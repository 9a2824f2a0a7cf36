"""The moves-left head: its targets from self-play, its loss, and what it learns."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import tiny_runs
import torch

from zeroplay.games import TICTACTOE
from zeroplay.games.base import PLY
from zeroplay.learn.config import TrainingConfig
from zeroplay.learn.replay import read_samples, write_samples
from zeroplay.learn.selfplay import play_games
from zeroplay.learn.training import make_optimizer, moves_left_loss, train
from zeroplay.net.checkpoint import load_checkpoint, save_checkpoint
from zeroplay.net.network import NetworkEvaluator, PolicyValueNet

WITH_HEAD = replace(tiny_runs.TINY_NET, moves_left_hidden=8)


def _games(samples):
    """Each game's rows (games are stored one after another, each from ply 0)."""
    return np.split(np.arange(len(samples)), np.flatnonzero(samples.ply == 0)[1:])


def test_each_sample_knows_the_ply_its_game_ended_at():
    net = PolicyValueNet(TICTACTOE, tiny_runs.TINY_NET)
    samples, stats = play_games(TICTACTOE, NetworkEvaluator(net), tiny_runs.TINY.selfplay,
                                seed=3)
    games = _games(samples)
    assert len(games) == stats.games == 8
    for rows in games:
        # Every position is searched in full, so the game ended one move after its last row,
        # and that move won or drew the game for its mover.
        assert np.all(samples.end_ply[rows] == samples.ply[rows[-1]] + 1)
        assert samples.value[rows[-1]] in (0.0, 1.0)
        assert np.array_equal(samples.moves_left[rows], np.arange(len(rows), 0, -1))
    drawn = [rows for rows in games if samples.value[rows[0]] == 0]
    assert all(samples.end_ply[rows[0]] == 9 for rows in drawn)  # a draw fills the board
    # The state recorded with each row is that position: its ply is the row's.
    assert np.array_equal(samples.state[:, PLY], samples.ply)


def test_a_resigned_game_has_no_end_ply():
    net = PolicyValueNet(TICTACTOE, tiny_runs.TINY_NET)
    # Every game may resign, below any value: each resigns at its first move.
    cfg = replace(tiny_runs.TINY.selfplay, resign_threshold=1.0, no_resign_fraction=0.0)
    samples, stats = play_games(TICTACTOE, NetworkEvaluator(net), cfg, seed=0)
    assert stats.resignations == stats.games
    assert len(samples) and np.all(samples.end_ply == -1) and np.all(samples.moves_left < 0)


def test_files_without_end_plies_read_as_unknown(tmp_path):
    net = PolicyValueNet(TICTACTOE, tiny_runs.TINY_NET)
    samples, _ = play_games(TICTACTOE, NetworkEvaluator(net), tiny_runs.TINY.selfplay, seed=0)
    write_samples(tmp_path / "new.npz", samples)
    assert np.array_equal(read_samples(tmp_path / "new.npz").end_ply, samples.end_ply)
    with np.load(tmp_path / "new.npz") as data:
        older = {name: data[name] for name in data.files if name != "end_ply"}
    np.savez(tmp_path / "old.npz", **older)
    assert np.all(read_samples(tmp_path / "old.npz").end_ply == -1)


def test_the_loss_counts_only_known_rows():
    predicted = torch.tensor([0.5, 0.2, 0.9])
    moves_left = torch.tensor([4.0, -1.0, 9.0])
    # (0.5 - 4/9)^2 and (0.9 - 1)^2 over two rows; the unknown row's error does not count.
    expected = ((0.5 - 4 / 9) ** 2 + (0.9 - 1.0) ** 2) / 2
    assert abs(float(moves_left_loss(predicted, moves_left, 9)) - expected) < 1e-6
    assert float(moves_left_loss(predicted, torch.full((3,), -1.0), 9)) == 0.0


def test_the_head_learns_how_much_of_the_game_is_left():
    torch.manual_seed(0)
    net = PolicyValueNet(TICTACTOE, WITH_HEAD)
    samples, _ = play_games(TICTACTOE, NetworkEvaluator(net), replace(
        tiny_runs.TINY.selfplay, games_per_iteration=64), seed=0)
    cfg = TrainingConfig(batch_size=64, steps_per_iteration=300, learning_rate=3e-3)
    stats = train(net, make_optimizer(net, cfg), TICTACTOE, samples, cfg, 1,
                  np.random.default_rng(0))
    with torch.no_grad():
        _, _, predicted = net.eval().with_moves_left(torch.from_numpy(samples.planes))
    plies_left = predicted.numpy() * TICTACTOE.max_game_length
    truth = samples.moves_left
    # From the empty board a game has 5-9 plies left; after six stones at most 3.
    assert plies_left[samples.ply == 0].min() > plies_left[samples.ply == 6].max()
    assert np.corrcoef(plies_left, truth)[0, 1] > 0.8
    assert stats.moves_left_loss is not None and stats.moves_left_loss < 0.05


def test_a_network_without_the_head_is_unchanged_and_the_head_survives_a_checkpoint(tmp_path):
    torch.manual_seed(1)
    plain = PolicyValueNet(TICTACTOE, tiny_runs.TINY_NET).eval()
    torch.manual_seed(1)
    headed = PolicyValueNet(TICTACTOE, WITH_HEAD).eval()
    x = torch.rand(5, TICTACTOE.num_planes, *TICTACTOE.board_shape)
    # The head is built after the others: the same seed gives the same two heads.
    with torch.no_grad():
        for a, b in zip(plain(x), headed(x), strict=True):
            assert torch.equal(a, b)
    assert plain.with_moves_left(x)[2] is None
    save_checkpoint(tmp_path / "headed.pt", headed, 1, 0)
    loaded, _ = load_checkpoint(tmp_path / "headed.pt")
    with torch.no_grad():
        assert torch.allclose(loaded.eval().with_moves_left(x)[2], headed.with_moves_left(x)[2])
    # Searches evaluate the two heads alone, as for a network without the third.
    _, values = NetworkEvaluator(headed, precision="float32").evaluate(
        TICTACTOE, x.numpy(), np.ones((5, 9), np.bool_), None)
    with torch.no_grad():
        assert np.allclose(values, headed(x)[1].numpy(), atol=1e-5)


def test_a_run_with_the_head_trains_it_and_resumes_with_it(tmp_path):
    config = replace(tiny_runs.TINY, network=WITH_HEAD)
    tiny_runs.start_selfplay_run(tmp_path / "run", config).run(2)
    records = [json.loads(line) for line in (tmp_path / "run/metrics.jsonl").open()]
    assert [r["iteration"] for r in records] == [1, 2]
    assert all(0 < r["moves_left_loss"] < 1 for r in records)
    # The saved generations carry the head; the resumed run goes on training it.
    net, _ = load_checkpoint(tmp_path / "run/gen_0002.pt")
    assert net.moves_left_head is not None
    tiny_runs.start_selfplay_run(tmp_path / "run", None).run(3)
    last = json.loads((tmp_path / "run/metrics.jsonl").read_text().splitlines()[-1])
    assert last["iteration"] == 3 and "moves_left_loss" in last
