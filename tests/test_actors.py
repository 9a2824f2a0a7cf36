"""Self-play actors and the learner: the protocol in-process (an actor loop in a thread on a
real pipe), merging batches into one iteration, and whole runs with local actor processes and
with Ray actors in which one actor dies as under kill -9 in the middle of a batch."""

from __future__ import annotations

import ast
import json
import os
import signal
import subprocess
import sys
import threading
from dataclasses import replace
from multiprocessing import Pipe
from pathlib import Path

import numpy as np
import pytest
import torch
from tiny_runs import TINY, selfplay_command

from zeroplay.games import STATE_SIZE, TICTACTOE
from zeroplay.learn import actors as actors_module
from zeroplay.learn.actors import (
    ActorError,
    ActorSettings,
    Batch,
    BatchCollector,
    Delivery,
    SelfPlayWorker,
    batch_seed,
    merge_deliveries,
)
from zeroplay.learn.config import (
    GatingConfig,
    SelfPlayConfig,
    TrainingConfig,
    to_toml,
)
from zeroplay.learn.process_actors import ProcessActors, actor_loop
from zeroplay.learn.replay import held_out_rows, read_samples
from zeroplay.learn.samples import Samples
from zeroplay.learn.selfplay import SelfPlayStats
from zeroplay.net.checkpoint import save_checkpoint
from zeroplay.net.network import PolicyValueNet

SMALL_NET = TINY.network
SELFPLAY = TINY.selfplay
# Longer than the shared tiny run, every network promoted, no sample ever evicted.
RUN = replace(TINY, iterations=8,
              selfplay=replace(TINY.selfplay, games_per_iteration=12),
              training=TrainingConfig(batch_size=32, steps_per_iteration=40,
                                      window_min_positions=100_000),
              gating=GatingConfig(games=0, always_promote=True))


def imports_within(package: Path, prefix: str) -> dict[str, set[str]]:
    """Each module of ``package`` and the modules of it that it imports anywhere (inside
    functions too: an import there still ties the two modules together)."""
    graph: dict[str, set[str]] = {}
    for path in package.glob("*.py"):
        name = f"{prefix}.{path.stem}"
        graph[name] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                targets = [node.module, *(f"{node.module}.{a.name}" for a in node.names)]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                continue
            graph[name] |= {t for t in targets if t.startswith(prefix + ".")}
    return {name: {t for t in targets if t in graph and t != name}
            for name, targets in graph.items()}


def test_the_actor_back_ends_and_their_interface_import_no_circle():
    # The interface (actors.py) used to import the Ray back-end inside make_actors while
    # the Ray back-end imported the interface: a circle that any import order can trip.
    graph = imports_within(Path(actors_module.__file__).parent, "zeroplay.learn")
    assert graph["zeroplay.learn.actors"].isdisjoint(
        {"zeroplay.learn.ray_actors", "zeroplay.learn.process_actors",
         "zeroplay.learn.backends"})
    finished: set[str] = set()

    def visit(module: str, path: tuple[str, ...]) -> None:
        assert module not in path, " -> ".join([*path, module])
        if module not in finished:
            for target in sorted(graph[module]):
                visit(target, (*path, module))
            finished.add(module)

    for module in sorted(graph):
        visit(module, ())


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


def assert_same_samples(a: Samples, b: Samples) -> None:
    for name in Samples.__dataclass_fields__:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


# ---- the protocol, in this process -------------------------------------------------------


def test_an_actor_plays_each_batch_with_the_network_and_seed_it_is_sent(tmp_path):
    first, second = checkpoint(tmp_path / "a.pt", 1), checkpoint(tmp_path / "b.pt", 2)
    ours, theirs = Pipe(duplex=True)
    actor = threading.Thread(target=actor_loop, args=(
        theirs, 0, 0, "tictactoe", SELFPLAY, 6, "cpu", "float32", torch.get_num_threads()))
    actor.start()
    replies = []
    for iteration, generation, path in [(1, 1, first), (2, 2, second), (3, 1, first)]:
        ours.send(("play", iteration, 0, generation, str(path), 11, None))
        replies.append(ours.recv())
    ours.send(("stop",))
    actor.join(timeout=30)
    assert not actor.is_alive()
    assert [reply[:4] for reply in replies] == [("games", 1, 0, 1), ("games", 2, 0, 2),
                                                 ("games", 3, 0, 1)]
    assert assert_whole_games(replies[0][4]) == 6 and replies[0][5].games == 6
    # The same seed and network: the same games, whatever was played in between.
    assert_same_samples(replies[0][4], replies[2][4])


def test_an_actor_that_cannot_start_says_why_in_one_message():
    ours, theirs = Pipe(duplex=True)
    actor_loop(theirs, 3, 0, "tictactoe", SELFPLAY, 6, "no-such-device", "float32", 1)
    kind, message = ours.recv()
    assert kind == "error" and message.startswith("actor 3 cannot start")


def _delivery(actor: int, games: int, generation: int = 0) -> Delivery:
    per_game = 3
    n = games * per_game
    samples = Samples(planes=np.zeros((n, 2, 3, 3), np.float32), legal=np.ones((n, 9), np.bool_),
                      policy=np.full((n, 9), 1 / 9, np.float32),
                      value=np.tile([1.0, -1.0, 1.0], games),
                      ply=np.tile(np.arange(per_game, dtype=np.int16), games),
                      search_value=np.zeros(n, np.float32),
                      game=np.repeat(np.arange(games, dtype=np.int32), per_game),
                      state=np.zeros((n, STATE_SIZE), np.int64),
                      end_ply=np.full(n, per_game, np.int16))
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


def _batch(iteration: int, index: int) -> Batch:
    return Batch(iteration, index, 0, batch_seed(0, iteration, index))


def test_collect_takes_exactly_its_iterations_batches_in_order_whenever_they_come():
    collector = BatchCollector(batch_games=4, batches=2, run_seed=0)
    assert collector.plan(1, 0) and collector.plan(2, 0) and not collector.plan(1, 5)
    taken = [collector.take() for _ in range(4)]
    assert [b.key for b in taken] == [(1, 0), (1, 1), (2, 0), (2, 1)] and not collector.take()
    for actor, (iteration, index) in [(0, (2, 0)), (1, (1, 1)), (2, (1, 1))]:
        collector.deliver(_batch(iteration, index), _delivery(actor, 4), 1.0)
    late = threading.Timer(0.3, lambda: collector.deliver(_batch(1, 0), _delivery(3, 4), 1.0))
    late.start()
    first = collector.collect(1)  # waits for (1, 0); the second copy of (1, 1) is dropped
    assert [(d.iteration, d.index, d.actor) for d in first] == [(1, 0, 3), (1, 1, 1)]
    assert not collector.deliver(_batch(1, 0), _delivery(4, 4), 1.0)  # taken already
    collector.give_back(_batch(2, 1), missed_deadline=True)  # its actor was lost
    assert collector.take().key == (2, 1)
    collector.deliver(_batch(2, 1), _delivery(5, 4), 1.0)
    assert [(d.index, d.actor) for d in collector.collect(2)] == [(0, 0), (1, 5)]


def test_a_batch_whose_actor_missed_its_deadline_gets_twice_the_time_next():
    collector = BatchCollector(batch_games=4, batches=1, run_seed=0)
    assert collector.deadline(_batch(1, 0), fresh=False) == actors_module.MIN_DEADLINE_SECONDS
    collector.deliver(_batch(9, 0), _delivery(0, 4), 30.0)  # unplanned: only timed
    slow = actors_module.DEADLINE_FACTOR * 30.0
    assert collector.deadline(_batch(1, 0), fresh=False) == slow
    collector.plan(1, 0)
    collector.give_back(collector.take(), missed_deadline=True)
    assert collector.deadline(_batch(1, 0), fresh=True) == 2 * (
        slow + actors_module.STARTUP_SECONDS)
    assert BatchCollector(4, 1, 0, timeout=2.0).deadline(_batch(1, 0), fresh=False) == 2.0


def test_actors_that_keep_dying_stop_the_run_with_one_line():
    collector = BatchCollector(batch_games=1, batches=1, run_seed=0)
    collector.plan(1, 0)
    assert collector.died(0, 1, delivered=True)
    for _ in range(actors_module.MAX_FRUITLESS_STARTS - 1):
        assert collector.died(0, 1, delivered=False)
    assert not collector.died(0, 1, delivered=False)
    with pytest.raises(ActorError, match="keep dying"):
        collector.collect(1)


def test_ray_missing_says_how_to_install_it(monkeypatch):
    from zeroplay.learn.actors import ActorSettings
    from zeroplay.learn.ray_actors import RayActors

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now raises ImportError
    with pytest.raises(ActorError, match=r"pip install 'zeroplay\[ray\]'"):
        RayActors(ActorSettings(ray=""), "tictactoe", SELFPLAY, "float32", 0)


# ---- actors that hang, garble or are lost: killed, replaced, their batch played again -------

BATCH = SelfPlayConfig(games_per_iteration=4, simulations=8)
RUN_SEED = 5


@pytest.fixture
def torch_threads():
    """Workers built in this process set torch's threads: put them back afterwards."""
    threads = torch.get_num_threads()
    yield
    torch.set_num_threads(threads)


def reference_batch(path: Path, iteration: int) -> Samples:
    """Iteration ``iteration``'s one batch, played here from its seed with generation 0, on
    one torch thread as the actors are (more threads round the network's sums otherwise)."""
    worker = SelfPlayWorker("tictactoe", BATCH, BATCH.games_per_iteration, "cpu", "float32", 1)
    worker.set_network(0, path)
    return worker.play(batch_seed(RUN_SEED, iteration, 0))[1]


def play_iterations(actors, path: Path, iterations: range, before=None) -> list[Delivery]:
    """Each iteration's one batch (generation 0 throughout); ``before(iteration)`` first."""
    got = []
    for iteration in iterations:
        if before:
            before(iteration)
        actors.plan(iteration, 0, path)
        deliveries = actors.collect(iteration, seed=0)
        assert [(d.iteration, d.index, d.stats.games) for d in deliveries] == [(iteration, 0, 4)]
        got.append(deliveries[0])
    return got


def check_replayed(path: Path, got: list[Delivery], events, reasons: list[str], err: str,
                   says: list[str]) -> None:
    """Every iteration's batch is the one its seed plays, each once; one line a loss."""
    for delivery in got:
        assert_same_samples(delivery.samples, reference_batch(path, delivery.iteration))
    assert [(e.actor, e.reason, e.replaced) for e in events] == [(0, r, True) for r in reasons]
    lines = err.strip().splitlines()
    assert len(lines) == len(says) and all(s in line for s, line in zip(says, lines, strict=True))


def test_a_stopped_actor_is_killed_at_its_deadline_and_its_batch_played_again(
        tmp_path, capsys, torch_threads):
    path = checkpoint(tmp_path / "a.pt", 1)
    actors = ProcessActors(1, "tictactoe", BATCH, ActorSettings(workers=1, timeout=2.0),
                           "float32", RUN_SEED)
    stopped = []

    def stop_after_first(iteration):  # between its batches: it holds none when stopped
        if iteration == 2:
            stopped.append(actors.pids()[0])
            os.kill(stopped[0], signal.SIGSTOP)

    try:
        got = play_iterations(actors, path, range(1, 4), before=stop_after_first)
        events = actors.take_events()
        assert actors.pids()[0] != stopped[0]
    finally:
        actors.close()
    with pytest.raises(ProcessLookupError):  # SIGKILLed although stopped, and reaped
        os.kill(stopped[0], 0)
    check_replayed(path, got, events, ["silent"], capsys.readouterr().err,
                   ["actor 0 sent nothing by its deadline (2 s); killed; replaced"])
    assert events[0].exitcode == -signal.SIGKILL


def test_an_actor_whose_pipe_yields_garbage_is_replaced_and_its_batch_played_again(
        tmp_path, capsys, monkeypatch, torch_threads):
    # The first actor's second batch comes as bytes that are no pickle; its replacement's
    # second as a message that is not a batch.
    monkeypatch.setenv(actors_module.ACTOR_GARBLE_AT_ENV, "0:0:1:bytes,0:1:1:type")
    path = checkpoint(tmp_path / "a.pt", 1)
    actors = ProcessActors(1, "tictactoe", BATCH, ActorSettings(workers=1), "float32",
                           RUN_SEED)
    try:
        got = play_iterations(actors, path, range(1, 5))
        events = actors.take_events()
        assert actors.thread.is_alive()
    finally:
        actors.close()
    check_replayed(path, got, events, ["garbled", "garbled"], capsys.readouterr().err, [
        "actor 0 sent a garbled message (UnpicklingError); killed; replaced",
        "actor 0 sent a garbled message (not a batch of games); killed; replaced"])


RAY_FAULTS = ["ObjectLostError", "NodeDiedError", "OutOfMemoryError", "ActorDiedError",
              "WorkerCrashedError", "GetTimeoutError", "hang"]


def ray_fault(name: str):
    import fake_ray

    exceptions = fake_ray.FakeRay.exceptions
    return {"ObjectLostError": lambda: exceptions.ObjectLostError("ab" * 14, None, ""),
            "NodeDiedError": lambda: exceptions.NodeDiedError("its node is gone"),
            "OutOfMemoryError": lambda: exceptions.OutOfMemoryError("killed for memory"),
            "ActorDiedError": lambda: exceptions.ActorDiedError(),
            "WorkerCrashedError": lambda: exceptions.WorkerCrashedError(),
            "GetTimeoutError": lambda: exceptions.GetTimeoutError("no result"),
            "hang": lambda: fake_ray.HANG}[name]()


@pytest.mark.parametrize("fault", RAY_FAULTS)
def test_a_ray_actor_lost_any_way_is_replaced_and_its_batch_played_again(
        tmp_path, capsys, monkeypatch, torch_threads, fault):
    pytest.importorskip("ray", reason="Ray is an extra: pip install -e '.[ray]'")
    from fake_ray import FakeRay

    from zeroplay.learn.ray_actors import RayActors

    fake = FakeRay(faults={2: ray_fault(fault)})  # the second batch's result
    monkeypatch.setitem(sys.modules, "ray", fake)
    path = checkpoint(tmp_path / "a.pt", 1)
    settings = ActorSettings(ray="", workers=1, timeout=0.5 if fault == "hang" else 0.0)
    actors = RayActors(settings, "tictactoe", BATCH, "float32", RUN_SEED)
    try:
        got = play_iterations(actors, path, range(1, 4))
        events = actors.take_events()
    finally:
        actors.close()
    says = ("sent nothing by its deadline (0 s); killed" if fault == "hang"
            else f"lost ({fault})")
    check_replayed(path, got, events, ["silent" if fault == "hang" else "lost"],
                   capsys.readouterr().err, [f"actor 0 {says}; replaced"])
    assert len(fake.killed) >= 1 and fake.plays == 4  # one batch played twice


# ---- whole runs: an actor dies in the middle of a batch -------------------------------------


def _run_with_a_dying_actor(tmp_path: Path, backend: list[str]) -> tuple[Path, list[dict]]:
    config = tmp_path / "run.toml"
    config.write_text(to_toml(RUN))
    folder = tmp_path / "run"
    command = [sys.executable, "-m", "zeroplay.cli.main", "selfplay", "--game", "tictactoe",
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


def test_a_workers_run_is_the_same_for_a_seed_whoever_is_the_bottleneck(tmp_path):
    # The actor slowed, then the learner: every iteration's games, and so every network,
    # must be the same, although the second time the actor could play ahead.
    config = replace(RUN, iterations=3)
    folders = {who: tmp_path / who for who in ("actor", "learner")}
    for who, folder in folders.items():
        selfplay_command(folder, config, ["--workers", "1"],
                         {actors_module.ACTOR_DELAY_ENV: f"{who}:0.5"})
    for iteration in range(1, config.iterations + 1):
        a, b = (read_samples(f / "samples" / f"{iteration:04d}.npz") for f in folders.values())
        assert len(a) == len(b), f"iteration {iteration}: {len(a)} against {len(b)} positions"
        assert_same_samples(a, b)
    nets = [torch.load(f / "gen_0003.pt", weights_only=False)["weights"] for f in folders.values()]
    assert all(torch.equal(nets[0][name], nets[1][name]) for name in nets[0])


def test_a_second_selfplay_on_a_folder_in_use_stops_with_one_line(tmp_path, capsys):
    from zeroplay.cli.main import main
    from zeroplay.learn.run import folder_lock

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
    (["--actor-timeout", "5"], "--actor-timeout needs --workers or --ray"),
])
def test_actor_options_that_cannot_work_stop_with_one_line(tmp_path, capsys, flags, says):
    from zeroplay.cli.main import main

    folder = tmp_path / "run"
    assert main(["selfplay", "--game", "tictactoe", "--run", str(folder), *flags]) != 0
    error = capsys.readouterr().err
    assert says in error and error.count("\n") == 1 and not folder.exists()
