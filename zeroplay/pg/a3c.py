"""A3C: the actor-critic learner fed by asynchronous actor processes.

Each actor (a ``torch.multiprocessing`` process, one torch thread) keeps its own copy of
the network: it copies the learner's current weights (shared memory), plays
``a3c.games_per_gradient`` games against its own pool of its past copies, computes the A2C
gradient (GAE advantages, value loss, entropy bonus) on them and sends it to the learner,
which applies the gradients in the order they arrive (each from weights that may be a few
updates old: the asynchrony). No replay buffer: every gradient is from fresh games.
"""

from __future__ import annotations

import contextlib
import copy
import queue as queue_module
import sys
import time

import numpy as np
import torch
import torch.multiprocessing as mp

from zeroplay.games import Game, get_game
from zeroplay.learn.actors import ActorDeaths, crash_point
from zeroplay.net.network import PolicyValueNet
from zeroplay.pg import losses
from zeroplay.pg.algorithms import (
    BatchTensors,
    actor_critic_loss,
    advantages_and_targets,
    refresh_batchnorm,
)
from zeroplay.pg.config import PGConfig
from zeroplay.pg.rollouts import play_against_pool, policy_and_value
from zeroplay.util.errors import UserError
from zeroplay.util.threads import prepare_child_processes

GRADIENT_TIMEOUT = 600.0  # seconds the learner waits for an actor before giving up
POLL_SECONDS = 1.0  # how often a waiting learner looks for dead actors


class A3CError(UserError):
    """A3C's actors cannot go on (they keep dying, or none sends a gradient)."""


def actor_main(rank: int, start: int, game_name: str, config: PGConfig,
               shared: PolicyValueNet, version, gradients, stop, seed: int) -> None:
    """An actor process: play, compute a gradient, send it; until ``stop`` is set.
    ``start`` counts the actors that held this slot before (the crash test hook's key)."""
    torch.set_num_threads(1)
    game = get_game(game_name)
    local = copy.deepcopy(shared).eval()
    pool = [copy.deepcopy(local)]
    rng = np.random.default_rng(seed)
    count = 0
    try:
        while not stop.is_set():
            local.load_state_dict(shared.state_dict())
            used_version = version.value
            batch, outcomes = play_against_pool(
                game, local, [*pool, local], config.a3c.games_per_gradient, rng,
                config.pool.random_moves, config.update.symmetries,
                config.pool.random_opening)
            advantages, targets = advantages_and_targets(batch, config)
            loss, stats = actor_critic_loss(local, BatchTensors(batch, advantages, targets),
                                            config)
            local.zero_grad(set_to_none=True)
            loss.backward()
            grads = [p.grad.detach().clone() if p.grad is not None else torch.zeros_like(p)
                     for p in local.parameters()]
            stats.update(vs_pool=outcomes.as_dict(), positions=len(batch), actor=rank,
                         actor_start=start,
                         mean_return=float(batch.rewards[batch.dones].mean()))
            crash = crash_point(rank, start, count)
            if crash is not None:
                crash()
            gradients.put((used_version, grads, stats, batch.planes, batch.legal))
            count += 1
            if count % config.pool.every == 0:
                pool.append(copy.deepcopy(local))
                pool = pool[-config.pool.size:] if config.pool.size else []
    except KeyboardInterrupt:
        pass


class A3CActors:
    """The actor processes of a run, and the learner's side of their gradient queue.

    An actor that dies (a crash, kill -9) is replaced as the self-play actors are
    (``zeroplay.learn.actors``): its gradient in progress is lost, and a run whose actors keep
    dying before sending anything stops with an error."""

    def __init__(self, game: Game, config: PGConfig, net: PolicyValueNet, iteration: int):
        self.context = mp.get_context("spawn")
        prepare_child_processes()  # they inherit a passive OpenMP wait policy (issue 33)
        self.game = game
        self.shared = net
        net.share_memory()
        self.version = self.context.Value("i", iteration)
        self.gradients = self.context.Queue(maxsize=2 * config.a3c.actors)
        self.stop_event = self.context.Event()
        self.config = config
        self.iteration = iteration
        self.starts = [0] * config.a3c.actors  # actors that held each slot so far
        self.delivered = [False] * config.a3c.actors  # the slot's actor sent a gradient
        self.deaths = ActorDeaths("a gradient")
        self.processes = [self._start(rank) for rank in range(config.a3c.actors)]

    def _start(self, rank: int):
        start = self.starts[rank]
        seed = self.config.seed * 1_000_003 + self.iteration * 101 + rank + 7919 * start
        process = self.context.Process(target=actor_main, daemon=True, args=(
            rank, start, self.game.name, self.config, self.shared, self.version,
            self.gradients, self.stop_event, seed))
        process.start()
        return process

    def _replace_dead(self) -> None:
        for rank, process in enumerate(self.processes):
            if process.is_alive() or self.stop_event.is_set():
                continue
            if not self.deaths.died(rank, process.exitcode, self.delivered[rank]):
                raise A3CError(f"A3C {self.deaths.error}")
            print(f"A3C actor {rank} died (exit code {process.exitcode}); starting another",
                  file=sys.stderr, flush=True)
            self.starts[rank] += 1
            self.delivered[rank] = False
            self.processes[rank] = self._start(rank)

    def _note_delivery(self, stats: dict) -> None:
        # A gradient queued by an actor that has died since must not count for the
        # actor now holding its slot: that one may still die without delivering.
        rank = stats["actor"]
        if stats["actor_start"] == self.starts[rank]:
            self.delivered[rank] = True

    def _next_gradient(self) -> tuple:
        """The next gradient in the queue, replacing dead actors while it waits."""
        deadline = time.perf_counter() + GRADIENT_TIMEOUT
        while time.perf_counter() < deadline:
            try:
                return self.gradients.get(timeout=POLL_SECONDS)
            except queue_module.Empty:
                pass
            except (OSError, EOFError, RuntimeError):
                continue  # sent by an actor that has died since: its tensors are gone
            self._replace_dead()
        raise A3CError(f"no gradient from any actor in {GRADIENT_TIMEOUT / 60:g} minutes")

    def apply_gradient(self, net: PolicyValueNet, optimizer: torch.optim.Optimizer) -> dict:
        """Wait for the next actor's gradient and step the learner's network with it."""
        started = time.perf_counter()
        used_version, grads, stats, planes, legal = self._next_gradient()
        waited = time.perf_counter() - started
        self._note_delivery(stats)
        optimizer.zero_grad(set_to_none=True)
        for parameter, grad in zip(net.parameters(), grads, strict=True):
            parameter.grad = grad
        torch.nn.utils.clip_grad_norm_(net.parameters(), self.config.update.max_grad_norm)
        before, _ = policy_and_value(net, planes, legal)
        optimizer.step()
        after, _ = policy_and_value(net, planes, legal)
        kl = float(losses.mean_kl(torch.from_numpy(before), torch.from_numpy(after)))
        refresh_batchnorm(net, planes, self.config.update.batchnorm_momentum or None)
        with self.version.get_lock():
            staleness = self.version.value - used_version
            self.version.value += 1
        events = [event.as_dict() for event in self.deaths.take_events()]
        return {**stats, "staleness": staleness, "wait_seconds": waited, "kl": kl,
                **({"actor_events": events} if events else {})}

    def stop(self) -> None:
        self.stop_event.set()
        deadline = time.perf_counter() + 10.0
        while any(p.is_alive() for p in self.processes) and time.perf_counter() < deadline:
            # Actors blocked on a full queue need it drained to see the stop; a gradient
            # whose actor has exited cannot be read (its shared memory is gone): dropped.
            with contextlib.suppress(queue_module.Empty, OSError, EOFError):
                self.gradients.get(timeout=0.1)
        for process in self.processes:
            if process.is_alive():
                process.terminate()
            process.join(timeout=5.0)
