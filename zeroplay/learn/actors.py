"""Self-play actors: who plays a run's games, and where.

The learner (``zeroplay.learn.run.Run``) owns the replay buffer, training, gating and the run
folder. It orders each iteration's games from its actors (``plan``), naming the network
they are to be played with (and the states any of them start from), and takes them when it
needs them (``collect``). The actors:

* ``InProcessActors``: the learner's own process plays the games between training phases:
  self-play and training alternate (the default; what the tests use).
* ``ProcessActors`` (``zeroplay.learn.process_actors``): N local processes, each with its own
  copy of the network, playing while the learner trains (``zeroplay selfplay --workers N``).
* ``RayActors`` (``zeroplay.learn.ray_actors``): the same as Ray actors, on this machine or on a
  cluster (``--ray [ADDRESS]``).

All three are ``ActorBackend``s; ``zeroplay.learn.backends.make_actors`` picks one. This
module is the interface and what the remote back-ends share (``RemoteActors``: the batches,
the slots, deadlines and deaths); it imports neither of them.

Remote actors play an iteration's games as a fixed list of batches, each with its own seed
and the network the learner named for that iteration, and a batch is delivered only when all
its games have ended. Which actor plays a batch, and when, changes nothing in it, so a run is
the same for a seed whatever the timing: the learner trains on exactly the batches of its
iteration. An actor that dies, hangs past its deadline or sends something that is not a
batch is killed and replaced, and its batch is played again from its seed (never lost,
never counted twice).
"""

from __future__ import annotations

import bisect
import math
import os
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Protocol

import numpy as np
import torch
from tqdm import tqdm

from zeroplay.games import get_game
from zeroplay.learn.config import SelfPlayConfig
from zeroplay.learn.samples import Samples
from zeroplay.learn.selfplay import SelfPlayStats, play_games
from zeroplay.net.checkpoint import load_checkpoint
from zeroplay.net.network import NetworkEvaluator, PolicyValueNet
from zeroplay.util.errors import UserError


class ActorError(UserError):
    """Actors that cannot start or keep dying (reported in one line)."""


# Test hook, "SLOT:BATCH": the actor in that slot dies as under kill -9 once the first game
# of that batch has ended (its finished games are then half a batch: never delivered).
ACTOR_CRASH_AT_ENV = "ZEROPLAY_ACTOR_CRASH_AT"
# Test hook, "SLOT:START:BATCH:KIND[,...]": instead of that batch, local actor START of that
# slot (0: the first) sends bytes that do not unpickle ("bytes") or a message that is not a
# batch ("type").
ACTOR_GARBLE_AT_ENV = "ZEROPLAY_ACTOR_GARBLE_AT"
# Test hook, "actor:SECONDS" (every local actor sleeps that long before each batch) or
# "learner:SECONDS" (the learner, before it waits for an iteration's games): determinism
# tests choose who is the bottleneck with it.
ACTOR_DELAY_ENV = "ZEROPLAY_ACTOR_DELAY"
# Replacements of actors that never delivered anything, in a row, before the run gives up.
MAX_FRUITLESS_STARTS = 3
# Without --actor-timeout, a batch's deadline is DEADLINE_FACTOR times the slowest batch
# seen so far, at least MIN_DEADLINE_SECONDS; an actor's first batch gets STARTUP_SECONDS
# more (a process start, torch's import, the search's compilation). Each time a batch's
# actor is killed for missing it, its next deadline doubles, so a batch that is slow but
# alive is not killed for ever.
DEADLINE_FACTOR = 5.0
MIN_DEADLINE_SECONDS = 60.0
STARTUP_SECONDS = 120.0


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
    timeout: float = 0.0  # seconds a batch may take before its actor is presumed hung (0: auto)

    @property
    def remote(self) -> bool:
        return self.workers > 0 or self.ray is not None


@dataclass(frozen=True)
class Batch:
    """One batch of an iteration's games: its seed and network are fixed when the learner
    plans the iteration, whoever plays it and however often."""

    iteration: int
    index: int
    generation: int
    seed: int
    # the states its first games start from (zeroplay.learn.restarts); None: all openings
    starts: np.ndarray | None = field(default=None, compare=False)

    @property
    def key(self) -> tuple[int, int]:
        return (self.iteration, self.index)


@dataclass
class Delivery:
    """One batch of whole games from one actor."""

    actor: int  # the actor's slot
    generation: int  # the network that played them
    samples: Samples
    stats: SelfPlayStats
    iteration: int = 0  # the batch's iteration and index in it (remote actors)
    index: int = 0


@dataclass
class ActorEvent:
    """An actor that died (or was killed: hung, garbled) and whether its slot was filled."""

    actor: int
    exitcode: int | None
    replaced: bool
    reason: str | None = None  # remote self-play actors: exited, silent, garbled, lost

    def as_dict(self) -> dict:
        event = {"actor": self.actor, "exitcode": self.exitcode, "replaced": self.replaced}
        return event if self.reason is None else {**event, "reason": self.reason}


def batch_seed(run_seed: int, iteration: int, index: int) -> int:
    """The seed of batch ``index`` of ``iteration``. (The sequence is the one that actor
    ``index``'s batch ``iteration - 1`` drew when actors played freely, so a run whose
    actors each delivered one batch an iteration plays the same games as then.)"""
    sequence = np.random.SeedSequence([run_seed, index, 0, iteration - 1])
    return int(sequence.generate_state(1)[0])


def crash_point(slot: int, start: int, batch: int):
    """The test hook's callback for this batch of the slot's first actor, or None (also
    used by A3C's actors)."""
    if start or os.environ.get(ACTOR_CRASH_AT_ENV) != f"{slot}:{batch}":
        return None
    return lambda: os._exit(137)  # no cleanup, no flush: what kill -9 leaves


def garble_point(slot: int, start: int, batch: int) -> str | None:
    """The test hook's garbling for this batch of the slot's actor ``start``: "bytes",
    "type" or None."""
    for spec in filter(None, os.environ.get(ACTOR_GARBLE_AT_ENV, "").split(",")):
        where, _, kind = spec.rpartition(":")
        if where == f"{slot}:{start}:{batch}":
            return kind
    return None


def delay(role: str) -> float:
    """The test hook's seconds of delay for ``role`` ("actor" or "learner"; 0 when unset)."""
    spec = os.environ.get(ACTOR_DELAY_ENV, "")
    who, _, seconds = spec.partition(":")
    return float(seconds) if who == role else 0.0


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

    def play(self, seed: int, on_game_end=None, starts: np.ndarray | None = None
             ) -> tuple[int, Samples, SelfPlayStats]:
        evaluator = NetworkEvaluator(self.net, self.device, self.precision)
        samples, stats = play_games(self.game, evaluator, self.config, seed,
                                    on_game_end=on_game_end, starts=starts)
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


class ActorBackend(Protocol):
    """What ``zeroplay.learn.run.Run`` asks of whoever plays its games (``make_actors`` in
    ``zeroplay.learn.backends`` picks one): ``plan`` orders an iteration's games with a
    generation's network, ``collect`` waits for them, ``take_events`` reports the actors
    lost since it was last asked, ``close`` stops them. ``remote`` says whether the games
    are played elsewhere while the learner trains; ``lag`` how many iterations behind the
    newest network the planned one is."""

    remote: bool
    lag: int

    def plan(self, iteration: int, generation: int, checkpoint: Path,
             starts: np.ndarray | None = None) -> None: ...

    def collect(self, iteration: int, seed: int,
                on_game_end: Callable[[], None] | None = None) -> list[Delivery]: ...

    def take_events(self) -> list[ActorEvent]: ...

    def close(self) -> None: ...


class InProcessActors:
    """Self-play in the learner's process: an iteration's games are played when it asks for
    them, with the network planned for it (self-play and training alternate)."""

    remote = False
    lag = 0  # iteration k's games are played with the best network after iteration k - 1

    def __init__(self, game_name: str, selfplay: SelfPlayConfig, device: torch.device,
                 precision: str):
        self.worker = SelfPlayWorker(game_name, selfplay, selfplay.games_per_iteration,
                                     str(device), precision, threads=torch.get_num_threads())
        self.starts: dict[int, np.ndarray | None] = {}

    def plan(self, iteration: int, generation: int, checkpoint: Path,
             starts: np.ndarray | None = None) -> None:
        self.worker.set_network(generation, checkpoint)
        self.starts[iteration] = starts

    def collect(self, iteration: int, seed: int, on_game_end=None) -> list[Delivery]:
        generation, samples, stats = self.worker.play(seed, on_game_end,
                                                      self.starts.pop(iteration, None))
        return [Delivery(0, generation, samples, stats, iteration)]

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

    def died(self, slot: int, exitcode: int | None, delivered: bool,
             reason: str | None = None) -> bool:
        """Record a death; True when the slot may be filled again."""
        with self.lock:
            self.fruitless = 0 if delivered else self.fruitless + 1
            replace_it = self.fruitless < MAX_FRUITLESS_STARTS
            if not replace_it and self.error is None:
                self.error = (f"actors keep dying before delivering {self.delivery} (actor "
                              f"{slot}, exit code {exitcode}); see their messages above")
            self.events.append(ActorEvent(slot, exitcode, replace_it, reason))
            return replace_it

    def take_events(self) -> list[ActorEvent]:
        with self.lock:
            events, self.events = self.events, []
        return events


class BatchCollector(ActorDeaths):
    """The learner's side of remote actors: the batches planned and not yet played (in
    order), those delivered, and the record of deaths and replacements. Batches are keyed by
    (iteration, index): a second delivery of one, or one of an iteration already taken, is
    dropped."""

    def __init__(self, batch_games: int, batches: int, run_seed: int, timeout: float = 0.0):
        super().__init__()
        self.batch_games = batch_games  # games in a batch
        self.batches = batches  # batches in an iteration
        self.run_seed = run_seed
        self.timeout = timeout  # a fixed deadline for every batch (0: from the batches seen)
        self.changed = threading.Condition(self.lock)
        self.todo: list[Batch] = []  # sorted by key: the oldest iteration's first
        self.planned: dict[int, int] = {}  # iteration -> its network, until collected
        self.collected: set[int] = set()
        self.done: dict[tuple[int, int], Delivery] = {}
        self.misses: dict[tuple[int, int], int] = {}  # deadlines a batch's actors missed
        self.slowest = 0.0  # seconds, dispatch to delivery, of the slowest batch so far

    def plan(self, iteration: int, generation: int, starts: np.ndarray | None = None) -> bool:
        """Order an iteration's batches, played with ``generation``, game ``i`` of the
        iteration from ``starts[i]`` where given (False: already done)."""
        with self.changed:
            if iteration in self.planned or iteration in self.collected:
                return False
            self.planned[iteration] = generation
            for index in range(self.batches):
                first = index * self.batch_games
                mine = None if starts is None else starts[first:first + self.batch_games]
                bisect.insort(self.todo, Batch(iteration, index, generation,
                                               batch_seed(self.run_seed, iteration, index),
                                               mine if mine is not None and len(mine) else None),
                              key=lambda batch: batch.key)
            self.changed.notify_all()
            return True

    def take(self) -> Batch | None:
        """The next batch to play, if any."""
        with self.lock:
            return self.todo.pop(0) if self.todo else None

    def give_back(self, batch: Batch, missed_deadline: bool) -> None:
        """A batch whose actor is gone: to be played again (first, in key order)."""
        with self.lock:
            if batch.key in self.done or batch.iteration not in self.planned:
                return
            if missed_deadline:
                self.misses[batch.key] = self.misses.get(batch.key, 0) + 1
            bisect.insort(self.todo, batch, key=lambda b: b.key)

    def deadline(self, batch: Batch, fresh: bool) -> float:
        """Seconds the actor given ``batch`` may take (``fresh``: its first batch)."""
        with self.lock:
            base = self.timeout or max(MIN_DEADLINE_SECONDS, DEADLINE_FACTOR * self.slowest)
            return (base + (STARTUP_SECONDS if fresh else 0.0)) * 2 ** self.misses.get(
                batch.key, 0)

    def deliver(self, batch: Batch, delivery: Delivery, seconds: float) -> bool:
        """Keep a played batch (False: it was not wanted, being had already)."""
        with self.changed:
            self.slowest = max(self.slowest, seconds)
            if batch.key in self.done or batch.iteration not in self.planned:
                return False
            self.done[batch.key] = replace(delivery, iteration=batch.iteration,
                                           index=batch.index)
            self.changed.notify_all()
            return True

    def fail(self, message: str) -> None:
        with self.changed:
            self.error = self.error or message
            self.changed.notify_all()

    def generations(self) -> set[int]:
        """The networks of the iterations planned and not yet collected."""
        with self.lock:
            return set(self.planned.values())

    def collect(self, iteration: int, on_game_end=None) -> list[Delivery]:
        """Exactly the iteration's batches, in order, waiting for them."""
        keys = [(iteration, index) for index in range(self.batches)]
        counted: set[tuple[int, int]] = set()
        while True:
            with self.changed:
                if self.error:
                    raise ActorError(self.error)
                if iteration not in self.planned:
                    raise ActorError(f"iteration {iteration}'s games were never ordered")
                arrived = [key for key in keys if key in self.done and key not in counted]
                if not arrived and len(counted) < len(keys):
                    self.changed.wait(timeout=0.25)
                    continue
                if len(counted) + len(arrived) == len(keys):
                    deliveries = [self.done.pop(key) for key in keys]
                    del self.planned[iteration]
                    self.collected.add(iteration)
                    self.todo = [b for b in self.todo if b.iteration != iteration]
                    for key in keys:
                        self.misses.pop(key, None)
                else:
                    deliveries = None
            if on_game_end:  # outside the lock: a progress bar
                for _ in range(len(arrived) * self.batch_games):
                    on_game_end()
            counted.update(arrived)
            if deliveries is not None:
                return deliveries



@dataclass(eq=False)
class ActorSlot:
    """One remote actor as the learner sees it: its slot, how many actors held the slot
    before it, and the batch it is playing with that batch's deadline. Each back-end adds
    its handle on the actor."""

    slot: int
    start: int  # how many actors this slot had before
    delivered: bool = False
    batch: Batch | None = None  # the batch it is playing
    sent: float = 0.0  # when it was given it (time.monotonic)
    deadline: float = field(default=math.inf)


def lost_because(reason: str, exitcode: int | None, detail: str | None) -> str:
    """How an actor was lost, in the words of its one-line report."""
    return {"exited": f"died (exit code {exitcode})",
            "silent": f"sent nothing by its deadline ({detail}); killed",
            "garbled": f"sent a garbled message ({detail}); killed",
            "lost": f"lost ({detail})"}[reason]


class RemoteActors:
    """What local processes and Ray actors share: the plan of batches and their deliveries,
    kept in the background, the slots (started, given batches with deadlines, delivering,
    killed when silent, replaced when lost) and the one line that reports each actor lost.
    A back-end starts (``_spawn``), feeds (``_send``) and kills (``_kill``) its actors,
    holds the networks planned (``_hold_network``, ``_drop_networks``), and runs a thread
    that hands what its actors return to ``_deliver`` or ``_replace`` and calls
    ``_end_round`` between waits."""

    remote = True
    # Iteration k's games are played with the best network after iteration k - 2, so that
    # the actors play them while the learner trains iteration k - 1 (the overlap), and
    # deterministically (the learner knows that network before it orders the games).
    lag = 1

    def __init__(self, settings: ActorSettings, selfplay: SelfPlayConfig, count: int,
                 run_seed: int):
        self.settings = settings
        self.run_seed = run_seed
        # games in one batch: by default the iteration's, shared out among the actors
        self.games = settings.games or -(-selfplay.games_per_iteration // count)
        batches = -(-selfplay.games_per_iteration // self.games)
        self.collector = BatchCollector(self.games, batches, run_seed, settings.timeout)
        self.starts: dict[int, int] = {}  # actors started in each slot so far
        self.actors: dict[int, ActorSlot] = {}  # the live actor of each slot
        self.lock = threading.RLock()
        self.closing = threading.Event()

    def plan(self, iteration: int, generation: int, checkpoint: Path,
             starts: np.ndarray | None = None) -> None:
        """Order ``iteration``'s games, played with ``generation`` (whose checkpoint it is),
        the first from ``starts``; again for an iteration already ordered: nothing."""
        with self.lock:
            self._hold_network(generation, checkpoint)
            if self.collector.plan(iteration, generation, starts):
                self._assign()

    def collect(self, iteration: int, seed: int,
                on_game_end: Callable[[], None] | None = None) -> list[Delivery]:
        """The games of an iteration ordered before (``seed`` is the in-process actors':
        remote ones play each batch with its own)."""
        time.sleep(delay("learner"))
        deliveries = self.collector.collect(iteration, on_game_end)
        with self.lock:
            self._drop_networks(self.collector.generations())
        return deliveries

    def take_events(self) -> list[ActorEvent]:
        return self.collector.take_events()

    # ---- the slots ------------------------------------------------------------------------
    def _begin(self, count: int, loop: Callable[[], None], name: str) -> None:
        """Start an actor in each of ``count`` slots, then the back-end's thread ``loop``,
        which takes what they return until ``closing`` is set."""
        for slot in range(count):
            self._start(slot)
        self.thread = threading.Thread(target=loop, daemon=True, name=name)
        self.thread.start()

    def _start(self, slot: int) -> None:
        start = self.starts.get(slot, 0)
        self.starts[slot] = start + 1
        self.actors[slot] = self._spawn(slot, start)

    def _assign(self) -> None:
        """Give each idle actor the next batch of the plan, with its deadline (under the
        lock)."""
        for actor in self.actors.values():
            if actor.batch is not None:
                continue
            batch = self.collector.take()
            if batch is None:
                return
            now = time.monotonic()
            actor.batch, actor.sent = batch, now
            actor.deadline = now + self.collector.deadline(batch, fresh=not actor.delivered)
            self._send(actor, batch)

    def _deliver(self, actor: ActorSlot, generation: int, samples: Samples,
                 stats: SelfPlayStats) -> None:
        """Keep the batch ``actor`` played and give it the next."""
        with self.lock:
            batch, actor.batch, actor.delivered = actor.batch, None, True
            self.collector.deliver(batch, Delivery(actor.slot, generation, samples, stats),
                                   time.monotonic() - actor.sent)
            self._assign()

    def _end_round(self) -> None:
        """Between the back-end's waits: kill the actors past their deadline (replacing
        them), and give idle ones the next batches."""
        now = time.monotonic()
        with self.lock:
            overdue = [a for a in self.actors.values() if a.batch and now > a.deadline]
        for actor in overdue:
            self._replace(actor, "silent", f"{actor.deadline - actor.sent:.0f} s")
        with self.lock:
            if not self.closing.is_set():
                self._assign()

    def _replace(self, actor: ActorSlot, reason: str, detail: str | None) -> None:
        """Kill an actor, give its batch back and start another in its slot, unless the run
        is ending or actors keep dying; ``reason`` (exited, silent, garbled, lost) and
        ``detail`` word its report (``lost_because``)."""
        with self.lock:
            if self.closing.is_set() or self.actors.get(actor.slot) is not actor:
                return
            del self.actors[actor.slot]
            batch, actor.batch = actor.batch, None
        exitcode = self._kill(actor)
        with self.lock:
            if batch is not None:
                self.collector.give_back(batch, missed_deadline=reason == "silent")
            if self.closing.is_set():
                return
            why = lost_because(reason, exitcode, detail)
            if self._lost(actor.slot, exitcode, actor.delivered, reason, why):
                self._start(actor.slot)
                self._assign()

    def _lost(self, slot: int, exitcode: int | None, delivered: bool, reason: str,
              why: str) -> bool:
        """Record an actor lost and say so in one line; True when it is to be replaced."""
        replaced = self.collector.died(slot, exitcode, delivered, reason)
        tqdm.write(f"zeroplay: actor {slot} {why}; "
                   + ("replaced, its batch to be played again" if replaced else "not replaced"),
                   file=sys.stderr)
        return replaced

    # ---- what each back-end does (called with the lock held, but _kill) ------------------
    def _spawn(self, slot: int, start: int) -> ActorSlot:
        """Start an actor in ``slot`` (``start`` actors held it before)."""
        raise NotImplementedError

    def _send(self, actor: ActorSlot, batch: Batch) -> None:
        """Hand ``batch`` to ``actor``."""
        raise NotImplementedError

    def _kill(self, actor: ActorSlot) -> int | None:
        """Stop ``actor`` for good, whatever it is doing; its exit code where known."""
        raise NotImplementedError

    def _hold_network(self, generation: int, checkpoint: Path) -> None:
        """Keep a generation's network where the actors can load it."""
        raise NotImplementedError

    def _drop_networks(self, keep: set[int]) -> None:
        """Let go of the networks of generations not in ``keep``."""
        raise NotImplementedError
