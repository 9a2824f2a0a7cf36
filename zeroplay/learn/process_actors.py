"""Self-play actors as local processes (``zeroplay selfplay --workers N``): each a spawned
process (a clean torch and numba) with its own copy of the network, fed batches through a
pipe by a thread in the learner, which replaces the dead, the silent and the garbled
(``zeroplay.learn.actors.RemoteActors``)."""

from __future__ import annotations

import contextlib
import multiprocessing
import signal
import threading
import time
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from pathlib import Path

from zeroplay.games import get_game
from zeroplay.learn.actors import (
    ActorSettings,
    ActorSlot,
    RemoteActors,
    SelfPlayWorker,
    crash_point,
    delay,
    garble_point,
)
from zeroplay.learn.config import SelfPlayConfig
from zeroplay.learn.samples import Samples
from zeroplay.learn.selfplay import SelfPlayStats
from zeroplay.util.threads import prepare_child_processes


def actor_loop(conn: Connection, slot: int, start: int, game_name: str,
               selfplay: SelfPlayConfig, games: int, device: str, precision: str,
               threads: int) -> None:
    """A local actor: play each batch ``conn`` names, with the network it names, and send
    it back; stop on "stop" or when the learner is gone."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the learner's to handle
    try:
        worker = SelfPlayWorker(game_name, selfplay, games, device, precision, threads)
    except Exception as error:  # a bad device, say: one line for the learner to report
        conn.send(("error", f"actor {slot} cannot start: {error}"))
        return
    played = 0
    pause = delay("actor")
    try:
        while True:
            message = conn.recv()
            if message[0] == "stop":
                return
            _, iteration, index, generation, checkpoint, seed, starts = message
            worker.set_network(generation, checkpoint)
            time.sleep(pause)
            garble = garble_point(slot, start, played)
            if garble == "bytes":
                conn.send_bytes(b"\x80\x05not a pickle")
            elif garble == "type":
                conn.send(("games", iteration, index, generation, "samples", "stats"))
            else:
                generation, samples, stats = worker.play(seed, crash_point(slot, start, played),
                                                         starts)
                conn.send(("games", iteration, index, generation, samples, stats))
            played += 1
    except (EOFError, BrokenPipeError, ConnectionResetError):
        return  # the learner has gone


@dataclass(eq=False, kw_only=True)
class LocalActor(ActorSlot):
    process: multiprocessing.Process
    conn: Connection


class ProcessActors(RemoteActors):
    """``workers`` local actor processes (spawned: a clean torch and numba in each)."""

    def __init__(self, workers: int, game_name: str, selfplay: SelfPlayConfig,
                 settings: ActorSettings, precision: str, run_seed: int):
        super().__init__(settings, selfplay, workers, run_seed)
        self.game = get_game(game_name)
        self.selfplay = selfplay
        self.precision = precision
        self.context = multiprocessing.get_context("spawn")
        self.checkpoints: dict[int, str] = {}  # generation -> its checkpoint's path
        prepare_child_processes()  # they inherit a passive OpenMP wait policy (issue 33)
        self._begin(workers, self._receive, "zeroplay-actors")

    def _spawn(self, slot: int, start: int) -> LocalActor:
        ours, theirs = self.context.Pipe(duplex=True)
        process = self.context.Process(
            target=actor_loop, name=f"zeroplay-actor-{slot}", daemon=True,
            args=(theirs, slot, start, self.game.name, self.selfplay, self.games,
                  self.settings.device, self.precision, self.settings.threads))
        process.start()
        theirs.close()
        return LocalActor(slot, start, process=process, conn=ours)

    def _hold_network(self, generation: int, checkpoint: Path) -> None:
        self.checkpoints[generation] = str(checkpoint)

    def _drop_networks(self, keep: set[int]) -> None:
        self.checkpoints = {g: path for g, path in self.checkpoints.items() if g in keep}

    def _send(self, actor: LocalActor, batch) -> None:
        # One that is dead: its sentinel says so, and its batch goes back then.
        with contextlib.suppress(OSError):
            actor.conn.send(("play", batch.iteration, batch.index, batch.generation,
                             self.checkpoints[batch.generation], batch.seed, batch.starts))

    def _receive(self) -> None:
        """Take the actors' batches, give them new ones, and replace the dead, the silent
        and the garbled (a thread)."""
        while not self.closing.is_set():
            with self.lock:
                by_handle = {}
                for actor in self.actors.values():
                    by_handle[actor.conn] = actor
                    by_handle[actor.process.sentinel] = actor
            ready = wait(list(by_handle), timeout=0.25) if by_handle else []
            if not by_handle:
                time.sleep(0.25)
            for handle in ready:
                actor = by_handle[handle]
                if self.actors.get(actor.slot) is not actor:
                    continue  # replaced already in this round
                if handle is actor.conn:
                    self._read(actor)
                elif not actor.conn.poll():  # exited, with nothing left in its pipe
                    self._replace(actor, "exited", None)
            self._end_round()

    def _read(self, actor: LocalActor) -> None:
        try:
            message = actor.conn.recv()
        except (EOFError, OSError):
            self._replace(actor, "exited", None)
            return
        except Exception as error:  # bytes that are no pickle: nothing it says is trusted
            self._replace(actor, "garbled", type(error).__name__)
            return
        batch = actor.batch
        if (isinstance(message, tuple) and len(message) == 6 and message[0] == "games"
                and batch is not None and message[1:3] == (batch.iteration, batch.index)
                and isinstance(message[4], Samples) and isinstance(message[5], SelfPlayStats)):
            _, _, _, generation, samples, stats = message
            self._deliver(actor, generation, samples, stats)
        elif (isinstance(message, tuple) and len(message) == 2 and message[0] == "error"
              and isinstance(message[1], str)):
            self.collector.fail(message[1])
        else:
            self._replace(actor, "garbled", "not a batch of games")

    def _kill(self, actor: LocalActor) -> int | None:
        actor.process.kill()  # SIGKILL: a stopped process too
        actor.process.join(timeout=5)
        actor.conn.close()
        return actor.process.exitcode

    def pids(self) -> dict[int, int]:
        with self.lock:
            return {slot: actor.process.pid for slot, actor in self.actors.items()}

    def close(self) -> None:
        """Stop every actor (a batch in progress is dropped)."""
        self.closing.set()
        self.thread.join(timeout=5)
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
                actor.process.kill()  # mid-batch (or stopped): its games are not wanted
                actor.process.join()
            actor.conn.close()


