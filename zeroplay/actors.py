"""Self-play actors: who plays a run's games, and where.

The learner (``zeroplay.run.Run``) owns the replay buffer, training, gating and the run
folder. It asks its actors for each iteration's games (``collect``) and tells them of each
new best network (``publish``). The actors:

* ``InProcessActors``: the learner's own process plays the games between training phases:
  self-play and training alternate (the default; what the tests use).
* ``ProcessActors``: N local processes, each with its own copy of the network, playing while
  the learner trains (``zeroplay selfplay --workers N``).
* ``RayActors`` (``zeroplay.ray_actors``): the same as Ray actors, on this machine or on a
  cluster (``--ray [ADDRESS]``).

A remote actor plays batches of whole games and delivers a batch only when all its games
have ended, so an actor that dies loses its batch in progress and nothing else; it is
replaced, and the learner trains on what it has.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import queue
import signal
import threading
import time
from dataclasses import dataclass, replace
from multiprocessing.connection import Connection, wait
from pathlib import Path

import numpy as np
import torch

from games import get_game
from zeroplay.checkpoint import load_checkpoint
from zeroplay.errors import UserError
from zeroplay.network import NetworkEvaluator, PolicyValueNet
from zeroplay.runconfig import SelfPlayConfig
from zeroplay.selfplay import Samples, SelfPlayStats, play_games
from zeroplay.threads import prepare_child_processes


class ActorError(UserError):
    """Actors that cannot start or keep dying (reported in one line)."""


# Test hook, "SLOT:BATCH": the actor in that slot dies as under kill -9 once the first game
# of that batch has ended (its finished games are then half a batch: never delivered).
ACTOR_CRASH_AT_ENV = "ZEROPLAY_ACTOR_CRASH_AT"
# Replacements of actors that never delivered anything, in a row, before the run gives up.
MAX_FRUITLESS_STARTS = 3


@dataclass(frozen=True)
class ActorSettings:
    """Where self-play runs: the command line's ``--workers``, ``--ray`` and ``--actor-*``."""

    workers: int = 0  # actors (0: self-play in the learner's process)
    ray: str | None = None  # None: local processes; "": a new local Ray; else its address
    device: str = "cpu"  # the actors' torch device
    games: int = 0  # games an actor plays in one batch (0: the iteration's, shared out)
    threads: int = 1  # torch threads in each actor
    cpus: float = 1.0  # Ray: CPUs reserved for each actor
    gpus: float = 0.0  # Ray: GPUs reserved for each actor

    @property
    def remote(self) -> bool:
        return self.workers > 0 or self.ray is not None


@dataclass
class Delivery:
    """One batch of whole games from one actor."""

    actor: int  # the actor's slot
    generation: int  # the network that played them
    samples: Samples
    stats: SelfPlayStats


@dataclass
class ActorEvent:
    """An actor that died and the one that took its slot."""

    actor: int
    exitcode: int | None
    replaced: bool

    def as_dict(self) -> dict:
        return {"actor": self.actor, "exitcode": self.exitcode, "replaced": self.replaced}


def batch_seed(run_seed: int, slot: int, start: int, batch: int) -> int:
    """A seed of its own for every batch of every actor ever started in a run."""
    return int(np.random.SeedSequence([run_seed, slot, start, batch]).generate_state(1)[0])


def crash_point(slot: int, start: int, batch: int):
    """The test hook's callback for this batch of the slot's first actor, or None (also
    used by A3C's actors)."""
    if start or os.environ.get(ACTOR_CRASH_AT_ENV) != f"{slot}:{batch}":
        return None
    return lambda: os._exit(137)  # no cleanup, no flush: what kill -9 leaves


class SelfPlayWorker:
    """What every actor runs: a network copy and the batched self-play, one batch a call."""

    def __init__(self, game_name: str, selfplay: SelfPlayConfig, games: int, device: str,
                 precision: str, threads: int):
        torch.set_num_threads(threads)
        self.game = get_game(game_name)
        self.config = replace(selfplay, games_per_iteration=games)
        self.device = torch.device(device)
        self.precision = precision
        self.generation: int | None = None
        self.net: PolicyValueNet | None = None

    def set_network(self, generation: int, checkpoint) -> None:
        """Load a generation (a path, or a checkpoint's bytes), unless it is the one held."""
        if generation == self.generation:
            return
        self.net, _ = load_checkpoint(checkpoint, self.game, self.device)
        self.generation = generation

    def play(self, seed: int, on_game_end=None) -> tuple[int, Samples, SelfPlayStats]:
        evaluator = NetworkEvaluator(self.net, self.device, self.precision)
        samples, stats = play_games(self.game, evaluator, self.config, seed,
                                    on_game_end=on_game_end)
        return self.generation, samples, stats


def merge_deliveries(game, deliveries: list[Delivery], seconds: float
                     ) -> tuple[Samples, SelfPlayStats]:
    """One iteration's samples from several batches (game numbers made distinct, so that
    held-out games stay whole) and their summed statistics over ``seconds`` of waiting."""
    parts, offset = [], 0
    for delivery in deliveries:
        samples = delivery.samples
        parts.append(replace(samples, game=samples.game + offset))
        offset += delivery.stats.games
    samples = Samples.concat(parts) if parts else Samples.empty(game)
    totals = {name: sum(getattr(d.stats, name) for d in deliveries)
              for name in SelfPlayStats.__dataclass_fields__ if name != "seconds"}
    return samples, SelfPlayStats(seconds=seconds, **totals)


def actor_summary(deliveries: list[Delivery], iteration: int) -> list[dict]:
    """Per actor: games, positions, its own positions a second, and how many generations
    behind the learner its network was."""
    rows: dict[int, dict] = {}
    for d in deliveries:
        row = rows.setdefault(d.actor, {"actor": d.actor, "games": 0, "positions": 0,
                                        "seconds": 0.0, "lag": 0})
        row["games"] += d.stats.games
        row["positions"] += d.stats.positions
        row["seconds"] += d.stats.seconds
        row["lag"] = max(row["lag"], iteration - 1 - d.generation)
    for row in rows.values():
        row["positions_per_second"] = row["positions"] / max(row["seconds"], 1e-9)
    return [rows[slot] for slot in sorted(rows)]


class InProcessActors:
    """Self-play in the learner's process: an iteration's games are played when it asks for
    them, with the best network (self-play and training alternate)."""

    remote = False

    def __init__(self, game_name: str, selfplay: SelfPlayConfig, device: torch.device,
                 precision: str):
        self.worker = SelfPlayWorker(game_name, selfplay, selfplay.games_per_iteration,
                                     str(device), precision, threads=torch.get_num_threads())

    def publish(self, generation: int, checkpoint: Path) -> None:
        self.worker.set_network(generation, checkpoint)

    def collect(self, games: int, seed: int, on_game_end=None) -> list[Delivery]:
        generation, samples, stats = self.worker.play(seed, on_game_end)
        return [Delivery(0, generation, samples, stats)]

    def take_events(self) -> list[ActorEvent]:
        return []

    def close(self) -> None:
        pass


class ActorDeaths:
    """The record of actors' deaths and replacements, and the rule for giving up: three
    deaths in a row of actors that had delivered nothing (also A3C's, which deliver
    gradients)."""

    def __init__(self, delivery: str = "a game"):
        self.delivery = delivery
        self.events: list[ActorEvent] = []
        self.error: str | None = None
        self.fruitless = 0  # starts in a row that died before delivering anything
        self.lock = threading.Lock()

    def died(self, slot: int, exitcode: int | None, delivered: bool) -> bool:
        """Record a death; True when the slot may be filled again."""
        with self.lock:
            self.fruitless = 0 if delivered else self.fruitless + 1
            replace_it = self.fruitless < MAX_FRUITLESS_STARTS
            if not replace_it and self.error is None:
                self.error = (f"actors keep dying before delivering {self.delivery} (actor "
                              f"{slot}, exit code {exitcode}); see their messages above")
            self.events.append(ActorEvent(slot, exitcode, replace_it))
            return replace_it

    def take_events(self) -> list[ActorEvent]:
        with self.lock:
            events, self.events = self.events, []
        return events


class _Collector(ActorDeaths):
    """The learner's side of remote actors: a queue of deliveries filled in the background
    while the learner trains, and the record of deaths and replacements."""

    def __init__(self):
        super().__init__()
        self.deliveries: queue.Queue = queue.Queue()

    def collect(self, games: int, on_game_end=None) -> list[Delivery]:
        """At least ``games`` games (whole batches, waiting for them), and every batch that
        is ready besides: nothing played is thrown away."""
        got: list[Delivery] = []
        count = 0
        while count < games or not self.deliveries.empty():
            if self.error:
                raise ActorError(self.error)
            try:
                delivery = self.deliveries.get(timeout=0.25 if count < games else 0)
            except queue.Empty:
                continue
            got.append(delivery)
            count += delivery.stats.games
            if on_game_end:
                for _ in range(delivery.stats.games):
                    on_game_end()
        return got


class RemoteActors:
    """What local processes and Ray actors share: deliveries gathered in the background."""

    remote = True

    def __init__(self, settings: ActorSettings, selfplay: SelfPlayConfig, count: int,
                 run_seed: int):
        self.collector = _Collector()
        self.settings = settings
        self.run_seed = run_seed
        # games in one batch: by default the iteration's, shared out among the actors
        self.games = settings.games or -(-selfplay.games_per_iteration // count)
        self.starts: dict[int, int] = {}  # actors started in each slot so far
        self.lock = threading.Lock()
        self.closing = threading.Event()

    def collect(self, games: int, seed: int, on_game_end=None) -> list[Delivery]:
        """``seed`` is the in-process actors'; remote ones seed each batch their own way."""
        return self.collector.collect(games, on_game_end)

    def take_events(self) -> list[ActorEvent]:
        return self.collector.take_events()


def _actor_process(conn: Connection, slot: int, start: int, run_seed: int, game_name: str,
                   selfplay: SelfPlayConfig, games: int, device: str, precision: str,
                   threads: int) -> None:
    """A local actor: take the newest network named on ``conn``, play a batch, send it,
    again; stop on "stop" or when the learner is gone."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the learner's to handle
    try:
        worker = SelfPlayWorker(game_name, selfplay, games, device, precision, threads)
    except Exception as error:  # a bad device, say: one line for the learner to report
        conn.send(("error", f"actor {slot} cannot start: {error}"))
        return
    batch = 0
    try:
        while True:
            while worker.net is None or conn.poll():
                message = conn.recv()
                if message[0] == "stop":
                    return
                _, generation, path = message
                worker.set_network(generation, path)
            seed = batch_seed(run_seed, slot, start, batch)
            generation, samples, stats = worker.play(seed, crash_point(slot, start, batch))
            conn.send(("games", generation, samples, stats))
            batch += 1
    except (EOFError, BrokenPipeError, ConnectionResetError):
        return  # the learner has gone


@dataclass(eq=False)
class _LocalActor:
    slot: int
    start: int  # how many actors this slot had before (seeds differ across restarts)
    process: multiprocessing.Process
    conn: Connection
    delivered: bool = False


class ProcessActors(RemoteActors):
    """``workers`` local actor processes (spawned: a clean torch and numba in each)."""

    def __init__(self, workers: int, game_name: str, selfplay: SelfPlayConfig,
                 settings: ActorSettings, precision: str, run_seed: int):
        super().__init__(settings, selfplay, workers, run_seed)
        self.game = get_game(game_name)
        self.selfplay = selfplay
        self.precision = precision
        self.context = multiprocessing.get_context("spawn")
        prepare_child_processes()  # they inherit a passive OpenMP wait policy (issue 33)
        self.published: tuple[int, str] | None = None
        self.actors: dict[int, _LocalActor] = {}
        for slot in range(workers):
            self._start(slot)
        self.receiver = threading.Thread(target=self._receive, daemon=True,
                                         name="zeroplay-actors")
        self.receiver.start()

    def _start(self, slot: int) -> None:
        start = self.starts.get(slot, 0)
        self.starts[slot] = start + 1
        ours, theirs = self.context.Pipe(duplex=True)
        process = self.context.Process(
            target=_actor_process, name=f"zeroplay-actor-{slot}", daemon=True,
            args=(theirs, slot, start, self.run_seed, self.game.name, self.selfplay,
                  self.games, self.settings.device, self.precision, self.settings.threads))
        process.start()
        theirs.close()
        actor = _LocalActor(slot, start, process, ours)
        if self.published is not None:
            ours.send(("network", *self.published))
        self.actors[slot] = actor

    def publish(self, generation: int, checkpoint: Path) -> None:
        with self.lock:
            self.published = (generation, str(checkpoint))
            for actor in self.actors.values():
                # One dying is replaced by the receiver, with this network.
                with contextlib.suppress(BrokenPipeError, ConnectionResetError):
                    actor.conn.send(("network", *self.published))

    def _receive(self) -> None:
        """Drain the actors' pipes into the queue, and replace the dead (a thread)."""
        while not self.closing.is_set():
            with self.lock:
                by_handle = {}
                for actor in self.actors.values():
                    by_handle[actor.conn] = actor
                    by_handle[actor.process.sentinel] = actor
            ready = wait(list(by_handle), timeout=0.25)
            dead = []
            for handle in ready:
                actor = by_handle[handle]
                if any(actor is d for d in dead):
                    continue
                if handle is actor.conn:
                    try:
                        message = actor.conn.recv()
                    except (EOFError, OSError):
                        dead.append(actor)
                        continue
                    if message[0] == "games":
                        _, generation, samples, stats = message
                        actor.delivered = True
                        self.collector.deliveries.put(
                            Delivery(actor.slot, generation, samples, stats))
                    elif message[0] == "error":
                        self.collector.error = message[1]
                elif not actor.conn.poll():  # exited, with nothing left in its pipe
                    dead.append(actor)
            for actor in dead:
                self._replace(actor)

    def _replace(self, actor: _LocalActor) -> None:
        actor.process.join(timeout=5)
        with self.lock:
            if self.closing.is_set() or self.actors.get(actor.slot) is not actor:
                return
            actor.conn.close()
            del self.actors[actor.slot]
            if self.collector.died(actor.slot, actor.process.exitcode, actor.delivered):
                self._start(actor.slot)

    def pids(self) -> dict[int, int]:
        with self.lock:
            return {slot: actor.process.pid for slot, actor in self.actors.items()}

    def close(self) -> None:
        """Stop every actor (a batch in progress is dropped)."""
        self.closing.set()
        self.receiver.join(timeout=5)
        with self.lock:
            actors = list(self.actors.values())
            self.actors = {}
        for actor in actors:
            with contextlib.suppress(OSError):
                actor.conn.send(("stop",))
        deadline = time.monotonic() + 2
        for actor in actors:
            actor.process.join(timeout=max(0.0, deadline - time.monotonic()))
            if actor.process.is_alive():
                actor.process.kill()  # mid-batch: its games are not wanted
                actor.process.join()
            actor.conn.close()


def make_actors(settings: ActorSettings, game_name: str, selfplay: SelfPlayConfig,
                device: torch.device, precision: str, run_seed: int):
    """The actors ``settings`` ask for."""
    if settings.ray is not None:
        from zeroplay.ray_actors import RayActors

        return RayActors(settings, game_name, selfplay, precision, run_seed)
    if settings.workers > 0:
        return ProcessActors(settings.workers, game_name, selfplay, settings, precision,
                             run_seed)
    return InProcessActors(game_name, selfplay, device, precision)
