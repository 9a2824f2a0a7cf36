"""Self-play actors as Ray actors: on this machine (a Ray of its own) or on a cluster.

Each actor is a ``SelfPlayWorker`` in a Ray worker process, with the CPUs and GPUs the
command line reserves for it. A thread in the learner keeps one batch in flight on every
actor and queues the results as they come; the network travels through Ray's object store,
so the actors need no shared folder (only zeroplay installed where they run).
"""

from __future__ import annotations

import logging
import os
import threading
import time
from pathlib import Path

from zeroplay.actors import (
    ACTOR_CRASH_AT_ENV,
    ActorError,
    ActorSettings,
    Delivery,
    RemoteActors,
    SelfPlayWorker,
    batch_seed,
)
from zeroplay.runconfig import SelfPlayConfig

INSTALL_HINT = ("--ray needs Ray: pip install 'zeroplay[ray]' (in a checkout: "
                "pip install -e '.[ray]')")


class _RayWorker:
    """The Ray actor: a self-play worker that answers one batch a call."""

    def __init__(self, game_name: str, selfplay: SelfPlayConfig, games: int, device: str,
                 precision: str, threads: int):
        self.worker = SelfPlayWorker(game_name, selfplay, games, device, precision, threads)

    def pid(self) -> int:
        return os.getpid()

    def play(self, generation: int, checkpoint: bytes, seed: int, crash: bool = False):
        self.worker.set_network(generation, checkpoint)
        die = (lambda: os._exit(137)) if crash else None  # the test hook: as under kill -9
        return self.worker.play(seed, die)


class RayActors(RemoteActors):
    def __init__(self, settings: ActorSettings, game_name: str, selfplay: SelfPlayConfig,
                 precision: str, run_seed: int):
        try:
            import ray
        except ImportError:
            raise ActorError(INSTALL_HINT) from None
        self.ray = ray
        self.started_ray = not ray.is_initialized()
        if self.started_ray:
            try:
                if settings.ray:  # a running cluster's address ("auto": the local one)
                    ray.init(address=settings.ray, logging_level=logging.ERROR,
                             log_to_driver=True)
                else:
                    # Ray runs its workers at niceness 15, below the learner and anything
                    # else on the machine; actors are the work here, not background.
                    ray.init(include_dashboard=False, logging_level=logging.ERROR,
                             _system_config={"worker_niceness": 0})
            except (ConnectionError, RuntimeError, ValueError) as error:
                where = settings.ray or "a new local Ray"
                raise ActorError(f"cannot start Ray ({where}): {error}") from None
        count = settings.workers or max(
            1, int(ray.cluster_resources().get("CPU", 2) // max(settings.cpus, 1e-9)) - 1)
        super().__init__(settings, selfplay, count, run_seed)
        self.actor_class = ray.remote(num_cpus=settings.cpus, num_gpus=settings.gpus,
                                      max_restarts=0)(_RayWorker)
        self.arguments = (game_name, selfplay, self.games, settings.device, precision,
                          settings.threads)
        self.crash_at = os.environ.get(ACTOR_CRASH_AT_ENV, "")
        self.network: tuple[int, object] | None = None  # generation, object reference
        self.actors: dict[int, object] = {}
        self.batches: dict[int, int] = {}
        self.delivered: dict[int, bool] = {}
        self.in_flight: dict[object, int] = {}  # result reference -> slot
        for slot in range(count):
            self._start(slot)
        self.dispatcher = threading.Thread(target=self._dispatch, daemon=True,
                                           name="zeroplay-ray-actors")
        self.dispatcher.start()

    def _start(self, slot: int) -> None:
        self.starts[slot] = self.starts.get(slot, 0) + 1
        self.batches[slot] = 0
        self.delivered[slot] = False
        self.actors[slot] = self.actor_class.remote(*self.arguments)

    def _submit(self, slot: int) -> None:
        generation, reference = self.network
        batch = self.batches[slot]
        seed = batch_seed(self.run_seed, slot, self.starts[slot] - 1, batch)
        crash = self.crash_at == f"{slot}:{batch}" and self.starts[slot] == 1
        self.batches[slot] = batch + 1
        self.in_flight[self.actors[slot].play.remote(generation, reference, seed, crash)] = slot

    def publish(self, generation: int, checkpoint: Path) -> None:
        reference = self.ray.put(Path(checkpoint).read_bytes())
        with self.lock:
            first = self.network is None
            self.network = (generation, reference)
            if first:
                for slot in self.actors:
                    self._submit(slot)

    def _dispatch(self) -> None:
        """Keep a batch in flight on every actor; queue results; replace the dead."""
        ray = self.ray
        while not self.closing.is_set():
            with self.lock:
                pending = list(self.in_flight)
            if not pending:
                time.sleep(0.05)
                continue
            ready, _ = ray.wait(pending, num_returns=1, timeout=0.25)
            for reference in ready:
                with self.lock:
                    slot = self.in_flight.pop(reference)
                try:
                    generation, samples, stats = ray.get(reference)
                except (ray.exceptions.RayActorError, ray.exceptions.WorkerCrashedError):
                    self._replace(slot)
                    continue
                except ray.exceptions.RayTaskError as error:
                    self.collector.error = f"actor {slot} failed: {error.cause}"
                    continue
                with self.lock:
                    self.delivered[slot] = True
                    self.collector.deliveries.put(Delivery(slot, generation, samples, stats))
                    if not self.closing.is_set():
                        self._submit(slot)

    def _replace(self, slot: int) -> None:
        with self.lock:
            if self.closing.is_set():
                return
            if self.collector.died(slot, None, self.delivered[slot]):
                self._start(slot)
                if self.network is not None:
                    self._submit(slot)

    def pids(self) -> dict[int, int]:
        with self.lock:
            actors = dict(self.actors)
        return {slot: self.ray.get(actor.pid.remote()) for slot, actor in actors.items()}

    def close(self) -> None:
        self.closing.set()
        self.dispatcher.join(timeout=5)
        with self.lock:
            actors, self.actors = list(self.actors.values()), {}
        for actor in actors:
            self.ray.kill(actor)
        if self.started_ray:
            self.ray.shutdown()
