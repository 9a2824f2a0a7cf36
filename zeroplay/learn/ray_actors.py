"""Self-play actors as Ray actors: on this machine (a Ray of its own) or on a cluster.

Each actor is a ``SelfPlayWorker`` in a Ray worker process, with the CPUs and GPUs the
command line reserves for it. A thread in the learner gives every idle actor the next
planned batch and keeps its results as they come; the network travels through Ray's object
store, so the actors need no shared folder (only zeroplay installed where they run). An
actor lost in any of the ways Ray reports (``LOST_ACTOR_ERRORS``), or silent past its
batch's deadline, is killed and replaced, and its batch played again from its seed.
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path

from zeroplay.learn.actors import (
    ACTOR_CRASH_AT_ENV,
    ActorError,
    ActorSettings,
    ActorSlot,
    RemoteActors,
    SelfPlayWorker,
)
from zeroplay.learn.config import SelfPlayConfig

INSTALL_HINT = ("--ray needs Ray: pip install 'zeroplay[ray]' (in a checkout: "
                "pip install -e '.[ray]')")
# What ray.get raises when an actor, its worker, its node or the object holding its result
# is gone (ActorDiedError is a RayActorError); names this Ray lacks are skipped. A task's
# own exception (RayTaskError of anything else) is a bug, and stops the run.
LOST_ACTOR_ERRORS = ("RayActorError", "WorkerCrashedError", "ObjectLostError", "NodeDiedError",
                     "OutOfMemoryError", "GetTimeoutError", "LocalRayletDiedError")


class _RayWorker:
    """The Ray actor: a self-play worker that answers one batch a call."""

    def __init__(self, game_name: str, selfplay: SelfPlayConfig, games: int, device: str,
                 precision: str, threads: int):
        self.worker = SelfPlayWorker(game_name, selfplay, games, device, precision, threads)

    def pid(self) -> int:
        return os.getpid()

    def play(self, generation: int, checkpoint: bytes, seed: int, crash: bool = False,
             starts=None):
        self.worker.set_network(generation, checkpoint)
        die = (lambda: os._exit(137)) if crash else None  # the test hook: as under kill -9
        return self.worker.play(seed, die, starts)


@dataclass(eq=False, kw_only=True)
class RayActor(ActorSlot):
    handle: object  # the Ray actor
    played: int = 0  # batches given to it
    result: object = None  # the reference to its batch's result


class RayActors(RemoteActors):
    """Self-play actors as Ray actors (an ``ActorBackend``)."""

    def __init__(self, settings: ActorSettings, game_name: str, selfplay: SelfPlayConfig,
                 precision: str, run_seed: int):
        try:
            import ray
        except ImportError:
            raise ActorError(INSTALL_HINT) from None
        self.ray = ray
        self.lost_errors = tuple(getattr(ray.exceptions, name) for name in LOST_ACTOR_ERRORS
                                 if hasattr(ray.exceptions, name))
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
        self.networks: dict[int, object] = {}  # generation -> its checkpoint in the store
        self._begin(count, self._dispatch, "zeroplay-ray-actors")

    def _spawn(self, slot: int, start: int) -> RayActor:
        return RayActor(slot, start, handle=self.actor_class.remote(*self.arguments))

    def _hold_network(self, generation: int, checkpoint: Path) -> None:
        if generation not in self.networks:
            self.networks[generation] = self.ray.put(Path(checkpoint).read_bytes())

    def _drop_networks(self, keep: set[int]) -> None:
        self.networks = {g: ref for g, ref in self.networks.items() if g in keep}

    def _send(self, actor: RayActor, batch) -> None:
        crash = self.crash_at == f"{actor.slot}:{actor.played}" and actor.start == 0
        actor.played += 1
        actor.result = actor.handle.play.remote(
            batch.generation, self.networks[batch.generation], batch.seed, crash, batch.starts)

    def _dispatch(self) -> None:
        """Take results, give idle actors the next batches, replace the lost and the
        silent (a thread)."""
        ray = self.ray
        while not self.closing.is_set():
            with self.lock:
                pending = {a.result: a for a in self.actors.values() if a.batch is not None}
            if pending:
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=0.25)
            else:
                ready = []
                time.sleep(0.05)
            for reference in ready:
                actor = pending[reference]
                try:
                    generation, samples, stats = ray.get(reference)
                except self.lost_errors as error:
                    self._replace(actor, "lost", type(error).__name__)
                    continue
                except ray.exceptions.RayTaskError as error:
                    self.collector.fail(f"actor {actor.slot} failed: {error.cause}")
                    continue
                self._deliver(actor, generation, samples, stats)
            self._end_round()

    def _kill(self, actor: RayActor) -> int | None:
        with contextlib.suppress(Exception):  # gone already, whichever way Ray says it
            self.ray.kill(actor.handle, no_restart=True)
        return None  # Ray reports no exit code

    def pids(self) -> dict[int, int]:
        with self.lock:
            actors = {slot: actor.handle for slot, actor in self.actors.items()}
        return {slot: self.ray.get(actor.pid.remote()) for slot, actor in actors.items()}

    def close(self) -> None:
        self.closing.set()
        self.thread.join(timeout=5)
        with self.lock:
            actors, self.actors = list(self.actors.values()), {}
        for actor in actors:
            self.ray.kill(actor.handle)
        if self.started_ray:
            self.ray.shutdown()
