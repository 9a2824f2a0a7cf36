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
import time

import numpy as np
import torch
import torch.multiprocessing as mp

from games import Game, get_game
from zeroplay.network import PolicyValueNet
from zeroplay.pg import losses
from zeroplay.pg.algorithms import (
    BatchTensors,
    actor_critic_loss,
    advantages_and_targets,
    refresh_batchnorm,
)
from zeroplay.pg.config import PGConfig
from zeroplay.pg.rollouts import play_against_pool, policy_and_value

GRADIENT_TIMEOUT = 600.0  # seconds the learner waits for an actor before giving up


def actor_main(rank: int, game_name: str, config: PGConfig, shared: PolicyValueNet,
               version, gradients, stop, seed: int) -> None:
    """An actor process: play, compute a gradient, send it; until ``stop`` is set."""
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
                config.pool.random_moves, config.update.symmetries)
            advantages, targets = advantages_and_targets(batch, config)
            loss, stats = actor_critic_loss(local, BatchTensors(batch, advantages, targets),
                                            config)
            local.zero_grad(set_to_none=True)
            loss.backward()
            grads = [p.grad.detach().clone() if p.grad is not None else torch.zeros_like(p)
                     for p in local.parameters()]
            stats.update(vs_pool=outcomes.as_dict(), positions=len(batch), actor=rank,
                         mean_return=float(batch.rewards[batch.dones].mean()))
            gradients.put((used_version, grads, stats, batch.planes, batch.legal))
            count += 1
            if count % config.pool.every == 0:
                pool.append(copy.deepcopy(local))
                pool = pool[-config.pool.size:] if config.pool.size else []
    except KeyboardInterrupt:
        pass


class A3CActors:
    """The actor processes of a run, and the learner's side of their gradient queue."""

    def __init__(self, game: Game, config: PGConfig, net: PolicyValueNet, iteration: int):
        context = mp.get_context("spawn")
        self.shared = net
        net.share_memory()
        self.version = context.Value("i", iteration)
        self.gradients = context.Queue(maxsize=2 * config.a3c.actors)
        self.stop_event = context.Event()
        self.config = config
        self.processes = [
            context.Process(target=actor_main, daemon=True, args=(
                rank, game.name, config, net, self.version, self.gradients, self.stop_event,
                config.seed * 1_000_003 + iteration * 101 + rank))
            for rank in range(config.a3c.actors)]
        for process in self.processes:
            process.start()

    def apply_gradient(self, net: PolicyValueNet, optimizer: torch.optim.Optimizer) -> dict:
        """Wait for the next actor's gradient and step the learner's network with it."""
        started = time.perf_counter()
        try:
            used_version, grads, stats, planes, legal = self.gradients.get(
                timeout=GRADIENT_TIMEOUT)
        except queue_module.Empty:
            raise RuntimeError("no gradient from any actor in 10 minutes") from None
        waited = time.perf_counter() - started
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
        return {**stats, "staleness": staleness, "wait_seconds": waited,
                "kl": kl}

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
