"""Is a run bounded by its network's size? Networks of several sizes trained from scratch on
one run's replay window as it stood at its last commit: the same positions, the same
batches (one seed), the same steps and learning-rate schedule, so that only the network
differs. Each network is saved as a checkpoint (compare their mistakes with
``benchmarks/raw_ablation.py``); the losses on the window's held-out games are printed.

    PYTHONPATH=. python benchmarks/capacity.py RUN_FOLDER --out DIR
        [--size 4x48 --size 6x64 ...] [--steps 4000] [--threads 2]

A size is BLOCKSxCHANNELS (the value head keeps the run's hidden width). A larger
network's lower held-out loss and fewer mistakes on the same data say the run's own
network is too small for what its games teach; equal ones say the data are the bound.
Every held-out game of the window counts here (a run logs its newest four iterations').
"""

from __future__ import annotations

import argparse
import time
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from zeroplay.games import Game, get_game
from zeroplay.learn import runfolder
from zeroplay.learn.config import TrainingConfig, from_toml
from zeroplay.learn.replay import ReplayBuffer
from zeroplay.learn.samples import Samples
from zeroplay.learn.training import TrainStats, held_out_losses, make_optimizer, train
from zeroplay.net.checkpoint import save_checkpoint
from zeroplay.net.network import NetworkConfig, PolicyValueNet
from zeroplay.util.errors import UserError


def parse_size(text: str) -> tuple[int, int]:
    """``BLOCKSxCHANNELS`` as two numbers (blocks >= 0, channels >= 1)."""
    try:
        blocks, channels = (int(part) for part in text.lower().split("x"))
    except ValueError:
        blocks = channels = -1
    if blocks < 0 or channels < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: expected BLOCKSxCHANNELS, e.g. 6x64")
    return blocks, channels


def window(folder: Path, held_out_every: int) -> tuple[Samples, Samples]:
    """The committed window's training rows and every held-out row of it."""
    state = runfolder.read_state(folder)
    if state is None:
        raise UserError(f"{folder}: no committed run (no state.json)")
    buffer = ReplayBuffer(1, held_out_every=held_out_every)
    buffer.load(folder, state["replay"])
    held = [part.held_out for part in buffer.parts if len(part.held_out)]
    if not held:
        raise UserError(f"{folder}: the window holds no held-out games (held_out_every = 0)")
    return buffer.training, Samples.concat(held)


def refit_schedule(training: TrainingConfig, steps: int) -> TrainingConfig:
    """The run's batch and starting rate on a cosine to 1e-5 over ``steps`` (rounded down to
    whole hundreds, at least one: 100 steps to a schedule iteration), without averaging."""
    per_iteration = min(100, steps)
    return replace(training, steps_per_iteration=per_iteration,
                   cosine_iterations=max(1, steps // per_iteration), min_learning_rate=1e-5,
                   weight_average=0.0)


def refit(game: Game, network: NetworkConfig, data: Samples, training: TrainingConfig,
          seed: int) -> tuple[PolicyValueNet, TrainStats]:
    """A network of ``network``'s shape trained from scratch on ``data`` by ``training``
    (``refit_schedule``'s), its batches drawn from ``seed`` (the same for every shape)."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    net = PolicyValueNet(game, network)
    optimizer = make_optimizer(net, training)
    for iteration in range(1, training.cosine_iterations + 1):
        stats = train(net, optimizer, game, data, training, iteration, rng)
    return net, stats


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path, help="a run folder (its window is the data)")
    parser.add_argument("--out", type=Path, required=True, help="folder for the checkpoints")
    parser.add_argument("--size", type=parse_size, action="append", default=None,
                        help="BLOCKSxCHANNELS, repeatable (default: 4x48 and 6x64)")
    parser.add_argument("--steps", type=int, default=4000,
                        help="optimiser steps a network (whole hundreds)")
    parser.add_argument("--threads", type=int, default=2, help="torch threads")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.steps < 1 or args.threads < 1:
        parser.error("--steps and --threads take a whole number >= 1")
    torch.set_num_threads(args.threads)
    try:
        recorded = runfolder.recorded_config(args.run)
        if recorded is None:
            raise UserError(f"{args.run}: no run there (no config.toml)")
        config = from_toml(recorded, tomllib.loads(recorded)["game"])
        data, held = window(args.run, config.training.held_out_every)
    except UserError as error:
        raise SystemExit(f"error: {error}") from None
    game = get_game(config.game)
    training = refit_schedule(config.training, args.steps)
    steps = training.cosine_iterations * training.steps_per_iteration
    print(f"{args.run}: {len(data):,} training positions, {len(held):,} held out; "
          f"{steps:,} steps a network")
    args.out.mkdir(parents=True, exist_ok=True)
    for blocks, channels in args.size or [(4, 48), (6, 64)]:
        shape = replace(config.network, blocks=blocks, channels=channels, moves_left_hidden=0)
        started = time.perf_counter()
        net, stats = refit(game, shape, data, training, args.seed)
        minutes = (time.perf_counter() - started) / 60
        losses = held_out_losses(net, held, training)
        path = args.out / f"{blocks}x{channels}.pt"
        save_checkpoint(path, net, generation=0, step=steps, extra={"refit_of": str(args.run)})
        print(f"{blocks}x{channels}: {sum(p.numel() for p in net.parameters()):,} parameters, "
              f"{minutes:.1f} min; last training losses {stats.policy_loss:.3f} / "
              f"{stats.value_loss:.3f}, held out {losses['policy_loss']:.3f} / "
              f"{losses['value_loss']:.3f} (policy / value) -> {path}", flush=True)


if __name__ == "__main__":
    main()
