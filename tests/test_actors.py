"""Self-play actors and the learner: the protocol in-process (an actor loop in a thread on a
real pipe), merging batches into one iteration, and whole runs with local actor processes and
with Ray actors in which one actor dies as under kill -9 in the middle of a batch."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from multiprocessing import Pipe
from pathlib import Path

import numpy as np
import pytest
import torch

from games import TICTACTOE
from zeroplay import actors as actors_module
from zeroplay.actors import ActorError, Delivery, _actor_process, _Collector, merge_deliveries
from zeroplay.checkpoint import save_checkpoint
from zeroplay.network import NetworkConfig, PolicyValueNet
from zeroplay.replay import held_out_rows, read_samples
from zeroplay.runconfig import (
    EvaluationConfig,
    GatingConfig,
    RunConfig,
    SelfPlayConfig,
    TrainingConfig,
    to_toml,
)
from zeroplay.selfplay import Samples, SelfPlayStats

SMALL_NET = NetworkConfig(blocks=1, channels=8, value_hidden=8)
SELFPLAY = SelfPlayConfig(games_per_iteration=8, simulations=16)
RUN = RunConfig(
    game="tictactoe", iterations=8, network=SMALL_NET,
    selfplay=SelfPlayConfig(games_per_iteration=12, simulations=16),
    training=TrainingConfig(batch_size=32, steps_per_iteration=40,
                            window_min_positions=100_000),
    gating=GatingConfig(games=0, always_promote=True),
    evaluation=EvaluationConfig(ground_truth_every=0),
)


def checkpoint(path: Path, seed: int) -> Path:
    torch.manual_seed(seed)
    save_checkpoint(path, PolicyValueNet(TICTACTOE, SMALL_NET), seed, 0)
    return path


def assert_whole_games(samples: Samples) -> int:
    """Every game's positions run from ply 0 without a gap (every move is recorded here),
    and its value targets alternate in sign: the outcome seen from each side. Returns the
    number of games."""
    games = np.unique(samples.game)
    for game in games:
        rows = samples.game == game
        plies = np.sort(samples.ply[rows])
        assert plies.tolist() == list(range(len(plies))), f"game {game}: plies {plies}"
        values = samples.value[rows][np.argsort(samples.ply[rows])]
        assert np.all(values[::2] == values[0]) and np.all(values[1::2] == -values[0])
    return len(games)


# ---- the protocol, in this process -------------------------------------------------------


def test_an_actor_delivers_whole_batches_from_the_network_it_was_last_sent(tmp_path):
    first, second = checkpoint(tmp_path / "a.pt", 1), checkpoint(tmp_path / "b.pt", 2)
    ours, theirs = Pipe(duplex=True)
    actor = threading.Thread(target=_actor_process, args=(
        theirs, 0, 0, 7, "tictactoe", SELFPLAY, 6, "cpu", "float32", torch.get_num_threads()))
    ours.send(("network", 1, str(first)))
    actor.start()
    kind, generation, samples, stats = ours.recv()
    assert (kind, generation, stats.games) == ("games", 1, 6)
    assert assert_whole_games(samples) == 6
    ours.send(("network", 2, str(second)))
    generations = [ours.recv()[1] for _ in range(3)]
    # The batch in progress when the new network came ends with the old one; every later
    # batch plays the new.
    assert generations[-1] == 2 and generations == sorted(generations)
    ours.send(("stop",))
    while ours.poll(5):  # a batch finished before it read "stop"
        ours.recv()
    actor.join(timeout=30)
    assert not actor.is_alive()


def test_an_actor_that_cannot_start_says_why_in_one_message():
    ours, theirs = Pipe(duplex=True)
    _actor_process(theirs, 3, 0, 7, "tictactoe", SELFPLAY, 6, "no-such-device", "float32", 1)
    kind, message = ours.recv()
    assert kind == "error" and message.startswith("actor 3 cannot start")


def _delivery(actor: int, games: int, generation: int = 0) -> Delivery:
    per_game = 3
    n = games * per_game
    samples = Samples(np.zeros((n, 2, 3, 3), np.float32), np.ones((n, 9), np.bool_),
                      np.full((n, 9), 1 / 9, np.float32), np.tile([1.0, -1.0, 1.0], games),
                      np.tile(np.arange(per_game, dtype=np.int16), games),
                      np.zeros(n, np.float32), np.repeat(np.arange(games, dtype=np.int32),
                                                         per_game))
    stats = SelfPlayStats(games=games, positions=n, seconds=1.0, inference_seconds=0.5,
                          search_seconds=0.25, wins_first=games, draws=0, wins_second=0,
                          resignations=0, false_resignations=0, would_resign=0, moves=n)
    return Delivery(actor, generation, samples, stats)


def test_batches_merge_into_one_iteration_of_distinct_whole_games():
    samples, stats = merge_deliveries(TICTACTOE, [_delivery(0, 4), _delivery(1, 6)], 2.5)
    assert assert_whole_games(samples) == 10  # each batch numbers its games from 0
    assert (stats.games, stats.positions, stats.seconds, stats.inference_seconds) == (
        10, 30, 2.5, 1.0)
    held = held_out_rows(samples, 5)  # games 4 and 9, whole
    assert np.unique(samples.game[held]).tolist() == [4, 9] and held.sum() == 6


def test_collect_waits_for_enough_games_then_takes_every_batch_ready():
    collector = _Collector()
    for actor, games in [(0, 4), (1, 4), (0, 4)]:
        collector.deliveries.put(_delivery(actor, games))
    assert [d.stats.games for d in collector.collect(6)] == [4, 4, 4]  # nothing left behind
    late = threading.Timer(0.3, lambda: collector.deliveries.put(_delivery(1, 5)))
    late.start()
    assert [d.stats.games for d in collector.collect(3)] == [5]  # waited for it


def test_actors_that_keep_dying_stop_the_run_with_one_line():
    collector = _Collector()
    assert collector.died(0, 1, delivered=True)
    for _ in range(actors_module.MAX_FRUITLESS_STARTS - 1):
        assert collector.died(0, 1, delivered=False)
    assert not collector.died(0, 1, delivered=False)
    with pytest.raises(ActorError, match="keep dying"):
        collector.collect(1)


def test_ray_missing_says_how_to_install_it(monkeypatch):
    from zeroplay.actors import ActorSettings
    from zeroplay.ray_actors import RayActors

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now raises ImportError
    with pytest.raises(ActorError, match=r"pip install 'zeroplay\[ray\]'"):
        RayActors(ActorSettings(ray=""), "tictactoe", SELFPLAY, "float32", 0)


# ---- whole runs: an actor dies in the middle of a batch -------------------------------------


def _run_with_a_dying_actor(tmp_path: Path, backend: list[str]) -> tuple[Path, list[dict]]:
    config = tmp_path / "run.toml"
    config.write_text(to_toml(RUN))
    folder = tmp_path / "run"
    command = [sys.executable, "-m", "zeroplay.cli", "selfplay", "--game", "tictactoe",
               "--run", str(folder), "--config", str(config), "--quiet",
               "--precision", "float32", "--device", "cpu", *backend]
    # Actor 0 dies once the first game of its second batch has ended.
    env = {**os.environ, "OMP_NUM_THREADS": "1", actors_module.ACTOR_CRASH_AT_ENV: "0:1"}
    done = subprocess.run(command, capture_output=True, text=True, timeout=600, env=env)
    assert done.returncode == 0, done.stderr[-2000:]
    metrics = [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]
    return folder, metrics


def _check_run(folder: Path, metrics: list[dict], replacement_delivers: bool = True) -> None:
    assert [m["iteration"] for m in metrics] == list(range(1, RUN.iterations + 1))
    events = [(m["iteration"], e) for m in metrics for e in m["actors"]["events"]]
    assert [(e["actor"], e["replaced"]) for _, e in events] == [(0, True)]
    for m in metrics:
        samples = read_samples(folder / "samples" / f"{m['iteration']:04d}.npz")
        games = assert_whole_games(samples)
        delivered = sum(row["games"] for row in m["actors"]["per_actor"])
        assert games == delivered == m["selfplay"]["games"] >= RUN.selfplay.games_per_iteration
        assert m["actors"]["produced_per_second"] > 0 and m["actors"]["consumed_per_second"] > 0
    if replacement_delivers:  # the slot plays on after its death
        died = events[0][0]
        assert any(row["actor"] == 0 for m in metrics[died:] for row in m["actors"]["per_actor"])


def test_a_workers_run_replaces_an_actor_killed_mid_batch(tmp_path):
    # One actor: the run cannot go on until its replacement delivers (with two, the short
    # run could end on the survivor's games before the replacement had started).
    folder, metrics = _run_with_a_dying_actor(tmp_path, ["--workers", "1"])
    _check_run(folder, metrics)


def test_a_ray_run_replaces_an_actor_killed_mid_batch(tmp_path):
    pytest.importorskip("ray", reason="Ray is an extra: pip install -e '.[ray]'")
    folder, metrics = _run_with_a_dying_actor(tmp_path, ["--ray", "--workers", "2"])
    # A new Ray worker (its own torch and numba) can take longer to start than the rest of
    # this short run on a loaded machine: its delivering is checked with processes only.
    _check_run(folder, metrics, replacement_delivers=False)


def test_a_second_selfplay_on_a_folder_in_use_stops_with_one_line(tmp_path, capsys):
    from zeroplay.cli import main
    from zeroplay.run import folder_lock

    folder = tmp_path / "run"
    folder.mkdir()
    with folder_lock(folder):  # as a running command holds it
        code = main(["selfplay", "--game", "tictactoe", "--run", str(folder), "--quiet"])
    error = capsys.readouterr().err
    assert code != 0 and "in use by another zeroplay selfplay" in error
    assert error.count("\n") == 1 and not any(folder.iterdir())  # nothing written


@pytest.mark.parametrize("flags, says", [
    (["--actor-gpus", "1"], "--actor-gpus needs --workers or --ray"),
    (["--workers", "2", "--actor-gpus", "1"], "are for Ray actors (--ray)"),
    (["--actor-device", "cuda"], "--actor-device needs --workers or --ray"),
    (["--workers", "2", "--actor-device", "tpu"], "use cpu, cuda or cuda:N"),
    (["--ray", "--actor-cpus", "-1"], "take a number of at least 0"),
])
def test_actor_options_that_cannot_work_stop_with_one_line(tmp_path, capsys, flags, says):
    from zeroplay.cli import main

    folder = tmp_path / "run"
    assert main(["selfplay", "--game", "tictactoe", "--run", str(folder), *flags]) != 0
    error = capsys.readouterr().err
    assert says in error and error.count("\n") == 1 and not folder.exists()
